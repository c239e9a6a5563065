//! # trunkline
//!
//! Tree-trunk landmarks — an axis segment and a radius per tree — from LiDAR scans of
//! forests, after Song, Sun & Iagnemma, *Natural Landmark Extraction in Cluttered Forested
//! Environments*, with the fitting error of each trunk.
//!
//! This crate is the facade over the workspace, and holds the `trunkline` binary:
//! - [`trunkline_core`] — [`geometry`], [`scan`], [`params`], [`trunk`], [`localize`]: the
//!   pipeline a robot embeds, with no I/O;
//! - [`trunkline_io`] — [`io`]: LAS/LAZ, MCAP and PointCloud2, Foxglove, images, meshes;
//! - [`trunkline_sim`] — [`sim`], [`eval`]: the forest simulator and the evaluation;
//! - [`trunkline_camera`] — [`crown`], [`branch`], [`imaging`]: the camera modules;
//! - [`trunkline_report`] — [`report`]: fitting-error reports.

#![deny(missing_docs)]

pub use trunkline_camera::{branch, crown, imaging};
pub use trunkline_core::{error, geometry, params, scan, stems, trunk, validate, Error, Result};
pub use trunkline_report as report;
pub use trunkline_sim as sim;
pub use trunkline_sim::eval;

/// Registration and odometry from trunk landmarks ([`trunkline_core::localize`]), with
/// the simulator's pose pairs and paths as [`localize::simulate`].
pub mod localize {
    pub use trunkline_core::localize::*;
    pub use trunkline_sim::localize_sim as simulate;
}

/// File formats ([`trunkline_io`]), with the simulator's truth sidecar as [`io::truth`].
pub mod io {
    pub use trunkline_io::*;
    pub use trunkline_sim::truth_file as truth;
}
