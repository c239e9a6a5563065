//! Sensor descriptions: the paper's nodding Hokuyo and spinning multi-beam LiDARs.

use crate::geometry::Vec3;

/// A nodding 2D scanner (Song et al. §II, Fig. 2): a 2D scanner tilted about Y.
///
/// Beam θ at nod φ points along (cos θ cos φ, sin θ, cos θ sin φ) in frame L.
#[derive(Debug, Clone, PartialEq)]
pub struct NoddingSensor {
    /// Beams per 2D scan (1081 for the UTM-30LX).
    pub beams: u32,
    /// Angle of beam 0 within the scan plane, radians (−135°).
    pub first_beam_rad: f64,
    /// Angular step between beams, radians (0.25°), counter-clockwise.
    pub beam_step_rad: f64,
    /// 2D scans (rows) per 3D scan (180).
    pub rows: u32,
    /// Nod angle of row 0, radians (+90°, looking up).
    pub first_nod_rad: f64,
    /// Nod angle of the last row, radians (−90°).
    pub last_nod_rad: f64,
    /// No return beyond this range, metres (30 m for the UTM-30LX).
    pub max_range_m: f64,
    /// No return nearer than this, metres (0.1 m).
    pub min_range_m: f64,
    /// Range noise standard deviation, metres (≈ 10 mm, UTM-30LX datasheet).
    pub range_noise_m: f64,
}

impl NoddingSensor {
    /// The paper's Hokuyo UTM-30LX on a nodding platform: 1081 beams of 0.25° over 270°,
    /// 180 rows from +90° to −90° nod, 194,580 beams per scan.
    pub fn hokuyo_utm30lx() -> Self {
        NoddingSensor {
            beams: 1081,
            first_beam_rad: (-135.0f64).to_radians(),
            beam_step_rad: 0.25f64.to_radians(),
            rows: 180,
            first_nod_rad: 90.0f64.to_radians(),
            last_nod_rad: (-90.0f64).to_radians(),
            max_range_m: 30.0,
            min_range_m: 0.1,
            range_noise_m: 0.01,
        }
    }

    /// Nod angle φ of `row`, radians.
    pub fn nod_rad(&self, row: u32) -> f64 {
        if self.rows < 2 {
            return self.first_nod_rad;
        }
        let t = row as f64 / (self.rows - 1) as f64;
        self.first_nod_rad + t * (self.last_nod_rad - self.first_nod_rad)
    }

    /// In-plane angle θ of `column`, radians.
    pub fn beam_rad(&self, column: u32) -> f64 {
        self.first_beam_rad + column as f64 * self.beam_step_rad
    }

    /// Unit direction of the beam at (`row`, `column`) in frame L.
    pub fn direction(&self, row: u32, column: u32) -> Vec3 {
        let (sp, cp) = self.nod_rad(row).sin_cos();
        let (st, ct) = self.beam_rad(column).sin_cos();
        Vec3::new(ct * cp, st, ct * sp)
    }
}

/// A spinning multi-beam LiDAR: one ring per laser, columns by azimuth.
#[derive(Debug, Clone, PartialEq)]
pub struct SpinningSensor {
    /// Preset name.
    pub name: String,
    /// Elevation of each ring, radians, ascending (row 0 = lowest ring).
    pub ring_elevation_rad: Vec<f64>,
    /// Azimuth offset of each ring, radians (Ouster's staggered beams; zero for VLP-16).
    pub ring_azimuth_offset_rad: Vec<f64>,
    /// Columns (azimuth steps) per revolution.
    pub columns: u32,
    /// No return beyond this range, metres.
    pub max_range_m: f64,
    /// No return nearer than this, metres.
    pub min_range_m: f64,
    /// Range noise standard deviation, metres.
    pub range_noise_m: f64,
}

impl SpinningSensor {
    /// Velodyne VLP-16: 16 rings from −15° to +15° every 2°, 1800 columns (0.2° at
    /// 10 Hz), 100 m range, ±3 cm typical accuracy (σ taken as 15 mm).
    pub fn vlp16() -> Self {
        SpinningSensor {
            name: "vlp16".into(),
            ring_elevation_rad: (0..16)
                .map(|i| (-15.0 + 2.0 * i as f64).to_radians())
                .collect(),
            ring_azimuth_offset_rad: vec![0.0; 16],
            columns: 1800,
            max_range_m: 100.0,
            min_range_m: 0.5,
            range_noise_m: 0.015,
        }
    }

    /// Ouster OS1-64 (gen 1): 64 rings evenly over ±16.6°, 1024 columns (10 Hz mode),
    /// staggered beam azimuths of ±1.055° / ±3.164°, 120 m range, σ 15 mm.
    pub fn os1_64() -> Self {
        let stagger = [3.164f64, 1.055, -1.055, -3.164];
        SpinningSensor {
            name: "os1-64".into(),
            ring_elevation_rad: (0..64)
                .map(|i| (-16.6 + 33.2 * i as f64 / 63.0).to_radians())
                .collect(),
            ring_azimuth_offset_rad: (0..64).map(|i| stagger[i % 4].to_radians()).collect(),
            columns: 1024,
            max_range_m: 120.0,
            min_range_m: 0.3,
            range_noise_m: 0.015,
        }
    }

    /// Azimuth of (`ring`, `column`), radians.
    pub fn azimuth_rad(&self, ring: u32, column: u32) -> f64 {
        let step = std::f64::consts::TAU / self.columns as f64;
        let offset = self
            .ring_azimuth_offset_rad
            .get(ring as usize)
            .copied()
            .unwrap_or(0.0);
        -std::f64::consts::PI + column as f64 * step + offset
    }

    /// Unit direction of the beam at (`ring`, `column`) in frame L.
    pub fn direction(&self, ring: u32, column: u32) -> Vec3 {
        let e = self.ring_elevation_rad[ring as usize];
        let (sa, ca) = self.azimuth_rad(ring, column).sin_cos();
        let (se, ce) = e.sin_cos();
        Vec3::new(ce * ca, ce * sa, se)
    }
}

/// Either kind of sensor.
#[derive(Debug, Clone, PartialEq)]
pub enum Sensor {
    /// A nodding 2D scanner.
    Nodding(NoddingSensor),
    /// A spinning multi-beam LiDAR.
    Spinning(SpinningSensor),
}

impl Sensor {
    /// Rows per scan.
    pub fn rows(&self) -> u32 {
        match self {
            Sensor::Nodding(s) => s.rows,
            Sensor::Spinning(s) => s.ring_elevation_rad.len() as u32,
        }
    }

    /// Columns per row.
    pub fn columns(&self) -> u32 {
        match self {
            Sensor::Nodding(s) => s.beams,
            Sensor::Spinning(s) => s.columns,
        }
    }

    /// Unit direction of the beam at (`row`, `column`).
    pub fn direction(&self, row: u32, column: u32) -> Vec3 {
        match self {
            Sensor::Nodding(s) => s.direction(row, column),
            Sensor::Spinning(s) => s.direction(row, column),
        }
    }

    /// Maximum range, metres.
    pub fn max_range_m(&self) -> f64 {
        match self {
            Sensor::Nodding(s) => s.max_range_m,
            Sensor::Spinning(s) => s.max_range_m,
        }
    }

    /// Minimum range, metres.
    pub fn min_range_m(&self) -> f64 {
        match self {
            Sensor::Nodding(s) => s.min_range_m,
            Sensor::Spinning(s) => s.min_range_m,
        }
    }

    /// Range noise σ, metres.
    pub fn range_noise_m(&self) -> f64 {
        match self {
            Sensor::Nodding(s) => s.range_noise_m,
            Sensor::Spinning(s) => s.range_noise_m,
        }
    }

    /// Short name (`nodding`, `vlp16`, `os1-64`).
    pub fn name(&self) -> &str {
        match self {
            Sensor::Nodding(_) => "nodding",
            Sensor::Spinning(s) => &s.name,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hokuyo_geometry_matches_the_paper() {
        let s = NoddingSensor::hokuyo_utm30lx();
        assert_eq!(s.beams * s.rows, 194_580);
        assert!((s.beam_rad(1080) - 135f64.to_radians()).abs() < 1e-12);
        assert!((s.nod_rad(179) + 90f64.to_radians()).abs() < 1e-12);
        // Row 0 looks up: beam θ = 0 points along +Z.
        let d = s.direction(0, 540);
        assert!((d - Vec3::z()).norm() < 1e-12);
        // Horizontal beam at φ = 0 would point along X; check unit length everywhere.
        for (r, c) in [(0, 0), (90, 300), (179, 1080)] {
            assert!((s.direction(r, c).norm() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn spinning_presets_have_ascending_rings() {
        for s in [SpinningSensor::vlp16(), SpinningSensor::os1_64()] {
            assert!(s.ring_elevation_rad.windows(2).all(|w| w[0] < w[1]));
            assert_eq!(s.ring_elevation_rad.len(), s.ring_azimuth_offset_rad.len());
            let d = s.direction(0, 0);
            assert!((d.z - s.ring_elevation_rad[0].sin()).abs() < 1e-12);
        }
    }
}
