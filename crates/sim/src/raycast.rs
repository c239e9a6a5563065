//! The sensor loop (Song et al. §II scanner, spinning LiDARs): every beam cast through a
//! [`SceneIndex`], with range noise, mixed pixels at depth steps and dropouts.

use super::hit;
use super::index::SceneIndex;
use super::scene::Scene;
use super::shapes::Ray;
use super::truth::build_truth;
use super::SimulatedScan;
use crate::geometry::orthonormal_basis;
use crate::scan::{Point, Row, RowSource, Scan, Sensor};
use crate::{Error, Result};
use nalgebra::Isometry3;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use rand_pcg::Pcg64;
use rayon::prelude::*;

/// Sensor and noise options of [`simulate`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SimOptions {
    /// Master switch: `false` gives exact ranges, no mixed pixels, no dropouts.
    pub noise: bool,
    /// Range noise σ, metres; `None` = the sensor's (10 mm for the UTM-30LX).
    pub range_noise_m: Option<f64>,
    /// Probability that a beam returns nothing, whatever it hits. Default 0.01.
    pub dropout_probability: f64,
    /// Full beam divergence, radians. Default 0.15° (assumed, typical of 2D scanners):
    /// a second ray at half of it probes the footprint edge for mixed pixels.
    pub beam_divergence_rad: f64,
    /// Probability of a mixed pixel when the footprint straddles a depth step (the probe
    /// hits another surface more than `mixed_pixel_min_gap_m` away). Default 0.5.
    pub mixed_pixel_probability: f64,
    /// Least range difference between the two rays that counts as a depth step, metres.
    /// Default 0.15.
    pub mixed_pixel_min_gap_m: f64,
    /// Start time of the scan, seconds. Default 0.
    pub scan_start_s: f64,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            noise: true,
            range_noise_m: None,
            dropout_probability: 0.01,
            beam_divergence_rad: 0.15f64.to_radians(),
            mixed_pixel_probability: 0.5,
            mixed_pixel_min_gap_m: 0.15,
            scan_start_s: 0.0,
        }
    }
}

impl SimOptions {
    /// No noise of any kind (analytic tests).
    pub fn noiseless() -> Self {
        SimOptions {
            noise: false,
            ..SimOptions::default()
        }
    }

    /// Checks every field; the error names it (`sim.<field>`).
    pub fn validate(&self) -> Result<()> {
        let check = |name: &str, v: f64, lo: f64, hi: f64| {
            trunkline_core::validate::in_range(&format!("sim.{name}"), v, lo, hi)
        };
        if let Some(s) = self.range_noise_m {
            check("range_noise_m", s, 0.0, 1.0)?;
        }
        check("dropout_probability", self.dropout_probability, 0.0, 1.0)?;
        check("beam_divergence_rad", self.beam_divergence_rad, 0.0, 0.1)?;
        check(
            "mixed_pixel_probability",
            self.mixed_pixel_probability,
            0.0,
            1.0,
        )?;
        check(
            "mixed_pixel_min_gap_m",
            self.mixed_pixel_min_gap_m,
            0.0,
            100.0,
        )?;
        check("scan_start_s", self.scan_start_s, f64::MIN, f64::MAX)
    }
}

/// Diffuse reflectivity per hit class (intensity = albedo · |cos incidence|, in 0..1).
fn albedo(target: u32) -> f64 {
    match target {
        hit::GROUND => 0.25,
        hit::SHRUB => 0.45,
        hit::LEAF => 0.5,
        _ => 0.35,
    }
}

/// Time of a beam, seconds after the scan start: UTM-30LX 25 ms per line, 1440 steps
/// per turn; spinning sensors 10 Hz.
fn beam_time_s(sensor: &Sensor, row: u32, column: u32) -> f64 {
    match sensor {
        Sensor::Nodding(_) => row as f64 * 0.025 + column as f64 * (0.025 / 1440.0),
        Sensor::Spinning(s) => column as f64 * 0.1 / s.columns.max(1) as f64,
    }
}

/// Simulates one scan of `scene` by `sensor` at `world_from_sensor`; points are in the
/// sensor frame L (docs/pipeline.md, input model), rows in the sensor's row order.
///
/// Rows run in parallel; each row's random stream comes from (`seed`, row), so the
/// result does not depend on the thread count.
pub fn simulate(
    scene: &Scene,
    sensor: &Sensor,
    world_from_sensor: &Isometry3<f64>,
    opts: &SimOptions,
    seed: u64,
) -> Result<SimulatedScan> {
    opts.validate()?;
    if !world_from_sensor
        .translation
        .vector
        .iter()
        .all(|v| v.is_finite())
        || !world_from_sensor
            .rotation
            .coords
            .iter()
            .all(|v| v.is_finite())
    {
        return Err(Error::NonFinite {
            what: "world_from_sensor".into(),
        });
    }
    let (max_r, min_r) = (sensor.max_range_m(), sensor.min_range_m());
    if !(max_r.is_finite() && min_r.is_finite() && min_r >= 0.0 && max_r > min_r) {
        return Err(Error::Input(format!(
            "sensor range [{min_r}, {max_r}] m is not a finite, increasing interval"
        )));
    }
    // The mixed-pixel probe deviates by at most max_range·tan(divergence/2) from its beam.
    let probe_offset_m = sensor.max_range_m() * (0.5 * opts.beam_divergence_rad).tan();
    let index = SceneIndex::with_margin(scene, probe_offset_m + 1e-3);
    let sigma = opts.range_noise_m.unwrap_or_else(|| sensor.range_noise_m());
    let rows: Vec<(Row, Vec<u32>)> = (0..sensor.rows())
        .into_par_iter()
        .map(|r| simulate_row(&index, sensor, world_from_sensor, opts, sigma, r, seed))
        .collect();
    let mut hit_ids = Vec::new();
    let mut scan_rows = Vec::new();
    for (row, ids) in rows {
        if !row.points.is_empty() {
            hit_ids.extend(ids);
            scan_rows.push(row);
        }
    }
    let scan = Scan {
        rows: scan_rows,
        timestamp_s: Some(opts.scan_start_s),
        row_source: RowSource::Real,
        origin_m: [0.0; 3],
    };
    let truth = build_truth(scene, sensor, world_from_sensor, seed, &scan, hit_ids);
    Ok(SimulatedScan { scan, truth })
}

/// One row's points and their hit ids.
fn simulate_row(
    index: &SceneIndex<'_>,
    sensor: &Sensor,
    pose: &Isometry3<f64>,
    opts: &SimOptions,
    sigma: f64,
    row: u32,
    seed: u64,
) -> (Row, Vec<u32>) {
    let mut rng = Pcg64::seed_from_u64(seed ^ (row as u64 + 1).wrapping_mul(0xD1B5_4A32_D192_ED03));
    let (max_r, min_r) = (sensor.max_range_m(), sensor.min_range_m());
    let origin_m = pose.translation.vector;
    let half_div = 0.5 * opts.beam_divergence_rad;
    let mixed = opts.noise && opts.mixed_pixel_probability > 0.0 && half_div > 0.0;
    let mut points = Vec::new();
    let mut ids = Vec::new();
    for column in 0..sensor.columns() {
        if opts.noise && rng.random_bool(opts.dropout_probability) {
            continue;
        }
        let d_l = sensor.direction(row, column);
        let ray = Ray {
            origin_m,
            direction: pose.rotation * d_l,
        };
        // The probe: a ray at the footprint edge, half the divergence off the beam.
        let probe = mixed
            .then(|| orthonormal_basis(ray.direction))
            .flatten()
            .map(|b| {
                let psi = rng.random_range(0.0..std::f64::consts::TAU);
                let off = b.u * psi.cos() + b.v * psi.sin();
                Ray {
                    origin_m,
                    direction: (ray.direction * half_div.cos() + off * half_div.sin()).normalize(),
                }
            });
        let (h, h2) = match &probe {
            Some(p) => {
                let [a, b] = index.cast_pair(&ray, p, max_r);
                (a, b)
            }
            None => (index.cast(&ray, max_r), None),
        };
        let Some(h) = h else {
            continue;
        };
        let (mut range_m, mut target) = (h.range_m, h.target);
        let mut intensity = albedo(h.target) * h.normal.dot(&ray.direction).abs();
        if let (Some(h2), Some(p)) = (h2, &probe) {
            // A depth step between two surfaces, not the spread of one surface.
            if h2.primitive != h.primitive
                && (h2.range_m - range_m).abs() > opts.mixed_pixel_min_gap_m
                && rng.random_bool(opts.mixed_pixel_probability)
            {
                let u = rng.random_range(0.1..0.9);
                range_m += u * (h2.range_m - range_m);
                target = hit::MIXED;
                intensity =
                    0.5 * (intensity + albedo(h2.target) * h2.normal.dot(&p.direction).abs());
            }
        }
        if opts.noise && sigma > 0.0 {
            range_m += sigma * rng.sample::<f64, _>(StandardNormal);
        }
        if !(range_m >= min_r && range_m <= max_r) {
            continue;
        }
        let p = d_l * range_m;
        points.push(
            Point::new(p.x as f32, p.y as f32, p.z as f32, row, column)
                .with_intensity(Some(intensity as f32))
                .with_time_s(Some(opts.scan_start_s + beam_time_s(sensor, row, column))),
        );
        ids.push(target);
    }
    (Row { index: row, points }, ids)
}

impl trunkline_core::validate::Validate for SimOptions {
    fn validate(&self) -> crate::Result<()> {
        SimOptions::validate(self)
    }
}
