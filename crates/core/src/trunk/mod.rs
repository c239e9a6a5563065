//! The trunk extraction pipeline of Song et al. (Song, Sun & Iagnemma), docs/pipeline.md.
//!
//! Per row, as the rows stream in:
//! 1. [`segment`] — split each row at missing beams and by the occlusion distance D_t
//!    (a spinning LiDAR's ring first has its azimuth seam moved to a break, [`seam`]);
//! 2. [`section`] — keep segments narrower than 2 R_max and stack them into tree
//!    sections over adjacent rows; close a section when a row passes it by, drop it if
//!    it is not tall enough ([`section_data`]: a section's segments and points).
//!
//! Per closed section, in parallel:
//! 3. [`circle`] — a circle per segment from its angular span (R_sub, R_sup) and a
//!    fixed-radius centre fit, checked for convexity;
//! 4. [`axis`] — a 3D line through the valid centres, iterated with step 3 until the
//!    direction settles; a section whose segments give too few radii of their own gets
//!    one radius for all of them ([`common_radius`], our addition).
//!
//! At the end of the scan, optionally, [`cross`] runs stages 1–4 along the columns
//! where a nodding scanner's rows cross trunks steeply (our addition); then:
//! 5. [`cluster`] — group sections of one tree by axis distance (eqs. 8–12) and label
//!    the clusters WHOLE, NON_BRANCHED or BRANCHED;
//! 6. [`integrate`] — drop branch sections, merge bottom-up while the orientation holds,
//!    re-fit the axis and compute the fitting error e_k (eq. 13).
//!
//! Then, our addition, [`dbh`] measures each trunk's diameter at breast height on the
//! ground model of [`ground`], whose candidates the rows leave as they stream in.
//!
//! [`Extractor`] composes the stages; [`extract`] runs it over a scan in memory; [`stats`]
//! holds what an extraction gives.

pub mod axis;
pub mod circle;
pub mod cluster;
pub mod common_radius;
pub mod cross;
pub mod dbh;
pub mod extractor;
pub mod ground;
pub mod integrate;
pub mod membership;
pub mod one_sided;
pub mod seam;
pub mod section;
pub mod section_data;
pub mod segment;
pub mod sparse;
pub mod stats;

pub use cluster::Label;
pub use extractor::{extract, Extraction, Extractor, StageTimings, Stats};
pub use integrate::Trunk;
pub use membership::TrunkMembership;
