//! Ground truth of a simulated scan, for the `*.truth.json` sidecar and for evaluation:
//! the trees in the sensor frame and a hit id per point.

use super::hit;
use super::params::{SceneKind, SceneParams};
use super::scene::{pieces_surface_distance, PieceRole, Scene, TreeForm};
use super::shapes::GroundPlane;
use crate::geometry::Vec3;
use crate::scan::{Scan, Sensor};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

/// A rigid transform as translation + unit quaternion.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PoseRecord {
    /// Translation, metres.
    pub translation_m: [f64; 3],
    /// Rotation quaternion (x, y, z, w).
    pub rotation_xyzw: [f64; 4],
}

impl PoseRecord {
    /// From a nalgebra isometry.
    pub fn from_isometry(iso: &Isometry3<f64>) -> Self {
        let t = iso.translation.vector;
        let q = iso.rotation.coords;
        PoseRecord {
            translation_m: [t.x, t.y, t.z],
            rotation_xyzw: [q.x, q.y, q.z, q.w],
        }
    }

    /// Back to an isometry (the quaternion is renormalised).
    pub fn to_isometry(&self) -> Isometry3<f64> {
        let [x, y, z, w] = self.rotation_xyzw;
        let [tx, ty, tz] = self.translation_m;
        Isometry3::from_parts(
            Translation3::new(tx, ty, tz),
            UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
        )
    }
}

/// One straight piece of a tree, sensor frame.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PieceTruth {
    /// Main trunk or branch.
    pub role: PieceRole,
    /// Lower axis end, metres (first piece: where the axis meets the ground).
    pub bottom_m: [f64; 3],
    /// Upper axis end, metres.
    pub top_m: [f64; 3],
    /// Radius, metres.
    pub radius_m: f64,
}

/// One tree as the scan saw it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TreeTruth {
    /// Id = hit id of its points = index in [`Truth::trees`].
    pub id: u32,
    /// Shape class.
    pub form: TreeForm,
    /// Trunk radius at the ground, metres.
    pub radius_m: f64,
    /// Whether it has a leafy crown.
    pub has_crown: bool,
    /// Horizontal distance from the sensor to the trunk foot, metres.
    pub distance_m: f64,
    /// Pieces in the sensor frame, trunk pieces first, bottom-up. Each is a capsule; the
    /// first continues below the ground.
    pub pieces: Vec<PieceTruth>,
    /// Distinct rows with at least one point on the tree (mixed pixels excluded).
    pub rows_hit: u32,
    /// Points on the tree (mixed pixels excluded).
    pub points_hit: u32,
}

impl TreeTruth {
    /// The main-trunk pieces.
    pub fn trunk_pieces(&self) -> impl Iterator<Item = &PieceTruth> + '_ {
        self.pieces.iter().filter(|p| p.role == PieceRole::Trunk)
    }

    /// Signed distance from `p` (sensor frame) to the tree surface, metres: min over
    /// pieces of (distance to the axis segment − radius).
    pub fn surface_distance(&self, p: &Vec3) -> f64 {
        let v = |a: [f64; 3]| Vec3::new(a[0], a[1], a[2]);
        pieces_surface_distance(
            self.pieces
                .iter()
                .map(|q| (v(q.bottom_m), v(q.top_m), q.radius_m)),
            p,
        )
    }
}

/// Points per hit class.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct HitCounts {
    /// On trees.
    pub tree: u64,
    /// On the ground and stones.
    pub ground: u64,
    /// On shrubs and saplings.
    pub shrub: u64,
    /// On leaves.
    pub leaf: u64,
    /// Mixed pixels.
    pub mixed: u64,
}

/// Ground truth of one simulated scan.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Truth {
    /// Scene kind.
    pub scene_kind: SceneKind,
    /// Scene generation seed.
    pub scene_seed: u64,
    /// Seed of the scan's noise.
    pub scan_seed: u64,
    /// Scene parameters.
    pub scene_params: SceneParams,
    /// Sensor name (`nodding`, `vlp16`, …).
    pub sensor: String,
    /// Sensor pose in the world frame.
    pub world_from_sensor: PoseRecord,
    /// Ground plane, world frame.
    pub ground: GroundPlane,
    /// Every tree of the scene, seen or not.
    pub trees: Vec<TreeTruth>,
    /// Points per class.
    pub counts: HitCounts,
    /// Hit id of each point, in `scan.points()` order (row by row, column order): a tree
    /// id (`< hit::FIRST_SPECIAL`) or one of the [`hit`] constants.
    pub hit_ids: Vec<u32>,
}

impl Truth {
    /// The tree with `id`.
    pub fn tree(&self, id: u32) -> Option<&TreeTruth> {
        self.trees.get(id as usize)
    }

    /// Indices (into `scan.points()` order) of the points on tree `id`.
    pub fn tree_point_indices(&self, id: u32) -> Vec<usize> {
        (0..self.hit_ids.len())
            .filter(|&i| self.hit_ids[i] == id)
            .collect()
    }

    /// The points of `scan` on tree `id` (`scan` must be the simulated one).
    pub fn tree_points<'a>(
        &'a self,
        scan: &'a Scan,
        id: u32,
    ) -> impl Iterator<Item = &'a crate::scan::Point> + 'a {
        scan.points()
            .zip(&self.hit_ids)
            .filter(move |(_, h)| **h == id)
            .map(|(p, _)| p)
    }

    /// Trees hit on at least `min_rows` distinct rows.
    pub fn trees_seen(&self, min_rows: u32) -> impl Iterator<Item = &TreeTruth> + '_ {
        self.trees.iter().filter(move |t| t.rows_hit >= min_rows)
    }
}

/// Builds the truth; `hit_ids` aligned with `scan.points()`.
pub(crate) fn build_truth(
    scene: &Scene,
    sensor: &Sensor,
    world_from_sensor: &Isometry3<f64>,
    scan_seed: u64,
    scan: &Scan,
    hit_ids: Vec<u32>,
) -> Truth {
    let sensor_from_world = world_from_sensor.inverse();
    let to_l = |v: &Vec3| {
        let p = sensor_from_world * nalgebra::Point3::from(*v);
        [p.x, p.y, p.z]
    };
    let n = scene.trees.len();
    let mut points_hit = vec![0u32; n];
    let mut rows_hit = vec![0u32; n];
    let mut last_row = vec![u32::MAX; n];
    let mut counts = HitCounts::default();
    for (p, &id) in scan.points().zip(&hit_ids) {
        match id {
            hit::GROUND => counts.ground += 1,
            hit::SHRUB => counts.shrub += 1,
            hit::LEAF => counts.leaf += 1,
            hit::MIXED => counts.mixed += 1,
            t if (t as usize) < n => {
                let t = t as usize;
                counts.tree += 1;
                points_hit[t] += 1;
                if last_row[t] != p.row {
                    last_row[t] = p.row;
                    rows_hit[t] += 1;
                }
            }
            _ => {}
        }
    }
    let origin = world_from_sensor.translation.vector;
    let trees = scene
        .trees
        .iter()
        .map(|t| {
            let foot = t.pieces[0].bottom_m;
            TreeTruth {
                id: t.id,
                form: t.form,
                radius_m: t.radius_m,
                has_crown: t.has_crown,
                distance_m: (foot.x - origin.x).hypot(foot.y - origin.y),
                pieces: t
                    .pieces
                    .iter()
                    .map(|q| PieceTruth {
                        role: q.role,
                        bottom_m: to_l(&q.bottom_m),
                        top_m: to_l(&q.top_m),
                        radius_m: q.radius_m,
                    })
                    .collect(),
                rows_hit: rows_hit[t.id as usize],
                points_hit: points_hit[t.id as usize],
            }
        })
        .collect();
    Truth {
        scene_kind: scene.params.kind,
        scene_seed: scene.seed,
        scan_seed,
        scene_params: scene.params.clone(),
        sensor: sensor.name().to_string(),
        world_from_sensor: PoseRecord::from_isometry(world_from_sensor),
        ground: scene.ground,
        trees,
        counts,
        hit_ids,
    }
}
