//! Synthetic UAV image pairs of a textured canopy, with exact depth, for tests, benches
//! and examples.
//!
//! The scene is a ground plane `ground_depth_m` below camera 1 with paraboloid crowns on
//! it, `h = H (1 − r²/R²)`, the top of the highest crown winning. The texture is a
//! function of the ground position (X, Y) — value noise on two lattices per channel and a
//! brightness that grows with height (bright crown tops, dark bottoms, as the papers
//! note) — so both views see the same surface. Each pixel casts a ray through the rig
//! (`P = K (I | t)`), marches to the first surface hit and bisects it; 2 × 2 samples per
//! pixel.

use super::params::StereoRig;
use image::{Rgb, RgbImage};

/// A paraboloid crown.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SyntheticCrown {
    /// Centre X, metres (camera 1 frame).
    pub x_m: f64,
    /// Centre Y, metres.
    pub y_m: f64,
    /// Radius at the ground, metres.
    pub radius_m: f64,
    /// Height above the ground, metres.
    pub height_m: f64,
}

/// A canopy scene.
#[derive(Debug, Clone, PartialEq)]
pub struct CanopyScene {
    /// Depth of the ground plane below camera 1, metres.
    pub ground_depth_m: f64,
    /// The crowns.
    pub crowns: Vec<SyntheticCrown>,
    /// Texture lattice step, metres.
    pub texture_step_m: f64,
    /// Texture seed.
    pub seed: u64,
}

/// Both views and camera 1's depth.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderedPair {
    /// View from camera 1 (`t₁ = 0`).
    pub image1: RgbImage,
    /// View from camera 2 (`t₂ = (Tx, Ty, 0)`).
    pub image2: RgbImage,
    /// Depth `Z` of camera 1's pixel centres, row-major, metres.
    pub depth1_m: Vec<f64>,
}

fn hash(x: i64, y: i64, seed: u64) -> f64 {
    let mut h = (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ seed;
    h ^= h >> 31;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 29;
    (h >> 11) as f64 / (1u64 << 53) as f64
}

fn value_noise(x: f64, y: f64, seed: u64) -> f64 {
    let (fx, fy) = (x.floor(), y.floor());
    let (ix, iy) = (fx as i64, fy as i64);
    let (tx, ty) = (x - fx, y - fy);
    let s = |t: f64| t * t * (3.0 - 2.0 * t);
    let (sx, sy) = (s(tx), s(ty));
    let a = hash(ix, iy, seed) * (1.0 - sx) + hash(ix + 1, iy, seed) * sx;
    let b = hash(ix, iy + 1, seed) * (1.0 - sx) + hash(ix + 1, iy + 1, seed) * sx;
    a * (1.0 - sy) + b * sy
}

impl CanopyScene {
    /// A default scene: three overlapping crowns 30–40 m below the camera.
    pub fn example() -> Self {
        CanopyScene {
            ground_depth_m: 40.0,
            crowns: vec![
                SyntheticCrown {
                    x_m: 0.0,
                    y_m: -0.5,
                    radius_m: 6.0,
                    height_m: 9.0,
                },
                SyntheticCrown {
                    x_m: -3.5,
                    y_m: 3.0,
                    radius_m: 4.0,
                    height_m: 6.0,
                },
                SyntheticCrown {
                    x_m: 3.8,
                    y_m: 3.2,
                    radius_m: 3.5,
                    height_m: 5.0,
                },
            ],
            texture_step_m: 0.12,
            seed: 7,
        }
    }

    /// Height of the canopy surface above the ground at (X, Y), metres.
    pub fn height_at(&self, x: f64, y: f64) -> f64 {
        self.crowns
            .iter()
            .map(|c| {
                let r2 = ((x - c.x_m).powi(2) + (y - c.y_m).powi(2)) / (c.radius_m * c.radius_m);
                c.height_m * (1.0 - r2)
            })
            .fold(0.0, f64::max)
    }

    /// Colour of the surface at (X, Y).
    pub fn color_at(&self, x: f64, y: f64) -> [u8; 3] {
        let h = self.height_at(x, y);
        let top = self.crowns.iter().map(|c| c.height_m).fold(1e-9, f64::max);
        let shade = 0.55 + 0.45 * (h / top);
        let s = self.texture_step_m;
        let mut out = [0u8; 3];
        let base = [0.35, 0.75, 0.3];
        for (k, o) in out.iter_mut().enumerate() {
            let seed = self.seed.wrapping_add(k as u64 * 1013);
            let n = 0.6 * value_noise(x / s, y / s, seed)
                + 0.4 * value_noise(x / (2.7 * s), y / (2.7 * s), seed ^ 0x55);
            let v = 255.0 * shade * (0.25 + 0.75 * n) * (0.6 + 0.4 * base[k]);
            *o = v.clamp(0.0, 255.0) as u8;
        }
        out
    }

    /// Depth along the ray of pixel (u, v) of the camera with translation `t` (m), or the
    /// ground's when nothing closer is hit.
    fn ray_depth(&self, rig: &StereoRig, u: f64, v: f64, t: [f64; 2]) -> f64 {
        let (dx, dy) = ((u - rig.u0_px) / rig.fu_px, (v - rig.v0_px) / rig.fv_px);
        let top = self.crowns.iter().map(|c| c.height_m).fold(0.0, f64::max);
        // Camera-frame depth λ ↦ world point (λ dx − tx, λ dy − ty, λ); hit when λ ≥ Zg − h.
        let gap = |lam: f64| {
            lam - (self.ground_depth_m - self.height_at(lam * dx - t[0], lam * dy - t[1]))
        };
        let (mut lo, step) = (self.ground_depth_m - top - 1e-6, 0.02);
        let mut lam = lo;
        while lam < self.ground_depth_m {
            let next = (lam + step).min(self.ground_depth_m);
            if gap(next) >= 0.0 {
                let mut hi = next;
                lo = lam;
                for _ in 0..40 {
                    let mid = 0.5 * (lo + hi);
                    if gap(mid) >= 0.0 {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                return hi;
            }
            lam = next;
        }
        self.ground_depth_m
    }

    fn view(&self, rig: &StereoRig, w: u32, h: u32, t: [f64; 2]) -> RgbImage {
        RgbImage::from_fn(w, h, |px, py| {
            let mut acc = [0u32; 3];
            for (sx, sy) in [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)] {
                let (u, v) = (f64::from(px) + sx, f64::from(py) + sy);
                let z = self.ray_depth(rig, u, v, t);
                let (x, y) = (
                    z * (u - rig.u0_px) / rig.fu_px - t[0],
                    z * (v - rig.v0_px) / rig.fv_px - t[1],
                );
                for (a, c) in acc.iter_mut().zip(self.color_at(x, y)) {
                    *a += u32::from(c);
                }
            }
            Rgb(acc.map(|a| ((a + 2) / 4) as u8))
        })
    }

    /// Renders both views of the rig, `w × h` pixels.
    pub fn render(&self, rig: &StereoRig, w: u32, h: u32) -> RenderedPair {
        let image1 = self.view(rig, w, h, [0.0, 0.0]);
        let image2 = self.view(rig, w, h, [rig.tx_m, rig.ty_m]);
        let depth1_m = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .map(|(x, y)| self.ray_depth(rig, f64::from(x), f64::from(y), [0.0, 0.0]))
            .collect();
        RenderedPair {
            image1,
            image2,
            depth1_m,
        }
    }

    /// True depth of camera 1 at sub-pixel position (u, v), metres.
    pub fn depth1_at(&self, rig: &StereoRig, u: f64, v: f64) -> f64 {
        self.ray_depth(rig, u, v, [0.0, 0.0])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_of_the_crown_top_and_the_ground() {
        let s = CanopyScene::example();
        let rig = StereoRig {
            fu_px: 600.0,
            fv_px: 600.0,
            u0_px: 80.0,
            v0_px: 80.0,
            tx_m: 0.0,
            ty_m: 2.0,
        };
        // Straight down through the main crown's top (X = 0, Y = −0.5 → v = 80 − 7.5 at Z = 31).
        let z = s.depth1_at(&rig, 80.0, 80.0 + 600.0 * -0.5 / 31.0);
        assert!((z - 31.0).abs() < 0.05, "{z}");
        let far = s.depth1_at(&rig, 80.0 + 600.0 * 9.0 / 40.0, 80.0 - 600.0 * 9.0 / 40.0);
        assert!((far - 40.0).abs() < 1e-9);
    }
}
