//! Scene description: trees and the primitives the ray caster sees. World frame W:
//! Z up, the sensor's default spot at the origin XY.

use super::hit;
use super::params::SceneParams;
use super::shapes::{Aabb, Cylinder, GroundPlane, Sphere};
use crate::geometry::Vec3;
use crate::{Error, Result};

/// Shape class of a tree, as recorded in the truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TreeForm {
    /// One near-vertical piece (lean ≤ 2°).
    Straight,
    /// One piece leaning 5°..15°.
    Tilted,
    /// Two pieces with a kink, joined by a sphere.
    Bent,
    /// A trunk and a thinner branch from its side or top.
    Branched,
}

/// Whether a piece is part of the main trunk or a branch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PieceRole {
    /// Main stem (what the pipeline should return as the trunk landmark).
    Trunk,
    /// A branch leaving the trunk.
    Branch,
}

/// One straight piece of a tree, world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TreePiece {
    /// Trunk or branch.
    pub role: PieceRole,
    /// Lower axis end, metres (for the first trunk piece: where the axis meets the ground).
    pub bottom_m: Vec3,
    /// Upper axis end, metres.
    pub top_m: Vec3,
    /// Radius, metres.
    pub radius_m: f64,
}

/// A tree: its pieces are capsules (cylinder + sphere at the top end; the first piece
/// continues below ground), so the surface distance of a point is
/// min over pieces of (distance to the axis segment − radius).
#[derive(Debug, Clone, PartialEq)]
pub struct Tree {
    /// Tree id = hit id of its points = index in [`Scene::trees`].
    pub id: u32,
    /// Shape class.
    pub form: TreeForm,
    /// Radius of the main trunk at the ground, metres.
    pub radius_m: f64,
    /// Pieces, trunk pieces first, bottom-up.
    pub pieces: Vec<TreePiece>,
    /// Whether a leafy crown sits on top.
    pub has_crown: bool,
}

impl Tree {
    /// Signed distance from `p` (world) to the tree's surface, metres: min over its
    /// pieces of (distance to the axis segment − radius), the first piece continued 1 m
    /// below the ground (its surface reaches below the axis foot on a slope).
    pub fn surface_distance(&self, p: &Vec3) -> f64 {
        pieces_surface_distance(
            self.pieces
                .iter()
                .map(|q| (q.bottom_m, q.top_m, q.radius_m)),
            p,
        )
    }
}

/// Surface distance to capsule pieces `(bottom, top, radius)`; the first piece is
/// continued 1 m below its bottom. `f64::INFINITY` for no pieces.
pub(crate) fn pieces_surface_distance(
    pieces: impl Iterator<Item = (Vec3, Vec3, f64)>,
    p: &Vec3,
) -> f64 {
    let mut best = f64::INFINITY;
    for (i, (bottom, top, radius)) in pieces.enumerate() {
        let bottom = match (i, (top - bottom).try_normalize(0.0)) {
            (0, Some(d)) => bottom - d,
            _ => bottom,
        };
        best = best.min(super::shapes::point_segment_distance(p, &bottom, &top) - radius);
    }
    best
}

/// A geometric primitive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// Finite closed cylinder.
    Cylinder(Cylinder),
    /// Sphere.
    Sphere(Sphere),
}

impl Shape {
    /// Bounding box.
    pub fn bounds(&self) -> Aabb {
        match self {
            Shape::Cylinder(c) => c.bounds(),
            Shape::Sphere(s) => s.bounds(),
        }
    }
}

/// A primitive and the hit id its returns carry (a tree id or a [`hit`] constant).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Primitive {
    /// Geometry, world frame.
    pub shape: Shape,
    /// Hit id.
    pub target: u32,
}

/// A forest scene, world frame (Z up).
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Parameters it was generated with (defaults for a hand-built scene).
    pub params: SceneParams,
    /// Generation seed (0 for a hand-built scene).
    pub seed: u64,
    /// Ground plane (also hit by the ray caster).
    pub ground: GroundPlane,
    /// Trees, `trees[i].id == i`.
    pub trees: Vec<Tree>,
    /// Everything else the ray caster sees besides the ground: tree pieces, joints,
    /// leaves, shrubs, stones.
    pub primitives: Vec<Primitive>,
}

impl Scene {
    /// An empty scene over `ground`, for hand-built tests.
    pub fn new(ground: GroundPlane) -> Self {
        Scene {
            params: SceneParams::default(),
            seed: 0,
            ground,
            trees: Vec::new(),
            primitives: Vec::new(),
        }
    }

    /// Adds a primitive with hit id `target`.
    pub fn add_primitive(&mut self, shape: Shape, target: u32) {
        self.primitives.push(Primitive { shape, target });
    }

    /// Adds a sphere with hit id `target`; ignored unless finite with positive radius.
    pub fn add_sphere(&mut self, center_m: Vec3, radius_m: f64, target: u32) {
        if center_m.iter().all(|v| v.is_finite()) && radius_m.is_finite() && radius_m > 0.0 {
            self.add_primitive(Shape::Sphere(Sphere { center_m, radius_m }), target);
        }
    }

    /// Adds a tree from its pieces (world frame) and returns its id. Each piece becomes
    /// a cylinder plus a sphere of its radius at the top end; the first piece is extended
    /// `bury_m` below its bottom so no gap opens on a slope.
    pub fn add_tree(
        &mut self,
        form: TreeForm,
        pieces: Vec<TreePiece>,
        has_crown: bool,
        bury_m: f64,
    ) -> Result<u32> {
        let id = self.trees.len() as u32;
        if id >= hit::FIRST_SPECIAL {
            return Err(Error::Input("too many trees".into()));
        }
        let first = pieces
            .first()
            .ok_or_else(|| Error::Input("a tree needs a piece".into()))?;
        let radius_m = first.radius_m;
        let mut shapes = Vec::with_capacity(2 * pieces.len());
        for (i, p) in pieces.iter().enumerate() {
            let dir = (p.top_m - p.bottom_m).try_normalize(0.0);
            let bottom = match (i, dir) {
                (0, Some(d)) => p.bottom_m - d * bury_m.max(0.0),
                _ => p.bottom_m,
            };
            let cyl = Cylinder::from_segment(bottom, p.top_m, p.radius_m)
                .ok_or_else(|| Error::Input(format!("tree {id}: degenerate piece {i}")))?;
            shapes.push(Shape::Cylinder(cyl));
            shapes.push(Shape::Sphere(Sphere {
                center_m: p.top_m,
                radius_m: p.radius_m,
            }));
        }
        for s in shapes {
            self.add_primitive(s, id);
        }
        self.trees.push(Tree {
            id,
            form,
            radius_m,
            pieces,
            has_crown,
        });
        Ok(id)
    }

    /// Signed distance from `p` (world) to the surface of tree `id`, metres. `None` for
    /// an unknown id. See [`Tree::surface_distance`].
    pub fn tree_surface_distance(&self, id: u32, p: &Vec3) -> Option<f64> {
        Some(self.trees.get(id as usize)?.surface_distance(p))
    }
}
