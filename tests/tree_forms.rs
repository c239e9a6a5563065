//! Broken, bent and branched trees (Song et al. §V-A, Fig. 10): each gives exactly one
//! trunk with the expected label, on hand-built scenes scanned by the simulated nodding
//! Hokuyo without noise.

use nalgebra::{Isometry3, Vector3};
use trunkline::params::Params;
use trunkline::scan::{NoddingSensor, Sensor};
use trunkline::sim::{simulate, GroundPlane, PieceRole, Scene, SimOptions, TreeForm, TreePiece};
use trunkline::trunk::{extract, Label, Trunk};

fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
    Vector3::new(x, y, z)
}

fn piece(role: PieceRole, b: Vector3<f64>, t: Vector3<f64>, r: f64) -> TreePiece {
    TreePiece {
        role,
        bottom_m: b,
        top_m: t,
        radius_m: r,
    }
}

fn flat() -> Scene {
    Scene::new(GroundPlane {
        slope_x: 0.0,
        slope_y: 0.0,
        height_m: 0.0,
    })
}

/// Scans the scene from 1 m above the origin and returns the trunks near (x, y).
fn trunks_near(scene: &Scene, x: f64, y: f64) -> Vec<Trunk> {
    let pose = Isometry3::translation(0.0, 0.0, 1.0);
    let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    let sim = simulate(scene, &sensor, &pose, &SimOptions::noiseless(), 1).unwrap();
    let ex = extract(&sim.scan, &Params::default()).unwrap();
    ex.trunks
        .into_iter()
        .filter(|t| ((t.bottom_m.x - x).powi(2) + (t.bottom_m.y - y).powi(2)).sqrt() < 1.0)
        .collect()
}

#[test]
fn straight_tree_is_one_whole_trunk() {
    let mut s = flat();
    s.add_tree(
        TreeForm::Straight,
        vec![piece(
            PieceRole::Trunk,
            v(5.0, 1.0, 0.0),
            v(5.0, 1.0, 8.0),
            0.2,
        )],
        false,
        0.5,
    )
    .unwrap();
    let t = trunks_near(&s, 5.0, 1.0);
    assert_eq!(t.len(), 1, "{t:#?}");
    assert_eq!(t[0].label, Label::Whole);
    assert!((t[0].radius_m - 0.2).abs() < 0.01, "{}", t[0].radius_m);
    assert!(t[0].direction.z > 0.9995);
}

#[test]
fn broken_tree_is_one_non_branched_trunk() {
    // A bush in front of the trunk hides it from 1.5 m to 2.5 m above the ground.
    let mut s = flat();
    s.add_tree(
        TreeForm::Straight,
        vec![piece(
            PieceRole::Trunk,
            v(6.0, 0.5, 0.0),
            v(6.0, 0.5, 8.0),
            0.18,
        )],
        false,
        0.5,
    )
    .unwrap();
    s.add_sphere(v(4.0, 0.33, 2.0), 0.45, trunkline::sim::hit::SHRUB);
    let t = trunks_near(&s, 6.0, 0.5);
    assert_eq!(t.len(), 1, "{t:#?}");
    assert_eq!(t[0].label, Label::NonBranched);
    assert!(t[0].sections >= 2);
    assert!(
        t[0].length_m() > 5.0,
        "both parts merged: {}",
        t[0].length_m()
    );
}

#[test]
fn bent_tree_is_one_non_branched_trunk_below_the_kink() {
    let mut s = flat();
    let kink = v(5.0, -1.0, 3.0);
    let lean = 25f64.to_radians();
    let top = kink + v(lean.sin(), 0.0, lean.cos()) * 4.0;
    s.add_tree(
        TreeForm::Bent,
        vec![
            piece(PieceRole::Trunk, v(5.0, -1.0, 0.0), kink, 0.2),
            piece(PieceRole::Trunk, kink, top, 0.2),
        ],
        false,
        0.5,
    )
    .unwrap();
    let t = trunks_near(&s, 5.0, -1.0);
    assert_eq!(t.len(), 1, "{t:#?}");
    assert_eq!(t[0].label, Label::NonBranched);
    // The orientation change detector keeps the lower, vertical part.
    assert!(t[0].direction.z > 0.999, "{:?}", t[0].direction);
    assert!(t[0].top_m.z < kink.z - 1.0 + 0.4, "top {:?}", t[0].top_m);
}

#[test]
fn branched_tree_is_one_branched_trunk() {
    let mut s = flat();
    let fork = v(4.5, 2.0, 2.5);
    let lean = 35f64.to_radians();
    s.add_tree(
        TreeForm::Branched,
        vec![
            piece(PieceRole::Trunk, v(4.5, 2.0, 0.0), v(4.5, 2.0, 8.0), 0.22),
            piece(
                PieceRole::Branch,
                fork,
                fork + v(0.0, lean.sin(), lean.cos()) * 3.5,
                0.12,
            ),
        ],
        false,
        0.5,
    )
    .unwrap();
    let t = trunks_near(&s, 4.5, 2.0);
    assert_eq!(t.len(), 1, "{t:#?}");
    assert_eq!(t[0].label, Label::Branched);
    assert!(
        t[0].direction.z > 0.999,
        "the trunk, not the branch: {:?}",
        t[0].direction
    );
    assert!((t[0].radius_m - 0.22).abs() < 0.015, "{}", t[0].radius_m);
}
