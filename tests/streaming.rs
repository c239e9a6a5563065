//! Streaming without the beam count gives the same trunks as extraction over a whole
//! scan: the extractor learns the field-of-view edge from the rows (docs/pipeline.md), and
//! LAS/LAZ rows handed over straight from the decoder give the same extraction.

use trunkline::io::{read_las, stream_las_rows, write_las, ReadOptions};
use trunkline::params::Params;
use trunkline::scan::{NoddingSensor, Point, Row, Sensor};
use trunkline::sim::{generate_scene, pose_on_ground, simulate, SceneKind, SimOptions};
use trunkline::trunk::{extract, Extraction, Extractor};

fn run<'a>(rows: impl Iterator<Item = &'a Row>, columns: Option<u32>) -> Extraction {
    run_with(rows, columns, &Params::default())
}

fn run_with<'a>(
    rows: impl Iterator<Item = &'a Row>,
    columns: Option<u32>,
    params: &Params,
) -> Extraction {
    let mut ex = Extractor::new(params.clone()).unwrap();
    ex.set_columns(columns);
    for row in rows {
        ex.push_row(row).unwrap();
    }
    ex.finish()
}

#[test]
fn learning_the_column_count_gives_the_same_trunks_as_knowing_it() {
    let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    for kind in [SceneKind::Normal, SceneKind::Cluttered, SceneKind::Sloped] {
        // Seeds 2, 5 and 10 of the normal scene hold trees cut by the field of view.
        for seed in [2, 5, 10] {
            let scene = generate_scene(kind, seed);
            let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
            let sim = simulate(&scene, &sensor, &pose, &SimOptions::default(), seed).unwrap();
            let n = sim.scan.points().map(|p| p.column + 1).max();
            let known = run(sim.scan.rows.iter(), n);
            let learnt = run(sim.scan.rows.iter(), None);
            assert!(!known.trunks.is_empty());
            assert_eq!(known, learnt, "{kind} seed {seed}");
            let known = run(sim.scan.rows.iter().rev(), n);
            let learnt = run(sim.scan.rows.iter().rev(), None);
            assert_eq!(known, learnt, "{kind} seed {seed}, rows descending");
            // The cross lines run at `finish`, after the edges are known.
            let mut cross = Params::default();
            cross.cross.enabled = true;
            let known = run_with(sim.scan.rows.iter(), n, &cross);
            let learnt = run_with(sim.scan.rows.iter(), None, &cross);
            assert!(known.stats.cross.points > 0);
            assert_eq!(known, learnt, "{kind} seed {seed}, cross lines");
        }
    }
}

/// Rows of a vertical trunk of radius 0.2 m at 5 m, beams 0.25° apart, columns from
/// 1000 at the trunk's centre line, hits beyond column `cut` left out.
fn trunk_rows(cut: u32) -> Vec<Row> {
    let (c, radius, step) = ([5.0f64, 0.0], 0.2f64, 0.25f64.to_radians());
    (0..60u32)
        .map(|i| {
            let z = 0.05 * i as f32;
            let points = (900u32..=1100)
                .filter(|&col| col <= cut)
                .filter_map(|col| {
                    let a = (col as f64 - 1000.0) * step;
                    let d = [a.cos(), a.sin()];
                    let b = d[0] * c[0] + d[1] * c[1];
                    let disc = b * b - (c[0] * c[0] + c[1] * c[1] - radius * radius);
                    (disc >= 0.0).then(|| {
                        let t = b - disc.sqrt();
                        Point::new((t * d[0]) as f32, (t * d[1]) as f32, z, i, col)
                    })
                })
                .collect();
            Row { index: i, points }
        })
        .collect()
}

#[test]
fn a_section_on_the_highest_column_waits_until_the_edge_is_known() {
    // The trunk cut at column 1002 on every row: the field-of-view edge, so no circle
    // measures the radius; the trunk comes from its one visible silhouette alone.
    let cut = trunk_rows(1002);
    let n = Some(1003);
    let known = run(cut.iter(), n);
    let measured = |e: &Extraction| {
        e.sections
            .iter()
            .flat_map(|f| f.circles.iter())
            .filter(|c| c.radius_valid)
            .count()
    };
    assert_eq!(known.trunks.len(), 1, "{:?}", known.trunks);
    assert_eq!(measured(&known), 0);
    assert!((known.trunks[0].radius_m - 0.2).abs() < 0.02);
    assert_eq!(run(cut.iter(), None), known);
    // The same rows, but a last row reaches column 1100: column 1002 is no edge and the
    // sections that touched it (closed before that row came) are fitted as such.
    let mut longer = cut.clone();
    longer.push(Row {
        index: 60,
        points: vec![Point::new(20.0, 20.0, 3.0, 60, 1100)],
    });
    let known = run(longer.iter(), Some(1101));
    assert_eq!(known.trunks.len(), 1, "{:?}", known.trunks);
    assert!(measured(&known) >= 50);
    assert_eq!(run(longer.iter(), None), known);
}

fn sim_scan(kind: SceneKind, seed: u64) -> trunkline::scan::Scan {
    let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    let scene = generate_scene(kind, seed);
    let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
    simulate(&scene, &sensor, &pose, &SimOptions::default(), seed)
        .unwrap()
        .scan
}

/// Streams `path` into an extractor; `None` when the file cannot be streamed.
fn streamed(path: &std::path::Path) -> Option<Extraction> {
    let mut ex = Extractor::new(Params::default()).unwrap();
    let info = stream_las_rows(path, &ReadOptions::default(), &mut |row| ex.push_row(row)).unwrap();
    info.map(|_| ex.finish())
}

fn whole(path: &std::path::Path) -> Extraction {
    let read = read_las(path, &ReadOptions::default()).unwrap();
    extract(&read.scan, &Params::default()).unwrap()
}

#[test]
fn las_rows_streamed_from_the_decoder_give_the_same_extraction_as_the_whole_scan() {
    let dir = tempfile::tempdir().unwrap();
    for (kind, seed, ext) in [
        (SceneKind::Normal, 10, "laz"),
        (SceneKind::Cluttered, 3, "las"),
    ] {
        let scan = sim_scan(kind, seed);
        let path = dir.path().join(format!("{kind}.{ext}"));
        write_las(&path, &scan).unwrap();
        let s = streamed(&path).expect("rows in order stream");
        assert!(!s.trunks.is_empty());
        assert_eq!(s, whole(&path), "{kind} {ext}");

        // Rows written last to first stream as well (descending order).
        let mut rev = scan.clone();
        rev.rows.reverse();
        let path = dir.path().join(format!("{kind}-reversed.{ext}"));
        write_las(&path, &rev).unwrap();
        let s = streamed(&path).expect("descending rows stream");
        let read = read_las(&path, &ReadOptions::default()).unwrap();
        let mut e = Extractor::new(Params::default()).unwrap();
        e.set_columns(read.scan.points().map(|p| p.column + 1).max());
        for row in read.scan.rows.iter().rev() {
            e.push_row(row).unwrap();
        }
        assert_eq!(s, e.finish(), "{kind} {ext} descending");
    }
}

#[test]
fn las_rows_out_of_order_are_not_streamed() {
    let dir = tempfile::tempdir().unwrap();
    let mut scan = sim_scan(SceneKind::Normal, 1);
    // Half of row 0 written again after row 1: the file's rows are not grouped.
    let half = scan.rows[0].points.len() / 2;
    let tail: Vec<Point> = scan.rows[0].points.split_off(half);
    scan.rows.insert(
        2,
        Row {
            index: scan.rows[0].index,
            points: tail,
        },
    );
    let path = dir.path().join("interleaved.laz");
    write_las(&path, &scan).unwrap();
    assert!(streamed(&path).is_none());
    assert!(!whole(&path).trunks.is_empty());
    // No row/column dimensions (virtual rows): not streamed either.
    let path = dir.path().join("virtual.laz");
    let mut flat = sim_scan(SceneKind::Normal, 1);
    flat.row_source = trunkline::scan::RowSource::Virtual;
    write_las(&path, &flat).unwrap();
    let opts = ReadOptions {
        force_virtual: true,
        ..ReadOptions::default()
    };
    let got = stream_las_rows(&path, &opts, &mut |_| Ok(())).unwrap();
    assert!(got.is_none());
}

#[test]
fn rows_are_handed_over_on_the_callers_thread_so_a_rayon_worker_can_use_rayon() {
    // A one-thread pool: if `on_row` ran on the decoder thread while the pool's only
    // worker waited for it, the rayon call inside would never be served.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("normal.laz");
    write_las(&path, &sim_scan(SceneKind::Normal, 1)).unwrap();
    let (done_tx, done_rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let rows = pool.install(|| {
            let mut rows = 0u32;
            stream_las_rows(&path, &ReadOptions::default(), &mut |row| {
                let (a, b) = rayon::join(|| row.points.len(), || 1u32);
                rows += b;
                assert!(a > 0);
                Ok(())
            })
            .unwrap()
            .expect("streamed");
            rows
        });
        done_tx.send(rows).unwrap();
    });
    let rows = done_rx
        .recv_timeout(std::time::Duration::from_secs(60))
        .expect("deadlock: the row stream blocked the pool");
    assert!(rows > 100);
}

#[test]
fn an_error_from_the_row_consumer_stops_the_stream_and_is_returned() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("normal.laz");
    write_las(&path, &sim_scan(SceneKind::Normal, 1)).unwrap();
    let mut seen = 0;
    let err = stream_las_rows(&path, &ReadOptions::default(), &mut |_| {
        seen += 1;
        if seen == 3 {
            Err(trunkline::Error::Input("stop here".into()))
        } else {
            Ok(())
        }
    })
    .unwrap_err();
    assert_eq!(seen, 3);
    assert!(err.to_string().contains("stop here"), "{err}");
}

#[test]
fn extractions_compare_by_content_not_by_their_timings() {
    let scan = sim_scan(SceneKind::Normal, 3);
    let a = extract(&scan, &Params::default()).unwrap();
    let mut b = a.clone();
    b.stats.timings.segment_assemble_s += 1.0;
    b.stats.timings.cluster_integrate_s = 42.0;
    assert_eq!(a, b, "timings must not make two extractions differ");
    assert!(!a.trunks.is_empty());
    b.trunks[0].radius_m += 1e-3;
    assert_ne!(a, b, "a changed trunk must");
}
