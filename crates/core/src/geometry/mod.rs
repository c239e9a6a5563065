//! Shared geometry: line and circle fits, rotations, the frustum mesh.
//!
//! Used by the LiDAR pipeline (`trunk`), the camera modules (`crown`, `branch`) and the
//! writers. No I/O here.

pub mod circle;
pub mod frame;
pub mod homography;
pub mod line3;
pub mod mesh;
pub mod polyline;

pub use circle::{
    arc_coverage_rad, circle_through_3, fit_circle_fixed_radius, fit_circle_geometric,
    fit_circle_kasa, fit_circle_robust, CircleFit, RobustCircle, RobustCircleOptions,
};
pub use frame::{orthonormal_basis, rotation_y_to, Basis};
pub use homography::{fit_homography_dlt, mean_registration_error, Homography};
pub use line3::{fit_line3, fit_line3_iter, Line3, LineFit, LineMoments, MomentLine};
pub use mesh::{frustum, TriMesh};

/// 3D vector in metres (f64).
pub type Vec3 = nalgebra::Vector3<f64>;
/// 2D vector in metres (f64).
pub type Vec2 = nalgebra::Vector2<f64>;
