//! Parameters of the multi-view stem pipeline (`[stems]` in the TOML parameters).
//!
//! Sources: breast height 1.3 m is the IUFRO / FAO convention; the DBH band of ±0.25 m
//! is TreeLS's `tlsInventory` default (`dh = 1.3`, `dw = 0.5`); the ground filter is
//! the progressive morphological filter of Zhang et al., "A progressive morphological
//! filter for removing nonground measurements from airborne LIDAR data" (2003), with
//! windows and thresholds of our choosing; the rest are our choices, measured on
//! simulated submaps (see `tests/stems.rs`).

use crate::{Error, Result};
use serde::{Deserialize, Serialize};

/// How `extract` treats a LAS/LAZ cloud without row/column dimensions.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ViewMode {
    /// Decide from the cloud ([`super::detect`]).
    #[default]
    Auto,
    /// Always the stem pipeline (registered plots, SLAM submaps).
    Multiview,
    /// Always virtual rows from the origin.
    SingleView,
}

/// Parameters of [`super::extract_stems`]. Lengths in metres, angles in radians.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StemParams {
    /// Multi-view decision for LAS/LAZ clouds without rows. Default `auto`.
    pub view: ViewMode,
    /// Ground grid cell, metres. Default 0.5 (our choice: a trunk footprint is smaller,
    /// a 30° slope rises 0.29 m across it).
    pub ground_cell_m: f64,
    /// Steepest terrain the morphological filter keeps as ground, radians (Zhang et al.'s
    /// slope parameter s = tan of it). Default 35° = 0.611 (slopes of 25–30° survive).
    pub ground_max_slope_rad: f64,
    /// Largest morphological window, metres: wider objects than this standing on the
    /// ground are taken for ground. Default 17.0 (our choice: windows of 3, 5, 9, 17 and
    /// 33 cells; plots with the ground removed under the crowns keep it only near the
    /// stems, and crown-only areas up to 16 m across are then not taken for ground).
    /// Windows are clipped at the cloud's edges: on a slope steeper than
    /// `ground_max_dh_m` over half a window the strip along the uphill edge loses its
    /// top (30°: up to the last 8 m of a plot); lower it for small steep plots.
    pub ground_max_window_m: f64,
    /// Initial elevation threshold dh₀ of the filter, metres. Default 0.3 (our choice).
    pub ground_initial_dh_m: f64,
    /// Largest elevation threshold dh_max, metres. Default 3.0 (our choice).
    pub ground_max_dh_m: f64,
    /// Lowest slice above the ground, metres. Default 0.3 (above grass and litter).
    pub min_height_m: f64,
    /// Highest slice above the ground, metres. Default 4.0 (below most live crowns).
    pub max_height_m: f64,
    /// Slice thickness, metres. Default 0.1 (our choice; ITSMe's `dbh_pc` uses 0.06).
    pub slice_thickness_m: f64,
    /// DBSCAN neighbourhood radius in a slice, metres. Default 0.08 (our choice: below
    /// the gap between neighbouring stems, above the point spacing of a 10 m TLS plot).
    pub cluster_eps_m: f64,
    /// DBSCAN core-point neighbours (the point itself included). Default 3 (dimension +
    /// 1, the usual least for DBSCAN in the plane): a point of one scan line crossing a
    /// slice is then a core point when its two neighbours on the line lie within
    /// `cluster_eps_m`, for a line spacing d·Δθ/cos α (range d, beam step Δθ, incidence
    /// α) up to `cluster_eps_m`, about 18 m for a 0.25° scanner; with 4 it had to be
    /// half that, so a stem one station sees from 10–12 m gave no cluster, and nearer
    /// ones lost their silhouette points and with them arc coverage.
    pub cluster_min_points: u32,
    /// Fewest inliers of a slice circle. Default 5 (our choice: a stem 7 m from a robot's
    /// nodding scanner gives 5–9 points per 0.1 m slice).
    pub min_circle_points: u32,
    /// Inlier distance of the robust circle fit (RANSAC threshold and Huber scale),
    /// metres. Default 0.02 (registration error plus bark roughness).
    pub circle_inlier_m: f64,
    /// RANSAC samples per cluster, at most. Default 150.
    pub ransac_samples: u32,
    /// RANSAC of a slice circle stops once a better consensus than the best so far is
    /// this unlikely to be left undrawn (the adaptive trial count of Fischler & Bolles,
    /// "Random sample consensus", 1981): 7 samples for 80 % inliers, 35 for half; 1
    /// draws all `ransac_samples`. Default 0.99 (the usual choice).
    pub ransac_confidence: f64,
    /// Samples drawn before `ransac_confidence` may stop RANSAC. Default 50 (our choice:
    /// three noisy points on a short arc give a poor circle even when all are on the
    /// stem, so a sparse slice needs more samples than the trial count assumes; with no
    /// floor, merged simulated submaps of three scans lost one stem in 26).
    pub ransac_min_samples: u32,
    /// Smallest stem radius, metres. Default 0.025.
    pub min_radius_m: f64,
    /// Largest stem radius, metres. Default 0.5 (R_max of Song, Sun & Iagnemma).
    pub max_radius_m: f64,
    /// A slice circle needs inliers over at least this arc, radians. Default 90° = 1.571
    /// (our choice: stems cut by the plot's edge keep about 140°).
    pub min_arc_coverage_rad: f64,
    /// Largest RMS residual of a slice circle's inliers, metres. Default 0.012.
    pub max_circle_rms_m: f64,
    /// Smallest share of the cluster's points that are inliers. Default 0.3.
    pub min_inlier_share: f64,
    /// Stacking: largest horizontal centre shift between chained circles, metres.
    /// Default 0.08.
    pub max_centre_shift_m: f64,
    /// Stacking: largest radius change between chained circles, as a share of the
    /// radius, plus 1 cm. Default 0.25.
    pub max_radius_change: f64,
    /// Stacking: slices a chain may skip (occlusion). Default 4.
    pub max_gap_slices: u32,
    /// Fewest circles of a stem. Default 8 (our choice: 0.8 m of 0.1 m slices; shrubs and
    /// branch clusters chained into 6–7 circles in the plots tried).
    pub min_stem_circles: u32,
    /// Largest stem lean from vertical, radians. Default 20° = 0.349 (our choice: low
    /// shrubs chain into short leaning columns of 22–34° in simulated plots; the stems
    /// of the real plots lean under 5°, simulated ones up to 15°).
    pub max_tilt_rad: f64,
    /// Largest |e_k| of a stem (the mean signed distance of its points to its axis
    /// cylinder, eq. 13 of Song, Sun & Iagnemma), metres: the points are inliers of
    /// their slice circles, so a chain whose points sit farther from one straight
    /// cylinder than this is not one stem (branches and shrubs chained together), or
    /// is a trunk bent above breast height, then cut to its longest lower part within
    /// the bound. Default 0.025 (our choice; stems of the real plots measure 0–13 mm).
    pub max_fitting_error_m: f64,
    /// Breast height above the ground on the stem's uphill side, metres. Default 1.3
    /// (IUFRO / FAO; 1.37 = 4.5 ft in the US).
    pub breast_height_m: f64,
    /// Half the height of the band whose circles give the DBH, metres. Default 0.25
    /// (TreeLS `tlsInventory`, `dw = 0.5`).
    pub dbh_band_half_m: f64,
    /// Side of the square tiles a large cloud's stems are found in, metres
    /// ([`super::extract_stems_tiled`]); each tile also takes the points of a border
    /// around it ([`super::tiles::tile_overlap_m`]) and keeps the stems whose breast-height
    /// position it holds. Default 30.0 (our choice: a border of 2.2 m adds 31% to a tile's
    /// area, and a tile of a dense 1 ha plot holds a few million points).
    pub tile_size_m: f64,
    /// Memory for the points kept while a LAS/LAZ file is read, MiB: beyond it they go
    /// to a temporary file in the system's temporary folder and are read back in 32 m
    /// blocks (the height band too, and the ground candidates beyond it), so that a
    /// plot of any size is read in bounded memory. Default 768 (our choice: a 20 M-point
    /// plot stays in memory; plots of 100 M and 200 M points peak near 0.9 GB).
    pub read_memory_mib: u32,
    /// Multi-view detection: angular cell of the occlusion test, radians. Default
    /// 0.25° = 0.00436 (our choice: the beam step of common scanners).
    pub detect_cell_rad: f64,
    /// Multi-view detection: a point is hidden when a point of its angular cell is
    /// nearer by more than this, metres. Default 0.1 (below the diameter of thin stems).
    pub detect_margin_m: f64,
    /// Multi-view detection: the cloud is multi-view when at least this share of its
    /// points between `min_height_m` and `max_height_m` is hidden. Default 0.1 (measured:
    /// single scans 0.000–0.01, the two registered TLS plots tried 0.25 and 0.89, three
    /// merged simulated scans 0.35).
    pub detect_min_hidden_share: f64,
}

impl Default for StemParams {
    fn default() -> Self {
        StemParams {
            view: ViewMode::Auto,
            ground_cell_m: 0.5,
            ground_max_slope_rad: 35f64.to_radians(),
            ground_max_window_m: 17.0,
            ground_initial_dh_m: 0.3,
            ground_max_dh_m: 3.0,
            min_height_m: 0.3,
            max_height_m: 4.0,
            slice_thickness_m: 0.1,
            cluster_eps_m: 0.08,
            cluster_min_points: 3,
            min_circle_points: 5,
            circle_inlier_m: 0.02,
            ransac_samples: 150,
            ransac_confidence: 0.99,
            ransac_min_samples: 50,
            min_radius_m: 0.025,
            max_radius_m: 0.5,
            min_arc_coverage_rad: 90f64.to_radians(),
            max_circle_rms_m: 0.012,
            min_inlier_share: 0.3,
            max_centre_shift_m: 0.08,
            max_radius_change: 0.25,
            max_gap_slices: 4,
            min_stem_circles: 8,
            max_tilt_rad: 20f64.to_radians(),
            max_fitting_error_m: 0.025,
            breast_height_m: 1.3,
            dbh_band_half_m: 0.25,
            tile_size_m: 30.0,
            read_memory_mib: 768,
            detect_cell_rad: 0.25f64.to_radians(),
            detect_margin_m: 0.1,
            detect_min_hidden_share: 0.1,
        }
    }
}

fn positive(name: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::param(
            format!("stems.{name}"),
            format!("must be a positive number, got {v}"),
        ))
    }
}

impl StemParams {
    /// Whether a height above the ground lies in the slices' band: at least
    /// `min_height_m`, below `max_height_m` (the slices, the occlusion test and the
    /// height band take the same points).
    pub fn in_height_band(&self, height_m: f64) -> bool {
        height_m >= self.min_height_m && height_m < self.max_height_m
    }

    /// Whether a robust circle with `inliers` of `of` points, `arc_rad` of arc covered
    /// and an RMS residual of `rms_m` is accepted as a stem circle: at least
    /// `min_circle_points` inliers and `min_inlier_share` of the points, at least
    /// `min_arc_coverage_rad`, at most `max_circle_rms_m` (slice circles and the row
    /// pipeline's breast-height circles alike).
    pub fn accepts_circle(&self, inliers: usize, of: usize, arc_rad: f64, rms_m: f64) -> bool {
        inliers >= self.min_circle_points as usize
            && inliers as f64 >= self.min_inlier_share * of as f64
            && arc_rad >= self.min_arc_coverage_rad
            && rms_m <= self.max_circle_rms_m
    }

    /// Checks every value's range; errors name the field (`stems.<field>`).
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("ground_cell_m", self.ground_cell_m),
            ("ground_max_slope_rad", self.ground_max_slope_rad),
            ("ground_max_window_m", self.ground_max_window_m),
            ("ground_initial_dh_m", self.ground_initial_dh_m),
            ("ground_max_dh_m", self.ground_max_dh_m),
            ("max_height_m", self.max_height_m),
            ("slice_thickness_m", self.slice_thickness_m),
            ("cluster_eps_m", self.cluster_eps_m),
            ("circle_inlier_m", self.circle_inlier_m),
            ("min_radius_m", self.min_radius_m),
            ("max_radius_m", self.max_radius_m),
            ("min_arc_coverage_rad", self.min_arc_coverage_rad),
            ("max_circle_rms_m", self.max_circle_rms_m),
            ("max_centre_shift_m", self.max_centre_shift_m),
            ("max_radius_change", self.max_radius_change),
            ("max_tilt_rad", self.max_tilt_rad),
            ("max_fitting_error_m", self.max_fitting_error_m),
            ("breast_height_m", self.breast_height_m),
            ("dbh_band_half_m", self.dbh_band_half_m),
            ("tile_size_m", self.tile_size_m),
            ("detect_cell_rad", self.detect_cell_rad),
            ("detect_margin_m", self.detect_margin_m),
        ] {
            positive(name, v)?;
        }
        if self.ground_max_slope_rad >= std::f64::consts::FRAC_PI_2 {
            return Err(Error::param(
                "stems.ground_max_slope_rad",
                "must be below 90°",
            ));
        }
        if !(self.min_height_m.is_finite()
            && self.min_height_m >= 0.0
            && self.min_height_m < self.max_height_m)
        {
            return Err(Error::param(
                "stems.min_height_m",
                format!(
                    "must be in [0, max_height_m = {}), got {}",
                    self.max_height_m, self.min_height_m
                ),
            ));
        }
        if self.min_radius_m >= self.max_radius_m {
            return Err(Error::param(
                "stems.min_radius_m",
                "must be below stems.max_radius_m",
            ));
        }
        if self.ground_initial_dh_m > self.ground_max_dh_m {
            return Err(Error::param(
                "stems.ground_initial_dh_m",
                "must not exceed stems.ground_max_dh_m",
            ));
        }
        for (name, v) in [
            ("min_inlier_share", self.min_inlier_share),
            ("detect_min_hidden_share", self.detect_min_hidden_share),
            ("ransac_confidence", self.ransac_confidence),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(Error::param(
                    format!("stems.{name}"),
                    format!("must be in [0, 1], got {v}"),
                ));
            }
        }
        if self.min_circle_points < 3 {
            return Err(Error::param(
                "stems.min_circle_points",
                "must be at least 3 (a circle needs 3 points)",
            ));
        }
        if self.cluster_min_points < 1 || self.ransac_samples < 1 {
            return Err(Error::param(
                "stems.cluster_min_points",
                "cluster_min_points and ransac_samples must be at least 1",
            ));
        }
        crate::validate::budget(
            "stems.ransac_samples",
            self.ransac_samples.into(),
            1,
            100_000,
        )?;
        crate::validate::budget(
            "stems.ransac_min_samples",
            self.ransac_min_samples.into(),
            0,
            100_000,
        )?;
        crate::validate::budget("stems.max_gap_slices", self.max_gap_slices.into(), 0, 1000)?;
        crate::validate::ensure(
            (16..=1 << 22).contains(&self.read_memory_mib),
            "stems.read_memory_mib",
            format!("{} MiB is outside [16, 4194304]", self.read_memory_mib),
        )?;
        if self.min_stem_circles < 2 {
            return Err(Error::param(
                "stems.min_stem_circles",
                "must be at least 2 (an axis needs 2 centres)",
            ));
        }
        Ok(())
    }
}
