//! Ray casting against a scene: a uniform XY grid over the primitives (1 m cells,
//! entries sorted by height), walked by a 2D DDA (Amanatides & Woo 1987); the ground
//! plane is intersected analytically.

use super::hit;
use super::scene::{Scene, Shape};
use super::shapes::{Aabb, Ray};
use crate::geometry::Vec3;

/// The nearest hit of a ray.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHit {
    /// Distance along the (unit) ray, metres.
    pub range_m: f64,
    /// Hit id: a tree id or a [`hit`] constant.
    pub target: u32,
    /// Outward unit surface normal at the hit, world frame.
    pub normal: Vec3,
    /// Index in [`Scene::primitives`] of the surface hit; `None` for the ground plane.
    pub primitive: Option<u32>,
}

#[derive(Debug, Clone, Copy)]
struct Entry {
    prim: u32,
    z_min: f32,
    z_max: f32,
}

/// A uniform XY grid over a scene's primitives (the ground is tested analytically).
#[derive(Debug, Clone)]
pub struct SceneIndex<'a> {
    scene: &'a Scene,
    origin_xy_m: [f64; 2],
    cell_m: f64,
    nx: usize,
    ny: usize,
    cell_start: Vec<u32>,
    /// Highest point of any entry per cell, metres (skips cells below the ray).
    cell_z_max: Vec<f32>,
    /// Per cell, ascending `z_min` (the walk stops at the first entry above the ray).
    entries: Vec<Entry>,
    /// Highest point of any (grown) primitive box, metres (rays above it end).
    z_top_m: f64,
}

impl<'a> SceneIndex<'a> {
    /// Builds the grid (cells of 1 m, coarser if the scene is larger than ~2 km).
    pub fn new(scene: &'a Scene) -> Self {
        Self::with_margin(scene, 0.0)
    }

    /// Builds the grid with every primitive's box grown by `margin_m` (≥ 0), so that
    /// [`cast_pair`](Self::cast_pair) is exact for probes within `margin_m` of the beam.
    pub fn with_margin(scene: &'a Scene, margin_m: f64) -> Self {
        let margin_m = if margin_m.is_finite() {
            margin_m.max(0.0)
        } else {
            0.0
        };
        let grow = Vec3::repeat(margin_m);
        let bounds: Vec<_> = scene
            .primitives
            .iter()
            .map(|p| {
                let b = p.shape.bounds();
                Aabb {
                    min_m: b.min_m - grow,
                    max_m: b.max_m + grow,
                }
            })
            .collect();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for b in &bounds {
            for k in 0..2 {
                lo[k] = lo[k].min(b.min_m[k]);
                hi[k] = hi[k].max(b.max_m[k]);
            }
        }
        let mut index = SceneIndex {
            scene,
            origin_xy_m: [0.0; 2],
            cell_m: 1.0,
            nx: 0,
            ny: 0,
            cell_start: vec![0],
            cell_z_max: Vec::new(),
            entries: Vec::new(),
            z_top_m: f64::NEG_INFINITY,
        };
        if !(lo[0].is_finite() && lo[1].is_finite() && hi[0].is_finite() && hi[1].is_finite()) {
            return index;
        }
        let extent = (hi[0] - lo[0]).max(hi[1] - lo[1]);
        let cell_m = (extent / 2048.0).max(1.0);
        let nx = ((hi[0] - lo[0]) / cell_m).floor() as usize + 1;
        let ny = ((hi[1] - lo[1]) / cell_m).floor() as usize + 1;
        let cell_of =
            |v: f64, o: f64, n: usize| (((v - o) / cell_m).floor().max(0.0) as usize).min(n - 1);
        let ranges: Vec<_> = bounds
            .iter()
            .map(|b| {
                (
                    cell_of(b.min_m.x, lo[0], nx)..=cell_of(b.max_m.x, lo[0], nx),
                    cell_of(b.min_m.y, lo[1], ny)..=cell_of(b.max_m.y, lo[1], ny),
                )
            })
            .collect();
        let mut counts = vec![0u32; nx * ny + 1];
        for (xs, ys) in &ranges {
            for iy in ys.clone() {
                for ix in xs.clone() {
                    counts[iy * nx + ix + 1] += 1;
                }
            }
        }
        for i in 1..counts.len() {
            counts[i] += counts[i - 1];
        }
        let mut fill = counts.clone();
        let mut entries = vec![
            Entry {
                prim: 0,
                z_min: 0.0,
                z_max: 0.0
            };
            counts[nx * ny] as usize
        ];
        for (i, ((xs, ys), b)) in ranges.iter().zip(&bounds).enumerate() {
            // Rounded outwards so the f32 bounds stay conservative.
            let e = Entry {
                prim: i as u32,
                z_min: (b.min_m.z - 1e-3) as f32,
                z_max: (b.max_m.z + 1e-3) as f32,
            };
            for iy in ys.clone() {
                for ix in xs.clone() {
                    let c = iy * nx + ix;
                    entries[fill[c] as usize] = e;
                    fill[c] += 1;
                }
            }
        }
        let mut cell_z_max = vec![f32::NEG_INFINITY; nx * ny];
        for (c, z) in cell_z_max.iter_mut().enumerate() {
            let slice = &mut entries[counts[c] as usize..counts[c + 1] as usize];
            slice.sort_unstable_by(|a, b| a.z_min.total_cmp(&b.z_min));
            *z = slice
                .iter()
                .map(|e| e.z_max)
                .fold(f32::NEG_INFINITY, f32::max);
        }
        index.z_top_m = bounds
            .iter()
            .map(|b| b.max_m.z)
            .fold(f64::NEG_INFINITY, f64::max);
        index.cell_z_max = cell_z_max;
        index.origin_xy_m = lo;
        index.cell_m = cell_m;
        index.nx = nx;
        index.ny = ny;
        index.cell_start = counts;
        index.entries = entries;
        index
    }

    /// Nearest hit of `ray` (unit direction) within `max_range_m`: ground or primitive.
    pub fn cast(&self, ray: &Ray, max_range_m: f64) -> Option<RayHit> {
        let [hit] = self.cast_n([ray], max_range_m);
        hit
    }

    /// Nearest hits of a beam and a probe ray that stays within
    /// the margin (see [`with_margin`](Self::with_margin)) of it, in one grid walk (mixed pixels).
    pub fn cast_pair(&self, ray: &Ray, probe: &Ray, max_range_m: f64) -> [Option<RayHit>; 2] {
        self.cast_n([ray, probe], max_range_m)
    }

    /// Walks the cells of `rays[0]`; the others must stay within the margin of it.
    fn cast_n<const N: usize>(&self, rays: [&Ray; N], max_range_m: f64) -> [Option<RayHit>; N] {
        // Best so far per ray: (range, primitive index or None for the ground).
        let mut best: [Option<(f64, Option<u32>)>; N] = rays.map(|r| {
            self.scene
                .ground
                .intersect(r, 0.0, max_range_m)
                .map(|t| (t, None))
        });
        let mut t_best: [f64; N] = best.map(|b| b.map_or(max_range_m, |b| b.0));
        if self.nx > 0 {
            let prims = &self.scene.primitives;
            // Walk until the farthest ray ends; rays climbing above everything end there.
            let mut t_walk = 0.0f64;
            for (r, t) in rays.iter().zip(&t_best) {
                let mut t = *t;
                if r.direction.z > 0.0 {
                    t = t.min((self.z_top_m - r.origin_m.z) / r.direction.z + 1e-6);
                }
                t_walk = t_walk.max(t);
            }
            self.walk(rays[0], t_walk, |entries, cell_z_max, t_enter, t_exit| {
                let (mut zlo, mut zhi) = (f64::INFINITY, f64::NEG_INFINITY);
                for (r, tb) in rays.iter().zip(&t_best) {
                    for t in [t_enter, t_exit.min(*tb)] {
                        let z = r.origin_m.z + r.direction.z * t;
                        zlo = zlo.min(z);
                        zhi = zhi.max(z);
                    }
                }
                let (zlo, zhi) = (zlo as f32, zhi as f32);
                if cell_z_max < zlo {
                    return t_best.iter().any(|t| *t > t_exit);
                }
                for e in entries {
                    if e.z_min > zhi {
                        break;
                    }
                    if e.z_max < zlo {
                        continue;
                    }
                    let shape = &prims[e.prim as usize].shape;
                    for k in 0..N {
                        let t = match shape {
                            Shape::Cylinder(c) => c.intersect(rays[k], 0.0, t_best[k]),
                            Shape::Sphere(s) => s.intersect(rays[k], 0.0, t_best[k]),
                        };
                        if let Some(t) = t.filter(|t| *t < t_best[k]) {
                            t_best[k] = t;
                            best[k] = Some((t, Some(e.prim)));
                        }
                    }
                }
                t_best.iter().any(|t| *t > t_exit)
            });
        }
        let mut out = [None; N];
        for k in 0..N {
            out[k] = best[k].map(|(range_m, prim)| self.hit_record(rays[k], range_m, prim));
        }
        out
    }

    fn hit_record(&self, ray: &Ray, range_m: f64, prim: Option<u32>) -> RayHit {
        let p = ray.origin_m + ray.direction * range_m;
        match prim {
            None => RayHit {
                range_m,
                target: hit::GROUND,
                normal: self.scene.ground.normal(),
                primitive: None,
            },
            Some(i) => {
                let prim = &self.scene.primitives[i as usize];
                let normal = match &prim.shape {
                    Shape::Cylinder(c) => c.normal_at(&p),
                    Shape::Sphere(s) => s.normal_at(&p),
                };
                RayHit {
                    range_m,
                    target: prim.target,
                    normal,
                    primitive: Some(i),
                }
            }
        }
    }

    /// Visits the cells the ray crosses up to `t_end`, nearest first, calling
    /// `visit(entries, cell_z_max, t_enter, t_exit)` until it returns `false`.
    fn walk(&self, ray: &Ray, t_end: f64, mut visit: impl FnMut(&[Entry], f32, f64, f64) -> bool) {
        let (w, h) = (self.nx as f64 * self.cell_m, self.ny as f64 * self.cell_m);
        let o = [
            ray.origin_m.x - self.origin_xy_m[0],
            ray.origin_m.y - self.origin_xy_m[1],
        ];
        let d = [ray.direction.x, ray.direction.y];
        let (mut t0, mut t1) = (0.0f64, t_end);
        for (k, size) in [w, h].into_iter().enumerate() {
            if d[k] == 0.0 {
                if o[k] < 0.0 || o[k] > size {
                    return;
                }
            } else {
                let (ta, tb) = ((0.0 - o[k]) / d[k], (size - o[k]) / d[k]);
                t0 = t0.max(ta.min(tb));
                t1 = t1.min(ta.max(tb));
            }
        }
        if t0.is_nan() || t1.is_nan() || t0 > t1 {
            return;
        }
        let n = [self.nx, self.ny];
        let mut cell = [0usize; 2];
        let mut t_next = [f64::INFINITY; 2];
        let mut t_delta = [f64::INFINITY; 2];
        for k in 0..2 {
            let p = o[k] + d[k] * t0;
            cell[k] = ((p / self.cell_m).floor().max(0.0) as usize).min(n[k] - 1);
            if d[k] > 0.0 {
                t_next[k] = ((cell[k] + 1) as f64 * self.cell_m - o[k]) / d[k];
                t_delta[k] = self.cell_m / d[k];
            } else if d[k] < 0.0 {
                t_next[k] = (cell[k] as f64 * self.cell_m - o[k]) / d[k];
                t_delta[k] = -self.cell_m / d[k];
            }
        }
        let mut t_enter = t0;
        loop {
            let t_exit = t_next[0].min(t_next[1]).min(t1);
            let c = cell[1] * self.nx + cell[0];
            let slice = &self.entries[self.cell_start[c] as usize..self.cell_start[c + 1] as usize];
            if !visit(slice, self.cell_z_max[c], t_enter, t_exit) || t_exit >= t1 {
                return;
            }
            let k = if t_next[0] < t_next[1] { 0 } else { 1 };
            if d[k] > 0.0 {
                cell[k] += 1;
                if cell[k] >= n[k] {
                    return;
                }
            } else {
                if cell[k] == 0 {
                    return;
                }
                cell[k] -= 1;
            }
            t_enter = t_next[k];
            t_next[k] += t_delta[k];
        }
    }
}
