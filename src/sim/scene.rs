//! Scene description: kinds, generation parameters, trees and the primitives the ray
//! caster sees. World frame W: Z up, the sensor's default spot at the origin XY.

use super::hit;
use super::shapes::{Aabb, Cylinder, GroundPlane, Sphere};
use crate::geometry::Vec3;
use crate::{Error, Result};

/// The test scenes of paper 003 Fig. 13.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SceneKind {
    /// Normal woodland, the baseline.
    Normal,
    /// Highly cluttered forest with dense shrubs and leaves.
    Cluttered,
    /// Trees on a large slope (20° by default).
    Sloped,
}

impl SceneKind {
    /// Lower-case name (`normal`, `cluttered`, `sloped`).
    pub fn name(self) -> &'static str {
        match self {
            SceneKind::Normal => "normal",
            SceneKind::Cluttered => "cluttered",
            SceneKind::Sloped => "sloped",
        }
    }
}

impl std::str::FromStr for SceneKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "normal" => Ok(SceneKind::Normal),
            "cluttered" => Ok(SceneKind::Cluttered),
            "sloped" => Ok(SceneKind::Sloped),
            other => Err(Error::param(
                "scene.kind",
                format!("unknown scene kind `{other}` (expected normal, cluttered or sloped)"),
            )),
        }
    }
}

impl std::fmt::Display for SceneKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Parameters of [`generate_scene_with`](super::generate_scene_with). Densities count
/// objects per 100 m² of the annulus between `clear_radius_m` and `max_tree_distance_m`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SceneParams {
    /// Which Fig. 13 scene these parameters describe (recorded in the truth).
    pub kind: SceneKind,
    /// Trees per 100 m². Default 1.2 (normal), 1.4 (cluttered), 1.0 (sloped).
    pub tree_density_per_100m2: f64,
    /// Trees stand within this horizontal distance of the origin, metres. Default 28.
    pub max_tree_distance_m: f64,
    /// No object within this horizontal distance of the origin, metres. Default 1.5.
    pub clear_radius_m: f64,
    /// Least surface-to-surface gap between two trees' pieces, metres. Default 0.6.
    pub min_tree_gap_m: f64,
    /// Median trunk radius (log-normal), metres. Default 0.15.
    pub radius_median_m: f64,
    /// σ of ln(radius). Default 0.45 (≈ 85 % of trunks within 0.08–0.3 m).
    pub radius_log_sigma: f64,
    /// Smallest trunk radius, metres. Default 0.04.
    pub radius_min_m: f64,
    /// Largest trunk radius, metres. Default 0.45.
    pub radius_max_m: f64,
    /// Shortest trunk (ground to top of the main stem), metres. Default 4.
    pub height_min_m: f64,
    /// Tallest trunk, metres. Default 14. Height grows with radius.
    pub height_max_m: f64,
    /// Fraction of tilted trees (lean 5°..`max_tilt_rad`). Default 0.2.
    pub tilted_fraction: f64,
    /// Fraction of bent trees (two pieces, a kink). Default 0.15.
    pub bent_fraction: f64,
    /// Fraction of branched trees (side branch or top fork). Default 0.2. The rest is
    /// straight (lean ≤ 2°).
    pub branched_fraction: f64,
    /// Largest lean of a tilted tree, radians. Default 15°.
    pub max_tilt_rad: f64,
    /// Smallest kink of a bent tree, radians. Default 10°.
    pub kink_min_rad: f64,
    /// Largest kink of a bent tree, radians. Default 30°.
    pub kink_max_rad: f64,
    /// Fraction of trees with a leafy crown. Default 0.5 (cluttered 0.8).
    pub crown_fraction: f64,
    /// Mean number of leaves (small spheres) per crown. Default 150.
    pub leaves_per_crown: u32,
    /// Mean leaf radius, metres. Default 0.06.
    pub leaf_radius_m: f64,
    /// Fraction of trees with low leaf clusters on the trunk (1–3 m). Default 0 (cluttered 0.4).
    pub low_foliage_fraction: f64,
    /// Shrubs per 100 m². Default 0.4 (cluttered 4).
    pub shrub_density_per_100m2: f64,
    /// Mean spheres per shrub. Default 40.
    pub spheres_per_shrub: u32,
    /// Shrubs or leaf clusters placed between the sensor and a tree. Default 3 (cluttered 8).
    pub occluders: u32,
    /// Thin saplings (radius 1–3 cm, tagged as shrub) per 100 m². Default 0 (cluttered 2).
    pub sapling_density_per_100m2: f64,
    /// Half-buried stones (tagged as ground, mild roughness) per 100 m². Default 1.5.
    pub stone_density_per_100m2: f64,
    /// Ground slope, radians. Default 0 (sloped 20°).
    pub ground_slope_rad: f64,
    /// Uphill direction in XY, radians from +X; `None` draws it from the seed.
    pub ground_slope_azimuth_rad: Option<f64>,
    /// Sensor height above the ground, metres. Default 1.0 (robot-mounted scanner).
    pub sensor_height_m: f64,
}

impl Default for SceneParams {
    fn default() -> Self {
        Self::for_kind(SceneKind::Normal)
    }
}

impl SceneParams {
    /// Defaults for one of the Fig. 13 scenes.
    pub fn for_kind(kind: SceneKind) -> Self {
        let base = SceneParams {
            kind,
            tree_density_per_100m2: 1.2,
            max_tree_distance_m: 28.0,
            clear_radius_m: 1.5,
            min_tree_gap_m: 0.6,
            radius_median_m: 0.15,
            radius_log_sigma: 0.45,
            radius_min_m: 0.04,
            radius_max_m: 0.45,
            height_min_m: 4.0,
            height_max_m: 14.0,
            tilted_fraction: 0.2,
            bent_fraction: 0.15,
            branched_fraction: 0.2,
            max_tilt_rad: 15f64.to_radians(),
            kink_min_rad: 10f64.to_radians(),
            kink_max_rad: 30f64.to_radians(),
            crown_fraction: 0.5,
            leaves_per_crown: 150,
            leaf_radius_m: 0.06,
            low_foliage_fraction: 0.0,
            shrub_density_per_100m2: 0.4,
            spheres_per_shrub: 40,
            occluders: 3,
            sapling_density_per_100m2: 0.0,
            stone_density_per_100m2: 1.5,
            ground_slope_rad: 0.0,
            ground_slope_azimuth_rad: None,
            sensor_height_m: 1.0,
        };
        match kind {
            SceneKind::Normal => base,
            SceneKind::Cluttered => SceneParams {
                tree_density_per_100m2: 1.4,
                crown_fraction: 0.8,
                low_foliage_fraction: 0.4,
                shrub_density_per_100m2: 4.0,
                occluders: 8,
                sapling_density_per_100m2: 2.0,
                ..base
            },
            SceneKind::Sloped => SceneParams {
                tree_density_per_100m2: 1.0,
                ground_slope_rad: 20f64.to_radians(),
                stone_density_per_100m2: 2.5,
                ..base
            },
        }
    }

    /// Checks every field; the error names the field (`scene.<field>`).
    pub fn validate(&self) -> Result<()> {
        let finite_in = |name: &str, v: f64, lo: f64, hi: f64| -> Result<()> {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(Error::param(
                    format!("scene.{name}"),
                    format!("{v} is outside [{lo}, {hi}]"),
                ))
            }
        };
        finite_in(
            "tree_density_per_100m2",
            self.tree_density_per_100m2,
            0.0,
            20.0,
        )?;
        finite_in("max_tree_distance_m", self.max_tree_distance_m, 1.0, 200.0)?;
        finite_in(
            "clear_radius_m",
            self.clear_radius_m,
            0.0,
            self.max_tree_distance_m - 0.5,
        )?;
        finite_in("min_tree_gap_m", self.min_tree_gap_m, 0.0, 10.0)?;
        finite_in("radius_min_m", self.radius_min_m, 1e-3, 2.0)?;
        finite_in("radius_max_m", self.radius_max_m, self.radius_min_m, 2.0)?;
        finite_in(
            "radius_median_m",
            self.radius_median_m,
            self.radius_min_m,
            self.radius_max_m,
        )?;
        finite_in("radius_log_sigma", self.radius_log_sigma, 0.0, 3.0)?;
        finite_in("height_min_m", self.height_min_m, 0.5, 100.0)?;
        finite_in("height_max_m", self.height_max_m, self.height_min_m, 100.0)?;
        finite_in("tilted_fraction", self.tilted_fraction, 0.0, 1.0)?;
        finite_in("bent_fraction", self.bent_fraction, 0.0, 1.0)?;
        finite_in("branched_fraction", self.branched_fraction, 0.0, 1.0)?;
        let forms = self.tilted_fraction + self.bent_fraction + self.branched_fraction;
        if forms > 1.0 + 1e-12 {
            return Err(Error::param(
                "scene.tilted_fraction",
                format!("tilted + bent + branched fractions sum to {forms} > 1"),
            ));
        }
        finite_in("max_tilt_rad", self.max_tilt_rad, 0.0, 45f64.to_radians())?;
        finite_in("kink_min_rad", self.kink_min_rad, 0.0, 60f64.to_radians())?;
        finite_in(
            "kink_max_rad",
            self.kink_max_rad,
            self.kink_min_rad,
            60f64.to_radians(),
        )?;
        finite_in("crown_fraction", self.crown_fraction, 0.0, 1.0)?;
        finite_in(
            "leaves_per_crown",
            self.leaves_per_crown as f64,
            0.0,
            5000.0,
        )?;
        finite_in("leaf_radius_m", self.leaf_radius_m, 1e-3, 0.5)?;
        finite_in("low_foliage_fraction", self.low_foliage_fraction, 0.0, 1.0)?;
        finite_in(
            "shrub_density_per_100m2",
            self.shrub_density_per_100m2,
            0.0,
            50.0,
        )?;
        finite_in(
            "spheres_per_shrub",
            self.spheres_per_shrub as f64,
            0.0,
            1000.0,
        )?;
        finite_in("occluders", self.occluders as f64, 0.0, 1000.0)?;
        finite_in(
            "sapling_density_per_100m2",
            self.sapling_density_per_100m2,
            0.0,
            50.0,
        )?;
        finite_in(
            "stone_density_per_100m2",
            self.stone_density_per_100m2,
            0.0,
            50.0,
        )?;
        finite_in(
            "ground_slope_rad",
            self.ground_slope_rad,
            0.0,
            45f64.to_radians(),
        )?;
        if let Some(a) = self.ground_slope_azimuth_rad {
            finite_in("ground_slope_azimuth_rad", a, -1e3, 1e3)?;
        }
        finite_in("sensor_height_m", self.sensor_height_m, 0.05, 50.0)?;
        Ok(())
    }
}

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
