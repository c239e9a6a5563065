//! The streaming extraction pipeline fed with arbitrary rows: any float (NaN, ±inf, huge,
//! denormal), duplicate points and columns, empty rows, rows out of order. `push_row` may
//! return `Err`, never panic; `finish` returns only finite trunks. With `cross`, the
//! cross lines run too, fed by steep rows (`Steep` points: rows running up a surface).
#![no_main]
use arbitrary::Arbitrary;
use libfuzzer_sys::fuzz_target;
use trunkline::params::Params;
use trunkline::scan::{Point, Row};
use trunkline::trunk::Extractor;

#[derive(Arbitrary, Debug)]
enum Coord {
    Raw(f32),
    Special(u8),
    /// Centimetres.
    Small(i16),
}

impl Coord {
    fn value(&self) -> f32 {
        match *self {
            Coord::Raw(v) => v,
            Coord::Special(k) => [
                f32::NAN,
                f32::INFINITY,
                f32::NEG_INFINITY,
                f32::MAX,
                f32::MIN,
                f32::MIN_POSITIVE,
                1e-45, // denormal
                0.0,
                -0.0,
                1e30,
                -1e-40,
                f32::EPSILON,
            ][k as usize % 12],
            Coord::Small(c) => c as f32 / 100.0,
        }
    }
}

#[derive(Arbitrary, Debug)]
enum FPoint {
    Free {
        x: Coord,
        y: Coord,
        z: Coord,
    },
    /// On a vertical circle (a trunk), so the later stages get reached.
    Circle {
        cx: i8,
        cy: i8,
        r: u8,
        angle: u8,
        noise: i8,
    },
    /// Seen from the sensor: azimuth from the column, range in centimetres.
    Ray {
        range_cm: u16,
    },
    /// Seen from the sensor with the row running upwards: elevation from the column,
    /// azimuth from the row index, range in centimetres (what cross lines take).
    Steep {
        range_cm: u16,
    },
    /// Same coordinates as the previous point.
    Duplicate,
}

#[derive(Arbitrary, Debug)]
enum RowIndex {
    Next(u8),
    Abs(u32),
}

#[derive(Arbitrary, Debug)]
struct FRow {
    index: RowIndex,
    /// (column step from the previous point, point); step 0 repeats a column.
    points: Vec<(u8, FPoint)>,
    intensity: Option<f32>,
}

#[derive(Arbitrary, Debug)]
struct Input {
    radius_cm: u8,
    columns: Option<u32>,
    descending: bool,
    cross: bool,
    rows: Vec<FRow>,
}

fuzz_target!(|input: Input| {
    let mut params = Params::default();
    if input.radius_cm > 0 {
        params.max_trunk_radius_m = input.radius_cm as f64 / 100.0;
    }
    params.cross.enabled = input.cross;
    let Ok(mut ex) = Extractor::new(params) else {
        return;
    };
    ex.set_columns(input.columns);
    let mut index: u32 = if input.descending { 100_000 } else { 0 };
    let mut budget = 50_000usize;
    for fr in &input.rows {
        index = match fr.index {
            RowIndex::Next(d) if input.descending => index.wrapping_sub(d as u32),
            RowIndex::Next(d) => index.wrapping_add(d as u32),
            RowIndex::Abs(i) => i,
        };
        let h = index as f32 * 0.05;
        let mut row = Row {
            index,
            points: Vec::with_capacity(fr.points.len()),
        };
        let mut column = 0u32;
        let mut prev = [0.0f32; 3];
        for (step, fp) in &fr.points {
            if budget == 0 {
                break;
            }
            budget -= 1;
            column = column.wrapping_add(*step as u32);
            let xyz = match fp {
                FPoint::Free { x, y, z } => [x.value(), y.value(), z.value()],
                FPoint::Circle {
                    cx,
                    cy,
                    r,
                    angle,
                    noise,
                } => {
                    let a = *angle as f32 / 256.0 * std::f32::consts::TAU;
                    let r = *r as f32 / 200.0 + *noise as f32 * 1e-4;
                    [
                        *cx as f32 / 10.0 + r * a.cos(),
                        *cy as f32 / 10.0 + r * a.sin(),
                        h,
                    ]
                }
                FPoint::Ray { range_cm } => {
                    let a = column as f32 * 0.0035;
                    let r = *range_cm as f32 / 100.0;
                    [r * a.cos(), r * a.sin(), h]
                }
                FPoint::Steep { range_cm } => {
                    let (el, az) = (column as f32 * 0.0035, index as f32 * 0.0035);
                    let r = *range_cm as f32 / 100.0;
                    [r * el.cos() * az.cos(), r * el.cos() * az.sin(), r * el.sin()]
                }
                FPoint::Duplicate => prev,
            };
            prev = xyz;
            let mut p = Point::new(xyz[0], xyz[1], xyz[2], index, column);
            p.set_intensity(fr.intensity);
            p.set_time_s(Some(index as f64 * 0.1));
            row.points.push(p);
        }
        let _ = ex.push_row(&row);
    }
    let out = ex.finish();
    for t in &out.trunks {
        assert!(
            t.radius_m.is_finite()
                && t.fitting_error_m.is_finite()
                && t.bottom_m.iter().all(|v| v.is_finite())
                && t.top_m.iter().all(|v| v.is_finite())
                && t.direction.iter().all(|v| v.is_finite()),
            "non-finite trunk {t:?}"
        );
    }
    for s in &out.sections {
        let _ = s.valid_circles();
    }
});
