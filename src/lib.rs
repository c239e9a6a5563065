//! # trunkline
//!
//! Tree-trunk landmarks — an axis segment and a radius per tree — from LiDAR scans of
//! forests, after Song, Sun & Iagnemma, *Natural Landmark Extraction in Cluttered Forested
//! Environments* (paper 003), with the fitting error of each trunk (eq. 13).
//!
//! Layout (DESIGN.md §4): [`geometry`] shared math; [`scan`] points, rows, sensors;
//! [`sim`] forest scenes and a ray caster; [`io`] file formats; [`crown`] tree crowns from
//! two UAV images; [`imaging`] image primitives. The core does no I/O.

pub mod branch;
pub mod crown;
pub mod error;
pub mod eval;
pub mod geometry;
pub mod imaging;
pub mod io;
pub mod localize;
pub mod params;
pub mod report;
pub mod scan;
pub mod sim;
pub mod stems;
pub mod trunk;

pub use error::{Error, Result};
