//! Bad input to the extraction pipeline: never a panic, a clear error or an empty result.

use trunkline::params::Params;
use trunkline::scan::{Point, Row, RowSource, Scan};
use trunkline::trunk::{extract, Extractor};
use trunkline::Error;

fn row(index: u32, pts: &[(f32, f32, f32, u32)]) -> Row {
    Row {
        index,
        points: pts
            .iter()
            .map(|&(x, y, z, c)| Point::new(x, y, z, index, c))
            .collect(),
    }
}

#[test]
fn empty_scan_gives_an_empty_result_with_counts() {
    let scan = Scan::from_points(Vec::new(), RowSource::Real).unwrap();
    let ex = extract(&scan, &Params::default()).unwrap();
    assert!(ex.trunks.is_empty());
    assert_eq!(ex.stats.rows, 0);
    assert_eq!(ex.stats.points, 0);
}

#[test]
fn one_row_and_one_point_rows_give_empty_results() {
    let mut e = Extractor::new(Params::default()).unwrap();
    e.push_row(&row(0, &[(3.0, 0.0, 0.0, 5)])).unwrap();
    let ex = e.finish();
    assert!(ex.trunks.is_empty());
    assert_eq!(
        (ex.stats.rows, ex.stats.points, ex.stats.segments),
        (1, 1, 1)
    );

    let mut e = Extractor::new(Params::default()).unwrap();
    for i in 0..20 {
        e.push_row(&row(i, &[(3.0, 0.0, i as f32 * 0.1, 5)]))
            .unwrap();
    }
    let ex = e.finish();
    assert!(ex.trunks.is_empty());
    assert_eq!(
        ex.stats.sections_kept + ex.stats.sections_dropped_height,
        ex.stats.sections
    );
}

#[test]
fn all_nan_points_are_dropped_and_counted() {
    let mut e = Extractor::new(Params::default()).unwrap();
    for i in 0..5 {
        e.push_row(&row(
            i,
            &[
                (f32::NAN, 0.0, 0.0, 0),
                (1.0, f32::INFINITY, 0.0, 1),
                (f32::NAN, f32::NAN, f32::NAN, 2),
            ],
        ))
        .unwrap();
    }
    let ex = e.finish();
    assert!(ex.trunks.is_empty());
    assert_eq!(ex.stats.points_nonfinite, 15);
    assert_eq!(ex.stats.segments, 0);
}

#[test]
fn extreme_values_do_not_panic() {
    let mut e = Extractor::new(Params::default()).unwrap();
    let vals = [0.0f32, -0.0, 1e-40, f32::MIN_POSITIVE, 3e38, -3e38, 1e-3];
    for i in 0..10u32 {
        let pts: Vec<(f32, f32, f32, u32)> = (0..vals.len() as u32)
            .map(|c| {
                (
                    vals[(c as usize + i as usize) % vals.len()],
                    vals[c as usize],
                    0.5,
                    c,
                )
            })
            .collect();
        e.push_row(&row(i, &pts)).unwrap();
    }
    // Duplicate points and a ring of identical points.
    e.push_row(&row(
        10,
        &[(2.0, 2.0, 0.0, 0), (2.0, 2.0, 0.0, 1), (2.0, 2.0, 0.0, 2)],
    ))
    .unwrap();
    let _ = e.finish();
}

#[test]
fn rows_out_of_order_are_an_error() {
    let mut e = Extractor::new(Params::default()).unwrap();
    e.push_row(&row(5, &[])).unwrap();
    e.push_row(&row(4, &[])).unwrap(); // descending is fine
    let err = e.push_row(&row(6, &[])).unwrap_err();
    assert!(matches!(err, Error::RowOrder { last: 4, got: 6 }), "{err}");
    let mut e = Extractor::new(Params::default()).unwrap();
    e.push_row(&row(5, &[])).unwrap();
    assert!(
        e.push_row(&row(5, &[])).is_err(),
        "a repeated row is out of order"
    );
    let mut e = Extractor::new(Params::default()).unwrap();
    let err = e
        .push_row(&row(0, &[(1.0, 0.0, 0.0, 3), (1.0, 0.1, 0.0, 2)]))
        .unwrap_err();
    assert!(err.to_string().contains("ascending column"), "{err}");
}

#[test]
fn parameters_out_of_range_are_errors() {
    let p = Params {
        max_trunk_radius_m: -0.5,
        ..Params::default()
    };
    let e = Extractor::new(p).unwrap_err().to_string();
    assert!(e.contains("max_trunk_radius_m"), "{e}");
    let mut p = Params::default();
    p.axis.max_iterations = 0;
    assert!(Extractor::new(p)
        .unwrap_err()
        .to_string()
        .contains("axis.max_iterations"));
    let mut p = Params::default();
    p.integrate.max_turn_rad = f64::NAN;
    assert!(Extractor::new(p).is_err());
}

#[test]
fn bad_input_with_cross_lines_on_gives_the_same_answers() {
    let mut p = Params::default();
    p.cross.enabled = true;
    let scan = Scan::from_points(Vec::new(), RowSource::Real).unwrap();
    let ex = extract(&scan, &p).unwrap();
    assert!(ex.trunks.is_empty());
    assert_eq!(ex.stats.cross.points, 0);
    // One row; one point per row; NaN, infinite and extreme points; repeated points.
    let mut e = Extractor::new(p.clone()).unwrap();
    e.push_row(&row(0, &[(3.0, 0.0, 0.0, 5)])).unwrap();
    assert!(e.finish().trunks.is_empty());
    let mut e = Extractor::new(p.clone()).unwrap();
    let vals = [
        0.0f32,
        -0.0,
        1e-40,
        f32::MIN_POSITIVE,
        3e38,
        -3e38,
        f32::NAN,
    ];
    for i in 0..20u32 {
        let pts: Vec<(f32, f32, f32, u32)> = (0..vals.len() as u32)
            .map(|c| {
                let v = vals[(c as usize + i as usize) % vals.len()];
                (v, vals[c as usize], i as f32 * 0.1, c)
            })
            .collect();
        e.push_row(&row(i, &pts)).unwrap();
    }
    for i in 20..40u32 {
        let z = if i % 2 == 0 { 0.0 } else { 1.0 };
        e.push_row(&row(
            i,
            &[(2.0, 2.0, 0.0, 0), (2.0, 2.0, z, 1), (2.0, 2.0, z, 2)],
        ))
        .unwrap();
    }
    let ex = e.finish();
    assert!(ex.stats.points_nonfinite > 0);
    // Rows out of order are still an error.
    let mut e = Extractor::new(p).unwrap();
    e.push_row(&row(5, &[(1.0, 0.0, 0.0, 0)])).unwrap();
    e.push_row(&row(4, &[(1.0, 0.0, 0.1, 0)])).unwrap();
    assert!(matches!(
        e.push_row(&row(6, &[])).unwrap_err(),
        Error::RowOrder { last: 4, got: 6 }
    ));
}

#[test]
fn a_stray_point_at_the_largest_row_and_column_hides_no_trunk() {
    use trunkline::scan::{NoddingSensor, Sensor};
    use trunkline::sim::{generate_scene, pose_on_ground, simulate, SceneKind, SimOptions};
    let scene = generate_scene(SceneKind::Normal, 1);
    let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
    let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    let sim = simulate(&scene, &sensor, &pose, &SimOptions::default(), 1).unwrap();
    let mut p = Params::default();
    p.cross.enabled = true;
    let clean = extract(&sim.scan, &p).unwrap();
    // Column u32::MAX in the last row and a last row u32::MAX: the beam counts
    // (index + 1) must not wrap to 0, which would put every segment on an edge.
    let mut scan = sim.scan.clone();
    let last = scan.rows.last_mut().unwrap();
    last.points
        .push(Point::new(40.0, 0.0, 0.0, last.index, u32::MAX));
    scan.rows.push(row(u32::MAX, &[(0.0, 40.0, 0.0, 0)]));
    let stray = extract(&scan, &p).unwrap();
    assert!(!clean.trunks.is_empty());
    assert_eq!(stray.trunks.len(), clean.trunks.len());
    assert_eq!(
        stray.stats.cross.sections_fitted,
        clean.stats.cross.sections_fitted
    );
    // Streaming without the beam count learns it from the rows, u32::MAX included.
    let mut e = Extractor::new(p).unwrap();
    for r in &scan.rows {
        e.push_row(r).unwrap();
    }
    assert_eq!(e.finish().trunks.len(), clean.trunks.len());
}
