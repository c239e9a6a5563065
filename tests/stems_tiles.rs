//! Large plots: the stem pipeline on the points a streaming pass keeps (`BandCloud`),
//! tile by tile, against the untiled pipeline and the simulator's truth: merged
//! nodding scans of a simulated plot on a 25° slope.

use trunkline::scan::{NoddingSensor, Sensor};
use trunkline::sim::{
    generate_scene_with, pose_on_ground, simulate, PieceRole, Scene, SceneKind, SceneParams,
    SimOptions,
};
use trunkline::stems::band::keep_above_lowest_m;
use trunkline::stems::{
    extract_stems, extract_stems_tiled, BandCloud, HeightBand, StemParams, StemRun,
};
use trunkline::trunk::Trunk;

/// A plot of radius 9 m on a 25° slope, five stations (its centre and four 5.5 m
/// around it), points merged in world coordinates and rounded to the 10 µm steps a
/// `BandCloud` stores (so that both pipelines see the same coordinates).
fn plot_cloud(seed: u64) -> (Scene, Vec<[f64; 3]>) {
    let p = SceneParams {
        tree_density_per_100m2: 6.0,
        max_tree_distance_m: 9.0,
        clear_radius_m: 0.5,
        ground_slope_rad: 25f64.to_radians(),
        ..SceneParams::for_kind(SceneKind::Sloped)
    };
    let scene = generate_scene_with(&p, seed).unwrap();
    let stations = [
        (0.0, 0.0, 0.0),
        (5.5, 0.0, 2.0),
        (0.0, 5.5, -1.0),
        (-5.5, 0.0, 0.7),
        (0.0, -5.5, 2.6),
    ];
    let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    let mut out = Vec::new();
    for (k, &(x, y, yaw)) in stations.iter().enumerate() {
        let pose = pose_on_ground(&scene, x, y, yaw, 0.0, 0.0);
        let sim = simulate(
            &scene,
            &sensor,
            &pose,
            &SimOptions::default(),
            11 + k as u64,
        )
        .unwrap();
        for row in &sim.scan.rows {
            for p in &row.points {
                let w = pose * nalgebra::Point3::new(p.x as f64, p.y as f64, p.z as f64);
                out.push([w.x, w.y, w.z]);
            }
        }
    }
    let mut anchor = [f64::INFINITY; 3];
    for q in &out {
        for a in 0..3 {
            anchor[a] = anchor[a].min(q[a]);
        }
    }
    for q in &mut out {
        for a in 0..3 {
            let n = ((q[a] - anchor[a]) / 1e-5).round();
            q[a] = (1e-5 * n + anchor[a]) - 0.0;
        }
    }
    (scene, out)
}

fn tiled(cloud: &[[f64; 3]], p: &StemParams) -> (BandCloud, StemRun) {
    let band = BandCloud::from_points(cloud, p).unwrap();
    let dtm = band.dtm(p).unwrap();
    let in_band = HeightBand::new(&band, &dtm, p).unwrap();
    let run = extract_stems_tiled(&in_band, dtm, 0.0, p, &|_, _| {}).unwrap();
    (band, run)
}

fn position(t: &Trunk) -> trunkline::geometry::Vec3 {
    t.dbh.as_ref().unwrap().position_m
}

fn diameter(t: &Trunk) -> f64 {
    t.dbh.as_ref().unwrap().diameter_m
}

/// Axis point and radius of tree `id`'s main stem at height `z_m`.
fn truth_at(scene: &Scene, id: usize, z_m: f64) -> Option<(trunkline::geometry::Vec3, f64)> {
    let piece = scene.trees[id]
        .pieces
        .iter()
        .filter(|p| p.role == PieceRole::Trunk)
        .find(|p| p.bottom_m.z.min(p.top_m.z) <= z_m && z_m <= p.bottom_m.z.max(p.top_m.z))?;
    let d = piece.top_m - piece.bottom_m;
    let s = (z_m - piece.bottom_m.z) / d.z;
    Some((piece.bottom_m + d * s, piece.radius_m))
}

/// Each trunk of `a` has one of `b` within 1 mm at breast height with the same DBH to
/// 1 mm, and the counts agree.
fn assert_same_trunks(a: &[Trunk], b: &[Trunk]) {
    assert_eq!(a.len(), b.len());
    for t in a {
        let m: Vec<&Trunk> = b
            .iter()
            .filter(|u| (position(u) - position(t)).norm() < 1e-3)
            .collect();
        assert_eq!(m.len(), 1, "trunk at {:?}", position(t));
        assert!((diameter(m[0]) - diameter(t)).abs() < 1e-3);
    }
}

#[test]
fn one_tile_gives_the_untiled_result() {
    let (_, cloud) = plot_cloud(1);
    // Tiles of 200 m: the scans reach 30–60 m from the plot.
    let p = StemParams {
        tile_size_m: 200.0,
        ..StemParams::default()
    };
    let whole = extract_stems(&cloud, &p).unwrap();
    let (band, run) = tiled(&cloud, &p);
    let e = band.extent_m();
    assert!(e[2] - e[0] < p.tile_size_m && e[3] - e[1] < p.tile_size_m);
    assert!(whole.extraction.trunks.len() >= 10);
    assert_same_trunks(&whole.extraction.trunks, &run.extraction.trunks);
    // Same numbering (nearest the origin first), same records to rounding.
    for (a, b) in whole.extraction.trunks.iter().zip(&run.extraction.trunks) {
        assert_eq!((a.id, a.circles, a.points), (b.id, b.circles, b.points));
        assert!((a.radius_m - b.radius_m).abs() < 1e-9);
        assert!((a.fitting_error_m - b.fitting_error_m).abs() < 1e-9);
    }
    assert_eq!(whole.stats.slices, run.stats.slices);
    assert_eq!(run.extraction.stats.points, cloud.len() as u64);
}

#[test]
fn a_stem_on_a_tile_border_is_found_once_with_its_dbh() {
    let (scene, cloud) = plot_cloud(2);
    let p = StemParams::default();
    let whole = extract_stems(&cloud, &p).unwrap();
    let band = BandCloud::from_points(&cloud, &p).unwrap();
    let x0 = band.extent_m()[0];
    // The stem nearest the plot centre with at least 4 m of plot west of it: a tile
    // border through its breast-height position.
    let target = whole
        .extraction
        .trunks
        .iter()
        .filter(|t| position(t).x - x0 > 4.0)
        .min_by(|a, b| position(a).xy().norm().total_cmp(&position(b).xy().norm()))
        .unwrap();
    let at = position(target);
    let params = StemParams {
        tile_size_m: at.x - x0 + 0.01,
        ..StemParams::default()
    };
    let dtm = band.dtm(&params).unwrap();
    let in_band = HeightBand::new(&band, &dtm, &params).unwrap();
    let run = extract_stems_tiled(&in_band, dtm, 0.0, &params, &|_, _| {}).unwrap();
    // Four tiles or more; the border passes 1 cm east of the axis, through the stem.
    assert!(band.extent_m()[2] - x0 > 2.0 * params.tile_size_m);
    assert!(target.radius_m > 0.02);
    let found: Vec<&Trunk> = run
        .extraction
        .trunks
        .iter()
        .filter(|t| (position(t) - at).xy().norm() < 0.3)
        .collect();
    assert_eq!(found.len(), 1, "found {} times", found.len());
    assert!((diameter(found[0]) - diameter(target)).abs() < 1e-3);
    // Its DBH against the simulator's stem.
    let truth = (0..scene.trees.len())
        .filter_map(|i| truth_at(&scene, i, at.z))
        .min_by(|a, b| (a.0 - at).xy().norm().total_cmp(&(b.0 - at).xy().norm()))
        .unwrap();
    assert!((truth.0 - at).xy().norm() < 0.03);
    let dbh_error_m = diameter(found[0]) - 2.0 * truth.1;
    assert!(dbh_error_m.abs() < 0.01, "DBH error {dbh_error_m}");
    // Every stem of the untiled run, and no other, across the tiles.
    assert_same_trunks(&whole.extraction.trunks, &run.extraction.trunks);
}

#[test]
fn the_streamed_band_holds_the_points_below_the_band_top_and_no_more() {
    let (_, cloud) = plot_cloud(3);
    let p = StemParams::default();
    let band = BandCloud::from_points(&cloud, &p).unwrap();
    let dtm = trunkline::stems::build_dtm(&cloud, &p).unwrap();
    let height = |q: &[f64; 3]| q[2] - dtm.height_at(q[0], q[1]);
    let n = cloud.len() as f64;
    let in_band = cloud.iter().filter(|q| height(q) < p.max_height_m).count();
    let below_top = cloud
        .iter()
        .filter(|q| height(q) < keep_above_lowest_m(&p))
        .count();
    let kept = band.kept() as usize;
    eprintln!(
        "{} points: {:.3} below the band top, {:.3} below the keep height above the ground, {:.3} kept, {} bytes",
        cloud.len(),
        in_band as f64 / n,
        below_top as f64 / n,
        kept as f64 / n,
        band.bytes()
    );
    // Every point of the band is kept; what else is kept lies within the keep height of
    // its cell's lowest point (the ground, 6.1 m at the defaults).
    let kept_in_band = band.points().filter(|q| height(q) < p.max_height_m).count();
    assert_eq!(kept_in_band, in_band);
    assert!(
        kept <= below_top + (0.02 * n) as usize,
        "{kept} {below_top}"
    );
    assert!(band.bytes() <= 17 * band.kept());
}

/// The plot read in a memory budget a twentieth of its kept points (all of them
/// written out and read back block by block, and then its height band) gives the
/// trunks of the plot kept in memory, record for record.
#[test]
fn a_plot_read_beyond_its_memory_budget_gives_the_same_trunks() {
    use trunkline::stems::{BandCollector, MemoryStore};
    let (_, cloud) = plot_cloud(4);
    let p = StemParams::default();
    let (mem, want) = tiled(&cloud, &p);
    let anchor = [0, 1, 2].map(|a| cloud.iter().map(|q| q[a]).fold(f64::INFINITY, f64::min));
    let budget = mem.bytes() / 20;
    let mut c = BandCollector::new(&p, anchor, None)
        .unwrap()
        .with_spill(budget, Box::<MemoryStore>::default());
    for batch in cloud.chunks(50_000) {
        c.extend(batch);
        c.check_budget().unwrap();
    }
    c.spill_all().unwrap();
    assert!(c.spilled() >= mem.kept() && c.held_bytes() == 0);
    let out = c.finish();
    assert!(out.is_spilled() && out.bytes() < budget);
    let dtm = out.dtm(&p).unwrap();
    assert!(dtm == mem.dtm(&p).unwrap());
    // The band written out too: the tiles read it block by block.
    let in_band = HeightBand::new_spilled(&out, &dtm, &p, Box::<MemoryStore>::default()).unwrap();
    assert!(in_band.cloud().is_none() && in_band.bytes() == 0);
    let got = extract_stems_tiled(&in_band, dtm, 0.0, &p, &|_, _| {}).unwrap();
    assert!(want.extraction.trunks.len() >= 10);
    assert_eq!(got.extraction.trunks, want.extraction.trunks);
    assert_eq!(got.circles, want.circles);
    assert_eq!(got.stats.slices, want.stats.slices);
}
