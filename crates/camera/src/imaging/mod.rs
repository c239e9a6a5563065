//! Image primitives shared by the camera modules (`crown`, `branch`). In-memory images
//! only (the `image` crate's buffers); loading lives in `io::image`.

pub mod distance;
pub mod gradient;
pub mod integral;
pub mod morphology;
pub mod threshold;

pub use distance::{euclidean_distance, DistanceMap};
pub use integral::{IntegralImage, WindowSums};
pub use threshold::otsu_level;
