//! # trunkline-camera
//!
//! The camera modules of trunkline, sharing its geometry:
//! - [`crown`]: tree-crown reconstruction from two UAV images, after Xu et al., *3D
//!   Reconstruction of Tree-Crown Based on the UAV Aerial Images*, and Sun et al., *3D
//!   reconstruction of tree and limb based on aerial image of UAV*;
//! - [`branch`]: fruit-tree branch reconstruction from a stereo pair, after *Rapid tree
//!   model reconstruction for fruit harvesting robot system based on binocular stereo
//!   vision*;
//! - [`imaging`]: the image primitives both use (gradients, morphology, integral images,
//!   distance transforms, thresholds).

#![deny(missing_docs, unreachable_pub)]

pub mod branch;
pub mod crown;
pub mod imaging;

pub(crate) use trunkline_core::{geometry, Error, Result};
