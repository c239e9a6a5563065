//! File formats: LAS/LAZ scans, images, meshes, atomic output files.
//!
//! Readers validate everything they hand to the core; writers go through
//! [`atomic::write_atomic`] so that a failed run leaves no half-written file.

#![deny(missing_docs, unreachable_pub)]

pub mod atomic;
pub mod image;
pub mod mesh;
pub mod middlebury;
pub mod multiview;
pub mod pfm;
pub mod regular;

pub use atomic::write_atomic;
pub mod crs;
pub mod extra_bytes;
pub mod labelled;
pub mod landmarks;
pub mod las;
mod las_guard;
pub mod las_points;

pub use self::las::{
    read_las, read_las_info, stage_las, stream_las_rows, write_las, LasInfo, LasScan, RowSink,
};
pub mod foxglove;
pub mod mcap;
pub mod pointcloud2;
pub mod rows;
pub use rows::{ReadOptions, RowProvenance};
pub mod scans;
pub mod stdin;
pub mod tree_list;
pub use scans::{open_scans, read_scan_at, FileScan, OpenOptions, ScanFile, ScanFormat};
pub mod tree_map;

pub(crate) use trunkline_core::{geometry, scan, trunk, Error, Result};
