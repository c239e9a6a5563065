//! # trunkline-core
//!
//! Tree-trunk landmarks — an axis segment and a radius per tree — from LiDAR scans of
//! forests, after Song, Sun & Iagnemma, *Natural Landmark Extraction in Cluttered Forested
//! Environments*, with the fitting error of each trunk. This is the part a robot embeds:
//! it does no I/O and depends on no file-format, image or command-line crate.
//!
//! - [`geometry`]: shared math (line and circle fits, frames, meshes);
//! - [`scan`]: points, rows, sensor models, virtual rows for unorganised clouds;
//! - [`params`]: the pipeline's parameters, defaults from the paper;
//! - [`trunk`]: the pipeline, one stage per module, and the streaming [`trunk::Extractor`];
//! - [`localize`]: trunk-landmark registration and odometry;
//! - [`validate`]: the range checks and the TOML loader every parameter struct uses.

#![deny(missing_docs, unreachable_pub)]

pub mod error;
pub mod geometry;
pub mod localize;
pub mod params;
pub mod scan;
pub mod stems;
pub mod trunk;
pub mod validate;

#[cfg(test)]
mod test_rng;

pub use error::{Error, Result};
