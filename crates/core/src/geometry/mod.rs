//! Shared geometry: line and circle fits, rotations, the frustum mesh, and the median
//! the stages take of their residuals and heights.
//!
//! Used by the LiDAR pipeline (`trunk`), the camera modules (`crown`, `branch`) and the
//! writers. No I/O here.

pub mod circle;
pub mod circle_robust;
pub mod frame;
pub mod homography;
pub mod line3;
pub mod mesh;
pub mod polyline;
pub mod rounding;

pub use circle::{fit_circle_fixed_radius, fit_circle_geometric, fit_circle_kasa, CircleFit};
pub use circle_robust::{
    arc_coverage_rad, circle_through_3, fit_circle_robust, RobustCircle, RobustCircleOptions,
};
pub use frame::{orthonormal_basis, rotation_y_to, Basis};
pub use homography::{fit_homography_dlt, mean_registration_error, Homography};
pub use line3::{fit_line3, fit_line3_iter, Line3, LineFit, LineMoments, MomentLine};
pub use mesh::{frustum, TriMesh};
pub use rounding::{floor_i64, round_div_i64, round_i64};

/// 3D vector in metres (f64).
pub type Vec3 = nalgebra::Vector3<f64>;
/// 2D vector in metres (f64).
pub type Vec2 = nalgebra::Vector2<f64>;

/// Median of `v`: the middle value, the mean of the two middle ones for an even count;
/// `None` when empty. Sorts `v` (NaN last, by `total_cmp`).
///
/// ```
/// use trunkline_core::geometry::median;
/// assert_eq!(median(vec![5.0, 1.0, 3.0]), Some(3.0));
/// assert_eq!(median(vec![4.0, 1.0, 3.0, 2.0]), Some(2.5));
/// assert_eq!(median(Vec::new()), None);
/// ```
pub fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(0.5 * (v[n / 2] + v[(n - 1) / 2]))
}
