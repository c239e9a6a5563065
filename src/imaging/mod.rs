//! Image primitives shared by the camera modules (`crown`, `branch`). In-memory images
//! only (the `image` crate's buffers); loading lives in `io::image`.

pub mod gradient;
pub mod morphology;
