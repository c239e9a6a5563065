//! Scene kinds (Song et al. Fig. 13) and the generation parameters.

use crate::{Error, Result};

/// The test scenes of Song et al. Fig. 13.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SceneKind {
    /// Normal woodland, the baseline.
    Normal,
    /// Highly cluttered forest with dense shrubs and leaves.
    Cluttered,
    /// Trees on a large slope (20° by default).
    Sloped,
}

impl SceneKind {
    /// Lower-case name (`normal`, `cluttered`, `sloped`).
    pub fn name(self) -> &'static str {
        match self {
            SceneKind::Normal => "normal",
            SceneKind::Cluttered => "cluttered",
            SceneKind::Sloped => "sloped",
        }
    }
}

impl std::str::FromStr for SceneKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "normal" => Ok(SceneKind::Normal),
            "cluttered" => Ok(SceneKind::Cluttered),
            "sloped" => Ok(SceneKind::Sloped),
            other => Err(Error::param(
                "scene.kind",
                format!("unknown scene kind `{other}` (expected normal, cluttered or sloped)"),
            )),
        }
    }
}

impl std::fmt::Display for SceneKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Parameters of [`generate_scene_with`](super::generate_scene_with). Densities count
/// objects per 100 m² of the annulus between `clear_radius_m` and `max_tree_distance_m`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SceneParams {
    /// Which Fig. 13 scene these parameters describe (recorded in the truth).
    pub kind: SceneKind,
    /// Trees per 100 m². Default 1.2 (normal), 1.4 (cluttered), 1.0 (sloped).
    pub tree_density_per_100m2: f64,
    /// Trees stand within this horizontal distance of the origin, metres. Default 28.
    pub max_tree_distance_m: f64,
    /// No object within this horizontal distance of the origin, metres. Default 1.5.
    pub clear_radius_m: f64,
    /// Least surface-to-surface gap between two trees' pieces, metres. Default 0.6.
    pub min_tree_gap_m: f64,
    /// Median trunk radius (log-normal), metres. Default 0.15.
    pub radius_median_m: f64,
    /// σ of ln(radius). Default 0.45 (≈ 85 % of trunks within 0.08–0.3 m).
    pub radius_log_sigma: f64,
    /// Smallest trunk radius, metres. Default 0.04.
    pub radius_min_m: f64,
    /// Largest trunk radius, metres. Default 0.45.
    pub radius_max_m: f64,
    /// Shortest trunk (ground to top of the main stem), metres. Default 4.
    pub height_min_m: f64,
    /// Tallest trunk, metres. Default 14. Height grows with radius.
    pub height_max_m: f64,
    /// Fraction of tilted trees (lean 5°..`max_tilt_rad`). Default 0.2.
    pub tilted_fraction: f64,
    /// Fraction of bent trees (two pieces, a kink). Default 0.15.
    pub bent_fraction: f64,
    /// Fraction of branched trees (side branch or top fork). Default 0.2. The rest is
    /// straight (lean ≤ 2°).
    pub branched_fraction: f64,
    /// Largest lean of a tilted tree, radians. Default 15°.
    pub max_tilt_rad: f64,
    /// Smallest kink of a bent tree, radians. Default 10°.
    pub kink_min_rad: f64,
    /// Largest kink of a bent tree, radians. Default 30°.
    pub kink_max_rad: f64,
    /// Fraction of trees with a leafy crown. Default 0.5 (cluttered 0.8).
    pub crown_fraction: f64,
    /// Mean number of leaves (small spheres) per crown. Default 150.
    pub leaves_per_crown: u32,
    /// Mean leaf radius, metres. Default 0.06.
    pub leaf_radius_m: f64,
    /// Fraction of trees with low leaf clusters on the trunk (1–3 m). Default 0 (cluttered 0.4).
    pub low_foliage_fraction: f64,
    /// Shrubs per 100 m². Default 0.4 (cluttered 4).
    pub shrub_density_per_100m2: f64,
    /// Mean spheres per shrub. Default 40.
    pub spheres_per_shrub: u32,
    /// Shrubs or leaf clusters placed between the sensor and a tree. Default 3 (cluttered 8).
    pub occluders: u32,
    /// Thin saplings (radius 1–3 cm, tagged as shrub) per 100 m². Default 0 (cluttered 2).
    pub sapling_density_per_100m2: f64,
    /// Half-buried stones (tagged as ground, mild roughness) per 100 m². Default 1.5.
    pub stone_density_per_100m2: f64,
    /// Ground slope, radians. Default 0 (sloped 20°).
    pub ground_slope_rad: f64,
    /// Uphill direction in XY, radians from +X; `None` draws it from the seed.
    pub ground_slope_azimuth_rad: Option<f64>,
    /// Sensor height above the ground, metres. Default 1.0 (robot-mounted scanner).
    pub sensor_height_m: f64,
}

impl Default for SceneParams {
    fn default() -> Self {
        Self::for_kind(SceneKind::Normal)
    }
}

impl SceneParams {
    /// Defaults for one of the Fig. 13 scenes.
    pub fn for_kind(kind: SceneKind) -> Self {
        let base = SceneParams {
            kind,
            tree_density_per_100m2: 1.2,
            max_tree_distance_m: 28.0,
            clear_radius_m: 1.5,
            min_tree_gap_m: 0.6,
            radius_median_m: 0.15,
            radius_log_sigma: 0.45,
            radius_min_m: 0.04,
            radius_max_m: 0.45,
            height_min_m: 4.0,
            height_max_m: 14.0,
            tilted_fraction: 0.2,
            bent_fraction: 0.15,
            branched_fraction: 0.2,
            max_tilt_rad: 15f64.to_radians(),
            kink_min_rad: 10f64.to_radians(),
            kink_max_rad: 30f64.to_radians(),
            crown_fraction: 0.5,
            leaves_per_crown: 150,
            leaf_radius_m: 0.06,
            low_foliage_fraction: 0.0,
            shrub_density_per_100m2: 0.4,
            spheres_per_shrub: 40,
            occluders: 3,
            sapling_density_per_100m2: 0.0,
            stone_density_per_100m2: 1.5,
            ground_slope_rad: 0.0,
            ground_slope_azimuth_rad: None,
            sensor_height_m: 1.0,
        };
        match kind {
            SceneKind::Normal => base,
            SceneKind::Cluttered => SceneParams {
                tree_density_per_100m2: 1.4,
                crown_fraction: 0.8,
                low_foliage_fraction: 0.4,
                shrub_density_per_100m2: 4.0,
                occluders: 8,
                sapling_density_per_100m2: 2.0,
                ..base
            },
            SceneKind::Sloped => SceneParams {
                tree_density_per_100m2: 1.0,
                ground_slope_rad: 20f64.to_radians(),
                stone_density_per_100m2: 2.5,
                ..base
            },
        }
    }

    /// Checks every field; the error names the field (`scene.<field>`).
    pub fn validate(&self) -> Result<()> {
        let finite_in = |name: &str, v: f64, lo: f64, hi: f64| {
            trunkline_core::validate::in_range(&format!("scene.{name}"), v, lo, hi)
        };
        finite_in(
            "tree_density_per_100m2",
            self.tree_density_per_100m2,
            0.0,
            20.0,
        )?;
        finite_in("max_tree_distance_m", self.max_tree_distance_m, 1.0, 500.0)?;
        finite_in(
            "clear_radius_m",
            self.clear_radius_m,
            0.0,
            self.max_tree_distance_m - 0.5,
        )?;
        finite_in("min_tree_gap_m", self.min_tree_gap_m, 0.0, 10.0)?;
        finite_in("radius_min_m", self.radius_min_m, 1e-3, 2.0)?;
        finite_in("radius_max_m", self.radius_max_m, self.radius_min_m, 2.0)?;
        finite_in(
            "radius_median_m",
            self.radius_median_m,
            self.radius_min_m,
            self.radius_max_m,
        )?;
        finite_in("radius_log_sigma", self.radius_log_sigma, 0.0, 3.0)?;
        finite_in("height_min_m", self.height_min_m, 0.5, 100.0)?;
        finite_in("height_max_m", self.height_max_m, self.height_min_m, 100.0)?;
        finite_in("tilted_fraction", self.tilted_fraction, 0.0, 1.0)?;
        finite_in("bent_fraction", self.bent_fraction, 0.0, 1.0)?;
        finite_in("branched_fraction", self.branched_fraction, 0.0, 1.0)?;
        let forms = self.tilted_fraction + self.bent_fraction + self.branched_fraction;
        if forms > 1.0 + 1e-12 {
            return Err(Error::param(
                "scene.tilted_fraction",
                format!("tilted + bent + branched fractions sum to {forms} > 1"),
            ));
        }
        finite_in("max_tilt_rad", self.max_tilt_rad, 0.0, 45f64.to_radians())?;
        finite_in("kink_min_rad", self.kink_min_rad, 0.0, 60f64.to_radians())?;
        finite_in(
            "kink_max_rad",
            self.kink_max_rad,
            self.kink_min_rad,
            60f64.to_radians(),
        )?;
        finite_in("crown_fraction", self.crown_fraction, 0.0, 1.0)?;
        finite_in(
            "leaves_per_crown",
            self.leaves_per_crown as f64,
            0.0,
            5000.0,
        )?;
        finite_in("leaf_radius_m", self.leaf_radius_m, 1e-3, 0.5)?;
        finite_in("low_foliage_fraction", self.low_foliage_fraction, 0.0, 1.0)?;
        finite_in(
            "shrub_density_per_100m2",
            self.shrub_density_per_100m2,
            0.0,
            50.0,
        )?;
        finite_in(
            "spheres_per_shrub",
            self.spheres_per_shrub as f64,
            0.0,
            1000.0,
        )?;
        finite_in("occluders", self.occluders as f64, 0.0, 1000.0)?;
        finite_in(
            "sapling_density_per_100m2",
            self.sapling_density_per_100m2,
            0.0,
            50.0,
        )?;
        finite_in(
            "stone_density_per_100m2",
            self.stone_density_per_100m2,
            0.0,
            50.0,
        )?;
        finite_in(
            "ground_slope_rad",
            self.ground_slope_rad,
            0.0,
            45f64.to_radians(),
        )?;
        if let Some(a) = self.ground_slope_azimuth_rad {
            finite_in("ground_slope_azimuth_rad", a, -1e3, 1e3)?;
        }
        finite_in("sensor_height_m", self.sensor_height_m, 0.05, 50.0)?;
        Ok(())
    }
}

impl trunkline_core::validate::Validate for SceneParams {
    fn validate(&self) -> crate::Result<()> {
        SceneParams::validate(self)
    }
}
