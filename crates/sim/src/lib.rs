//! Forest scenes and a LiDAR ray caster, with ground truth (docs/architecture.md `sim/`).
//!
//! - [`generate_scene`]: seeded scenes after Song et al. Fig. 13 — normal woodland, a
//!   highly cluttered forest (dense shrubs and leaves), trees on a large slope — with
//!   straight, tilted, bent and branched trunks, crowns, shrubs and stones.
//! - [`simulate`]: casts every beam of a [`Sensor`](crate::scan::Sensor) (nodding Hokuyo or spinning LiDAR)
//!   at a pose and returns a [`Scan`](crate::scan::Scan) in the sensor frame L with its
//!   [`Truth`]: trees in L and a hit id per point.
//!
//! World frame W: Z up; the ground is `z = slope_x·x + slope_y·y` (0 at the origin) and
//! the default sensor pose is [`pose_on_ground`]`(scene, 0, 0, 0, 0, 0)`, 1 m above it.
//!
//! # Examples
//! ```
//! use trunkline_core::scan::{NoddingSensor, Sensor};
//! use trunkline_sim::{generate_scene, pose_on_ground, simulate, SceneKind, SimOptions};
//! let scene = generate_scene(SceneKind::Normal, 7);
//! let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
//! let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
//! let sim = simulate(&scene, &sensor, &pose, &SimOptions::default(), 1).unwrap();
//! assert_eq!(sim.truth.hit_ids.len(), sim.scan.point_count());
//! ```

#![deny(missing_docs, unreachable_pub)]

pub mod eval;
pub mod generate;
pub mod index;
pub mod localize_sim;
pub mod params;
pub mod raycast;
pub mod scene;
pub mod shapes;
pub mod stand;
pub mod stations;
pub mod truth;
pub mod truth_file;

pub(crate) use trunkline_core::{geometry, scan, trunk, Error, Result};

pub use generate::{generate_scene, generate_scene_with};
pub use index::{RayHit, SceneIndex};
pub use params::{SceneKind, SceneParams};
pub use raycast::{simulate, SimOptions};
pub use scene::{PieceRole, Primitive, Scene, Shape, Tree, TreeForm, TreePiece};
pub use shapes::{Cylinder, GroundPlane, Ray, Sphere};
pub use stations::{merge_stations, slope_plot};
pub use truth::{HitCounts, PieceTruth, PoseRecord, TreeTruth, Truth};

use nalgebra::{Isometry3, Translation3, UnitQuaternion};

/// Hit ids of points that are not on a tree. Tree points carry the tree's id
/// (`0..trees.len()`, always below [`FIRST_SPECIAL`](hit::FIRST_SPECIAL)).
pub mod hit {
    /// Ids at or above this are not trees.
    pub const FIRST_SPECIAL: u32 = u32::MAX - 15;
    /// A mixed pixel: a range between two surfaces at a depth step.
    pub const MIXED: u32 = u32::MAX - 3;
    /// Leaves (crowns, leaf clusters).
    pub const LEAF: u32 = u32::MAX - 2;
    /// Understorey: shrubs and saplings.
    pub const SHRUB: u32 = u32::MAX - 1;
    /// The ground plane and stones on it.
    pub const GROUND: u32 = u32::MAX;

    /// True for a tree id.
    pub fn is_tree(id: u32) -> bool {
        id < FIRST_SPECIAL
    }

    /// `tree`, `mixed`, `leaf`, `shrub`, `ground` or `unknown`.
    pub fn class_name(id: u32) -> &'static str {
        match id {
            GROUND => "ground",
            SHRUB => "shrub",
            LEAF => "leaf",
            MIXED => "mixed",
            t if is_tree(t) => "tree",
            _ => "unknown",
        }
    }
}

/// A simulated scan and its ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulatedScan {
    /// Points in the sensor frame L.
    pub scan: crate::scan::Scan,
    /// What each point hit, and the trees in L.
    pub truth: Truth,
}

/// The pose of a sensor `scene.params.sensor_height_m` (1 m) above the ground at
/// (`x_m`, `y_m`), rotated by `yaw_rad` about Z, `pitch_rad` about Y, `roll_rad` about X
/// (R = Rz·Ry·Rx). Identity rotation keeps frame L level (Z up).
pub fn pose_on_ground(
    scene: &Scene,
    x_m: f64,
    y_m: f64,
    yaw_rad: f64,
    roll_rad: f64,
    pitch_rad: f64,
) -> Isometry3<f64> {
    let z = scene.ground.height_at(x_m, y_m) + scene.params.sensor_height_m;
    Isometry3::from_parts(
        Translation3::new(x_m, y_m, z),
        UnitQuaternion::from_euler_angles(roll_rad, pitch_rad, yaw_rad),
    )
}
