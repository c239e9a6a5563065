//! Fruit-tree branch reconstruction from a binocular stereo pair (paper 002).
pub mod cost;
pub mod disparity;
pub mod evaluate;
pub mod params;
pub mod prefilter;
pub mod speckle;
pub use disparity::{compute_disparity, DisparityMap, DisparityStats};
pub use evaluate::{score_disparity, DisparityScore};
pub use params::*;
