//! Analytic ray–primitive intersections: finite cylinder (trunk pieces), sphere (joints,
//! leaves, shrubs, stones) and the ground plane, plus the segment distances used to keep
//! trees apart and to check points against the truth.
//!
//! Rays are `origin + t · direction` with a unit direction, so `t` is the range in metres.
//! Quadratics use the cancellation-free root form, so hits are exact to ~1e-12 m.

use crate::geometry::Vec3;

/// A ray with a unit direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// Start point, metres.
    pub origin_m: Vec3,
    /// Unit direction.
    pub direction: Vec3,
}

/// Axis-aligned bounding box, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Lower corner, metres.
    pub min_m: Vec3,
    /// Upper corner, metres.
    pub max_m: Vec3,
}

/// A closed finite cylinder (flat caps) from `base_m` along `axis` for `length_m`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cylinder {
    /// Centre of the bottom cap, metres.
    pub base_m: Vec3,
    /// Unit axis direction, bottom to top.
    pub axis: Vec3,
    /// Axis length, metres.
    pub length_m: f64,
    /// Radius, metres.
    pub radius_m: f64,
}

/// A sphere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    /// Centre, metres.
    pub center_m: Vec3,
    /// Radius, metres.
    pub radius_m: f64,
}

/// The ground plane z = `slope_x`·x + `slope_y`·y + `height_m` (world frame, Z up).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GroundPlane {
    /// ∂z/∂x, dimensionless (tan of the slope along X).
    pub slope_x: f64,
    /// ∂z/∂y, dimensionless.
    pub slope_y: f64,
    /// Height at the world origin, metres.
    pub height_m: f64,
}

/// Smaller root first of `a t² + 2 b t + c = 0` (half-b form), without cancellation.
#[inline]
fn quadratic_roots(a: f64, b: f64, c: f64) -> Option<(f64, f64)> {
    let disc = b * b - a * c;
    if disc.is_nan() || disc < 0.0 || a == 0.0 {
        return None;
    }
    let q = -(b + b.signum() * disc.sqrt());
    if q == 0.0 {
        return Some((0.0, 0.0));
    }
    let (t1, t2) = (q / a, c / q);
    Some(if t1 <= t2 { (t1, t2) } else { (t2, t1) })
}

impl Cylinder {
    /// The cylinder from `bottom_m` to `top_m`; `None` if degenerate or not finite.
    pub fn from_segment(bottom_m: Vec3, top_m: Vec3, radius_m: f64) -> Option<Self> {
        let d = top_m - bottom_m;
        let length_m = d.norm();
        let ok = length_m.is_finite() && length_m > 0.0 && radius_m.is_finite() && radius_m > 0.0;
        ok.then(|| Cylinder {
            base_m: bottom_m,
            axis: d / length_m,
            length_m,
            radius_m,
        })
    }

    /// Centre of the top cap, metres.
    pub fn top_m(&self) -> Vec3 {
        self.base_m + self.axis * self.length_m
    }

    /// Nearest hit with `t` in `[t_min, t_max]`, metres; side or caps.
    pub fn intersect(&self, ray: &Ray, t_min: f64, t_max: f64) -> Option<f64> {
        let a = self.axis;
        let w = ray.origin_m - self.base_m;
        let (da, wa) = (ray.direction.dot(&a), w.dot(&a));
        let dp = ray.direction - a * da;
        let wp = w - a * wa;
        let r2 = self.radius_m * self.radius_m;
        let mut best: Option<f64> = None;
        if let Some((t1, t2)) = quadratic_roots(dp.dot(&dp), wp.dot(&dp), wp.dot(&wp) - r2) {
            for t in [t1, t2] {
                let h = wa + t * da;
                if t >= t_min && t <= t_max && (0.0..=self.length_m).contains(&h) {
                    best = Some(t);
                    break;
                }
            }
        }
        if da != 0.0 {
            for h in [0.0, self.length_m] {
                let t = (h - wa) / da;
                if t >= t_min && t <= best.unwrap_or(t_max) {
                    let q = wp + dp * t;
                    if q.dot(&q) <= r2 {
                        best = Some(t);
                    }
                }
            }
        }
        best
    }

    /// Outward unit normal at a surface point `p`.
    pub fn normal_at(&self, p: &Vec3) -> Vec3 {
        let w = p - self.base_m;
        let h = w.dot(&self.axis);
        let radial = w - self.axis * h;
        let on_side = radial.norm() >= self.radius_m * (1.0 - 1e-6);
        if on_side || (h > 1e-9 && h < self.length_m - 1e-9) {
            radial.try_normalize(0.0).unwrap_or(self.axis)
        } else if h <= 1e-9 {
            -self.axis
        } else {
            self.axis
        }
    }

    /// Bounding box (conservative: endpoints ± radius).
    pub fn bounds(&self) -> Aabb {
        let (p, q) = (self.base_m, self.top_m());
        let r = Vec3::repeat(self.radius_m);
        Aabb {
            min_m: p.inf(&q) - r,
            max_m: p.sup(&q) + r,
        }
    }
}

impl Sphere {
    /// Nearest hit with `t` in `[t_min, t_max]`, metres.
    pub fn intersect(&self, ray: &Ray, t_min: f64, t_max: f64) -> Option<f64> {
        let oc = ray.origin_m - self.center_m;
        let c = oc.dot(&oc) - self.radius_m * self.radius_m;
        let (t1, t2) = quadratic_roots(1.0, oc.dot(&ray.direction), c)?;
        [t1, t2].into_iter().find(|t| *t >= t_min && *t <= t_max)
    }

    /// Outward unit normal at a surface point `p`.
    pub fn normal_at(&self, p: &Vec3) -> Vec3 {
        (p - self.center_m).try_normalize(0.0).unwrap_or(Vec3::z())
    }

    /// Bounding box.
    pub fn bounds(&self) -> Aabb {
        let r = Vec3::repeat(self.radius_m);
        Aabb {
            min_m: self.center_m - r,
            max_m: self.center_m + r,
        }
    }
}

impl GroundPlane {
    /// A flat plane at `height_m`.
    pub fn flat(height_m: f64) -> Self {
        GroundPlane {
            slope_x: 0.0,
            slope_y: 0.0,
            height_m,
        }
    }

    /// Ground height at (x, y), metres.
    #[inline]
    pub fn height_at(&self, x_m: f64, y_m: f64) -> f64 {
        self.slope_x * x_m + self.slope_y * y_m + self.height_m
    }

    /// Upward unit normal.
    pub fn normal(&self) -> Vec3 {
        Vec3::new(-self.slope_x, -self.slope_y, 1.0).normalize()
    }

    /// Steepest slope angle, radians.
    pub fn slope_rad(&self) -> f64 {
        self.slope_x.hypot(self.slope_y).atan()
    }

    /// Hit with `t` in `[t_min, t_max]`, metres, from either side.
    pub fn intersect(&self, ray: &Ray, t_min: f64, t_max: f64) -> Option<f64> {
        let n = Vec3::new(-self.slope_x, -self.slope_y, 1.0);
        let denom = n.dot(&ray.direction);
        if denom == 0.0 {
            return None;
        }
        let t = (self.height_m - n.dot(&ray.origin_m)) / denom;
        (t >= t_min && t <= t_max).then_some(t)
    }
}

/// Distance from `p` to the segment `a`–`b`, metres.
pub fn point_segment_distance(p: &Vec3, a: &Vec3, b: &Vec3) -> f64 {
    let ab = b - a;
    let len2 = ab.dot(&ab);
    let s = if len2 > 0.0 {
        ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * s)).norm()
}

/// Shortest distance between segments `p0`–`p1` and `q0`–`q1`, metres (Ericson,
/// *Real-Time Collision Detection* §5.1.9).
pub fn segment_segment_distance(p0: &Vec3, p1: &Vec3, q0: &Vec3, q1: &Vec3) -> f64 {
    let d1 = p1 - p0;
    let d2 = q1 - q0;
    let r = p0 - q0;
    let (a, e, f) = (d1.dot(&d1), d2.dot(&d2), d2.dot(&r));
    if a <= 1e-18 && e <= 1e-18 {
        return r.norm();
    }
    if a <= 1e-18 {
        return point_segment_distance(p0, q0, q1);
    }
    if e <= 1e-18 {
        return point_segment_distance(q0, p0, p1);
    }
    let c = d1.dot(&r);
    let b = d1.dot(&d2);
    let denom = a * e - b * b;
    let mut s = if denom > 1e-18 {
        ((b * f - c * e) / denom).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mut t = (b * s + f) / e;
    if t < 0.0 {
        t = 0.0;
        s = (-c / a).clamp(0.0, 1.0);
    } else if t > 1.0 {
        t = 1.0;
        s = ((b - c) / a).clamp(0.0, 1.0);
    }
    ((p0 + d1 * s) - (q0 + d2 * t)).norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_distance_matches_brute_force() {
        let cases = [
            (
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 0.0, 0.0),
                Vec3::new(0.5, 1.0, -1.0),
                Vec3::new(0.5, 1.0, 1.0),
            ),
            (
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(0.0, 0.0, 3.0),
                Vec3::new(2.0, 0.0, 4.0),
                Vec3::new(3.0, 1.0, 6.0),
            ),
            (
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 1.0, 0.0),
                Vec3::new(0.0, 1.0, 0.5),
                Vec3::new(1.0, 2.0, 0.5),
            ),
        ];
        for (p0, p1, q0, q1) in cases {
            let mut best = f64::INFINITY;
            for i in 0..=400 {
                for j in 0..=400 {
                    let p = p0 + (p1 - p0) * (i as f64 / 400.0);
                    let q = q0 + (q1 - q0) * (j as f64 / 400.0);
                    best = best.min((p - q).norm());
                }
            }
            let d = segment_segment_distance(&p0, &p1, &q0, &q1);
            assert!(d <= best + 1e-12 && best - d < 1e-2, "{d} vs {best}");
        }
    }

    #[test]
    fn cylinder_cap_and_normal() {
        // Looking straight down on a vertical cylinder top at z = 2 from z = 5.
        let c = Cylinder::from_segment(Vec3::zeros(), Vec3::new(0.0, 0.0, 2.0), 0.5).unwrap();
        let ray = Ray {
            origin_m: Vec3::new(0.1, 0.2, 5.0),
            direction: -Vec3::z(),
        };
        let t = c.intersect(&ray, 0.0, 10.0).unwrap();
        assert!((t - 3.0).abs() < 1e-12);
        assert!((c.normal_at(&Vec3::new(0.1, 0.2, 2.0)) - Vec3::z()).norm() < 1e-12);
        assert!((c.normal_at(&Vec3::new(0.5, 0.0, 1.0)) - Vec3::x()).norm() < 1e-12);
        assert!(Cylinder::from_segment(Vec3::zeros(), Vec3::zeros(), 0.1).is_none());
    }
}
