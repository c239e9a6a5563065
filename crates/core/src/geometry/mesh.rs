//! Triangle meshes and the 12-sided frustum module of the stereo fruit-tree paper §4.1–4.2.
//!
//! The same frustum draws LiDAR trunk landmarks, crown-model limbs and fruit-tree branches.

use super::{rotation_y_to, Vec3};

/// Sides of the paper's prism module.
pub const FRUSTUM_SIDES: usize = 12;

/// An indexed triangle mesh, vertices in metres, faces counter-clockwise seen from outside.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriMesh {
    /// Vertex positions.
    pub vertices: Vec<Vec3>,
    /// Triangles as indices into `vertices`.
    pub faces: Vec<[u32; 3]>,
}

impl TriMesh {
    /// Appends `other`, re-indexing its faces.
    pub fn append(&mut self, other: &TriMesh) {
        let base = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.faces.extend(
            other
                .faces
                .iter()
                .map(|f| [f[0] + base, f[1] + base, f[2] + base]),
        );
    }

    /// True when the mesh has no faces.
    pub fn is_empty(&self) -> bool {
        self.faces.is_empty()
    }
}

/// A closed frustum ("12-prism") from `bottom_m` with radius `r_bottom_m` to `top_m` with
/// radius `r_top_m` (the stereo fruit-tree paper §4.1: the module is built at the origin along +Y with
/// `h = |p2 − p1|`, ring vertices `(R cos 2kπ/12, y, R sin 2kπ/12)`; §4.2: placed by two
/// rotations and one translation).
///
/// Vertices: 12 on the bottom ring, then 12 on the top ring (24 in all); caps are fans
/// over the rings. Returns `None` when the ends coincide, a radius is negative or a value
/// is not finite.
///
/// # Examples
/// ```
/// use trunkline_core::geometry::{frustum, Vec3};
/// let m = frustum(Vec3::zeros(), 0.2, Vec3::new(0.0, 0.0, 2.0), 0.1).unwrap();
/// assert_eq!(m.vertices.len(), 24);
/// assert_eq!(m.faces.len(), 2 * 12 + 2 * 10);
/// ```
pub fn frustum(bottom_m: Vec3, r_bottom_m: f64, top_m: Vec3, r_top_m: f64) -> Option<TriMesh> {
    let axis = top_m - bottom_m;
    let h = axis.norm();
    let finite = [r_bottom_m, r_top_m, h].iter().all(|v| v.is_finite());
    if !finite || h <= 0.0 || r_bottom_m < 0.0 || r_top_m < 0.0 {
        return None;
    }
    let rotation = rotation_y_to(axis)?;
    let n = FRUSTUM_SIDES;
    let mut vertices = Vec::with_capacity(2 * n);
    for (y, r) in [(0.0, r_bottom_m), (h, r_top_m)] {
        for k in 0..n {
            let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
            let local = Vec3::new(r * a.cos(), y, r * a.sin());
            vertices.push(rotation * local + bottom_m);
        }
    }
    let n32 = n as u32;
    let mut faces = Vec::with_capacity(4 * n - 4);
    for k in 0..n32 {
        let k1 = (k + 1) % n32;
        // Ring angle runs from +X towards +Z about +Y, i.e. clockwise seen from +Y:
        // outward-facing side triangles are (b_k, t_k, t_k1) and (b_k, t_k1, b_k1).
        faces.push([k, n32 + k, n32 + k1]);
        faces.push([k, n32 + k1, k1]);
    }
    for k in 1..n32 - 1 {
        faces.push([0, k, k + 1]); // bottom cap, facing −Y
        faces.push([n32, n32 + k + 1, n32 + k]); // top cap, facing +Y
    }
    Some(TriMesh { vertices, faces })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vertices_lie_at_radius_from_axis_and_faces_point_out() {
        let (b, t) = (Vec3::new(1.0, -2.0, 0.5), Vec3::new(1.5, -1.0, 3.0));
        let m = frustum(b, 0.3, t, 0.1).unwrap();
        let axis = (t - b).normalize();
        for (i, v) in m.vertices.iter().enumerate() {
            let r = axis.cross(&(v - b)).norm();
            let want = if i < 12 { 0.3 } else { 0.1 };
            assert!((r - want).abs() < 1e-12, "vertex {i}: {r}");
            let along = (v - b).dot(&axis);
            let want_h = if i < 12 { 0.0 } else { (t - b).norm() };
            assert!((along - want_h).abs() < 1e-12);
        }
        // Closed mesh: signed volume is positive and close to the frustum's.
        let vol: f64 = m
            .faces
            .iter()
            .map(|f| {
                let [a, b, c] = f.map(|i| m.vertices[i as usize]);
                a.dot(&b.cross(&c)) / 6.0
            })
            .sum();
        let h = (t - b).norm();
        let polygon = |r: f64| 0.5 * 12.0 * r * r * (std::f64::consts::TAU / 12.0).sin();
        let (a1, a2) = (polygon(0.3), polygon(0.1));
        let want = h / 3.0 * (a1 + a2 + (a1 * a2).sqrt());
        assert!((vol - want).abs() < 1e-9, "{vol} vs {want}");
    }

    #[test]
    fn rejects_degenerate_frustum() {
        assert!(frustum(Vec3::zeros(), 0.1, Vec3::zeros(), 0.1).is_none());
        assert!(frustum(Vec3::zeros(), -0.1, Vec3::z(), 0.1).is_none());
        assert!(frustum(Vec3::zeros(), f64::NAN, Vec3::z(), 0.1).is_none());
    }
}
