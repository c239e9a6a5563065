//! `mode.paper` turns every addition off: where one acts the outputs differ from the
//! default, where none acts they are the same.
use trunkline::geometry::{orthonormal_basis, Vec2, Vec3};
use trunkline::params::Params;
use trunkline::scan::{NoddingSensor, Point, Sensor};
use trunkline::sim::{generate_scene, pose_on_ground, simulate, SceneKind, SimOptions};
use trunkline::trunk::axis::{fit_section, SectionOutcome};
use trunkline::trunk::circle::{fit_segment_circle, SegmentContext};
use trunkline::trunk::extract;
use trunkline::trunk::section::{Section, SectionSegment};
use trunkline::trunk::segment::{same_surface, same_surface_paper, segment_row, segment_row_paper};

/// Near hits of beams every `step` on a circle, in beam order, with their beam indices.
fn arc(centre: Vec2, radius: f64, step: f64, z: f64) -> (Vec<[f32; 3]>, Vec<i32>) {
    let (mut pts, mut cols) = (Vec::new(), Vec::new());
    for k in -1000..1000 {
        let a = k as f64 * step;
        let d = Vec2::new(a.cos(), a.sin());
        let b = d.dot(&centre);
        let disc = b * b - (centre.norm_squared() - radius * radius);
        if disc >= 0.0 && b > 0.0 {
            let t = b - disc.sqrt();
            pts.push([(t * d.x) as f32, (t * d.y) as f32, z as f32]);
            cols.push(k);
        }
    }
    (pts, cols)
}

fn context<'a>(
    basis: &'a trunkline::geometry::Basis,
    params: &Params,
    span: u32,
) -> SegmentContext<'a> {
    let s = SectionSegment {
        row: 0,
        start: 0,
        end: 0,
        first_column: 10,
        last_column: 10 + span,
        prev_m: None,
        next_m: None,
        prev_beyond_m: None,
        next_beyond_m: None,
        at_fov_edge: false,
    };
    SegmentContext::of_segment(basis, &s, params, None)
}

#[test]
fn circle_end_checks_act_only_on_hidden_ends() {
    let basis = orthonormal_basis(Vec3::z()).unwrap();
    let step = 0.25f64.to_radians();
    let (pts, cols) = arc(Vec2::new(6.0, 0.4), 0.25, step, 0.0);
    let span = (cols[cols.len() - 1] - cols[0]) as u32;
    let (ours, paper) = (Params::default(), Params::paper());
    // Both ends silhouettes: the same circle.
    let a = fit_segment_circle(&pts, &context(&basis, &ours, span));
    let b = fit_segment_circle(&pts, &context(&basis, &paper, span));
    assert!(a.valid && b.valid);
    assert_eq!((a.center_m, a.radius_m), (b.center_m, b.radius_m));
    // The beam before the first point returned from a nearer trunk: hidden for us only.
    let p = pts[0];
    let occluder = [p[0] * 0.6, p[1] * 0.6, 0.0];
    let mut ctx = context(&basis, &ours, span);
    ctx.prev_m = Some(occluder);
    let a = fit_segment_circle(&pts, &ctx);
    assert!(!a.valid && a.tangent.is_some());
    let mut ctx = context(&basis, &paper, span);
    ctx.prev_m = Some(occluder);
    let b = fit_segment_circle(&pts, &ctx);
    assert!(b.valid && b.tangent.is_none());
}

#[test]
fn occlusion_test_is_one_sided_in_paper_mode() {
    // A farther point after a near one: D_t with the farther point as tangent point is
    // larger, so a narrow band of gaps passes only the symmetric test.
    let step = 0.25f64.to_radians();
    let (near, far) = (5.0, 5.5);
    let a = [near, 0.0];
    let mut found = false;
    for i in 1..5000 {
        let r = near + (far - near) * i as f64 / 5000.0;
        let b = [r * step.cos(), r * step.sin()];
        if same_surface(a, b, 0.5) != same_surface_paper(a, b, 0.5) {
            assert!(
                same_surface(a, b, 0.5),
                "the symmetric test only accepts more"
            );
            found = true;
        }
    }
    assert!(found);
    // A smooth arc: both tests cut it the same way.
    let (pts, cols) = arc(Vec2::new(7.0, -0.5), 0.3, step, 0.0);
    let row: Vec<Point> = pts
        .iter()
        .zip(&cols)
        .map(|(p, &c)| Point::new(p[0], p[1], p[2], 0, (c + 1000) as u32))
        .collect();
    let (mut s1, mut s2) = (Vec::new(), Vec::new());
    segment_row(&row, 0.5, &mut s1);
    segment_row_paper(&row, 0.5, &mut s2);
    assert_eq!(s1, s2);
    assert_eq!(s1.len(), 1);
}

#[test]
fn tilt_limit_acts_only_outside_paper_mode() {
    // A section of circles stacked along a 70° lean: rejected by our tilt limit.
    let step = 0.25f64.to_radians();
    let mut s = Section::default();
    for k in 0..8 {
        let z = 0.1 * k as f64;
        let c = Vec2::new(6.0 + z * 70f64.to_radians().tan(), 0.3);
        let (pts, cols) = arc(c, 0.2, step, z);
        let start = s.points.len() as u32;
        s.points.extend_from_slice(&pts);
        s.segments.push(SectionSegment {
            row: k,
            start,
            end: s.points.len() as u32,
            first_column: (cols[0] + 1000) as u32,
            last_column: (cols[cols.len() - 1] + 1000) as u32,
            prev_m: None,
            next_m: None,
            prev_beyond_m: None,
            next_beyond_m: None,
            at_fov_edge: false,
        });
    }
    assert!(matches!(
        fit_section(s.clone(), &Params::default())[..],
        [SectionOutcome::Rejected { .. }]
    ));
    assert!(matches!(
        fit_section(s, &Params::paper())[..],
        [SectionOutcome::Fitted(_)]
    ));
}

#[test]
fn paper_mode_runs_no_cross_lines_and_changes_a_cluttered_scan() {
    let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    let scene = generate_scene(SceneKind::Cluttered, 3);
    let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
    let sim = simulate(&scene, &sensor, &pose, &SimOptions::default(), 3).unwrap();
    let mut ours = Params::default();
    ours.cross.enabled = true;
    let mut paper = Params::paper();
    paper.cross.enabled = true;
    let a = extract(&sim.scan, &ours).unwrap();
    let b = extract(&sim.scan, &paper).unwrap();
    assert!(a.stats.cross.points > 0);
    assert_eq!(b.stats.cross.points, 0);
    assert_ne!(a.trunks, b.trunks);
    // Same stages 1–2 counts apart from the one-sided occlusion test.
    assert_eq!(a.stats.rows, b.stats.rows);
    assert_eq!(a.stats.points, b.stats.points);
}

#[test]
fn paper_flag_sets_the_mode() {
    let exe = env!("CARGO_BIN_EXE_trunkline");
    let out = std::process::Command::new(exe)
        .args(["extract", "--print-params", "--paper"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let p = Params::from_toml_str(&text).unwrap();
    assert!(p.mode.paper);
    let out = std::process::Command::new(exe)
        .args(["extract", "--print-params"])
        .output()
        .unwrap();
    let p = Params::from_toml_str(&String::from_utf8(out.stdout).unwrap()).unwrap();
    assert!(!p.mode.paper);
}
