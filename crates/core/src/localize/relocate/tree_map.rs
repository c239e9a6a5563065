//! The map side of relocalisation: trees (inventory rows or fused odometry trunks) moved
//! once into a local, levelled frame, with a grid for neighbour look-ups.
//!
//! Map coordinates can be UTM-sized (≈ 5·10⁶ m): the local frame subtracts an origin
//! rounded to whole metres, so the subtraction is exact in `f64` and the same map with
//! or without a constant offset gives the same local coordinates. A map whose trunks
//! carry axes (the map `odometry --map` writes, in the first scan's sensor frame) is also
//! levelled: its reference up (the robust mean trunk direction) becomes +Z.

use super::super::landmark::{reference_up, Landmark};
use super::super::map::MapRecord;
use crate::geometry::Vec3;
use crate::{Error, Result};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector2};
use std::collections::HashMap;

/// Height of the vertical axis given to a tree without one, metres.
const SYNTHETIC_AXIS_M: f64 = 6.0;

/// One map tree, in map coordinates.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MapTree {
    /// Easting (or x), metres.
    pub x_m: f64,
    /// Northing (or y), metres.
    pub y_m: f64,
    /// Ground elevation at the stem, metres, when known.
    pub z_m: Option<f64>,
    /// Diameter at breast height, metres, when known.
    pub dbh_m: Option<f64>,
    /// Axis segment (bottom, top), map coordinates, when known (odometry maps); the
    /// position is then taken on it.
    pub axis_m: Option<[[f64; 3]; 2]>,
}

impl MapTree {
    /// A tree at (`x_m`, `y_m`) with nothing else known.
    pub fn at(x_m: f64, y_m: f64) -> Self {
        MapTree {
            x_m,
            y_m,
            z_m: None,
            dbh_m: None,
            axis_m: None,
        }
    }

    /// A trunk of an odometry map.
    pub fn from_record(r: &MapRecord) -> Self {
        MapTree {
            x_m: r.bottom_m[0],
            y_m: r.bottom_m[1],
            z_m: None,
            dbh_m: Some(2.0 * r.radius_m),
            axis_m: Some([r.bottom_m, r.top_m]),
        }
    }

    fn is_finite(&self) -> bool {
        let opt = |v: Option<f64>| v.is_none_or(f64::is_finite);
        self.x_m.is_finite()
            && self.y_m.is_finite()
            && opt(self.z_m)
            && opt(self.dbh_m)
            && self
                .axis_m
                .is_none_or(|a| a.iter().flatten().all(|v| v.is_finite()))
    }
}

/// One tree in the local frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalTree {
    /// Position at breast height, local XY.
    pub position_m: Vector2<f64>,
    /// Ground (or lowest axis point) elevation, local Z; 0 when unknown.
    pub ground_z_m: f64,
    /// Whether the ground elevation was given.
    pub has_z: bool,
    /// Radius from the DBH, when known.
    pub radius_m: Option<f64>,
    /// The landmark the verification fits to: the tree's axis, or a vertical one.
    pub landmark: Landmark,
    /// Whether `landmark` is a measured axis (else vertical by assumption).
    pub has_axis: bool,
}

/// Uniform grid over local XY: tree indices per cell.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    cell_m: f64,
    cells: HashMap<(i64, i64), Vec<u32>>,
}

impl Grid {
    /// A grid of cell `cell_m` over `points`.
    pub fn new(points: &[Vector2<f64>], cell_m: f64) -> Self {
        let mut cells: HashMap<(i64, i64), Vec<u32>> = HashMap::new();
        for (i, p) in points.iter().enumerate() {
            cells
                .entry(Self::key(p, cell_m))
                .or_default()
                .push(i as u32);
        }
        Grid { cell_m, cells }
    }

    fn key(p: &Vector2<f64>, cell: f64) -> (i64, i64) {
        ((p.x / cell).floor() as i64, (p.y / cell).floor() as i64)
    }

    /// Indices of the points within `radius_m` of `p` (`points` as given to [`Grid::new`]).
    pub fn within(&self, points: &[Vector2<f64>], p: &Vector2<f64>, radius_m: f64) -> Vec<u32> {
        let (lo, hi) = (
            Self::key(&(p - Vector2::repeat(radius_m)), self.cell_m),
            Self::key(&(p + Vector2::repeat(radius_m)), self.cell_m),
        );
        let mut out = Vec::new();
        for i in lo.0..=hi.0 {
            for j in lo.1..=hi.1 {
                if let Some(c) = self.cells.get(&(i, j)) {
                    out.extend(
                        c.iter()
                            .filter(|&&k| (points[k as usize] - p).norm() <= radius_m),
                    );
                }
            }
        }
        out
    }
}

/// The map in its local frame.
#[derive(Debug, Clone, PartialEq)]
pub struct TreeMap {
    /// `map_from_local`: the origin shift and, for a tilted map, the levelling.
    pub map_from_local: Isometry3<f64>,
    /// The trees, in input order.
    pub trees: Vec<LocalTree>,
    /// Positions (breast height, local XY), by tree.
    pub positions_m: Vec<Vector2<f64>>,
    /// Radii by tree, NaN where unknown (compact, for the vote's radius test).
    pub radii_m: Vec<f64>,
    /// Neighbour grid over `positions_m`.
    pub grid: Grid,
    /// Whether any tree has a ground elevation.
    pub has_z: bool,
    /// Whether the trees carry measured axes.
    pub has_axes: bool,
}

impl TreeMap {
    /// Builds the local frame of `trees` (module docs), positions at `breast_height_m`
    /// above the ground (or above the axis bottom). Errors: an empty map or a
    /// non-finite value (the error names the tree's index).
    pub fn new(trees: &[MapTree], breast_height_m: f64, grid_cell_m: f64) -> Result<Self> {
        if trees.is_empty() {
            return Err(Error::Empty {
                what: "the tree map has no trees".into(),
            });
        }
        if let Some(i) = trees.iter().position(|t| !t.is_finite()) {
            return Err(Error::NonFinite {
                what: format!("map tree {i}"),
            });
        }
        let n = trees.len() as f64;
        let round = |v: f64| (v / n).round();
        let origin = Vec3::new(
            round(trees.iter().map(|t| t.x_m).sum()),
            round(trees.iter().map(|t| t.y_m).sum()),
            round(trees.iter().map(|t| t.z_m.unwrap_or(0.0)).sum()),
        );
        let shift = |p: [f64; 3]| Vec3::new(p[0] - origin.x, p[1] - origin.y, p[2] - origin.z);
        let axes: Vec<Option<(Vec3, Vec3)>> = trees
            .iter()
            .map(|t| t.axis_m.map(|[b, tp]| (shift(b), shift(tp))))
            .collect();
        let axis_landmarks: Vec<Landmark> = axes
            .iter()
            .filter_map(|a| a.and_then(|(b, t)| Landmark::new(b, t, 0.1)))
            .collect();
        let has_axes = axis_landmarks.len() * 2 >= trees.len() && !axis_landmarks.is_empty();
        let local_from_shifted = if has_axes {
            let up = reference_up(&axis_landmarks);
            UnitQuaternion::rotation_between(&up, &Vec3::z()).unwrap_or_default()
        } else {
            UnitQuaternion::identity()
        };
        let mut out = Vec::with_capacity(trees.len());
        for (t, axis) in trees.iter().zip(&axes) {
            let radius_m = t.dbh_m.map(|d| 0.5 * d).filter(|r| *r > 0.0);
            let r = radius_m.unwrap_or(0.0);
            let local = match axis.filter(|_| has_axes) {
                Some((b, tp)) => {
                    let (b, tp) = (local_from_shifted * b, local_from_shifted * tp);
                    Landmark::new(b, tp, r)
                }
                None => None,
            };
            let tree = match local {
                Some(l) => {
                    let dz = l.direction.z.max(0.2);
                    let p = l.bottom_m + l.direction * (breast_height_m / dz);
                    LocalTree {
                        position_m: p.xy(),
                        ground_z_m: l.bottom_m.z,
                        has_z: false,
                        radius_m,
                        landmark: l,
                        has_axis: true,
                    }
                }
                None => {
                    let z = t.z_m.map_or(0.0, |z| z - origin.z);
                    let base = Vec3::new(t.x_m - origin.x, t.y_m - origin.y, z);
                    let mut l = Landmark::new(base, base + Vec3::z() * SYNTHETIC_AXIS_M, r)
                        .ok_or_else(|| Error::Input("map tree with a bad position".into()))?;
                    l.ground_foot_m = t.z_m.map(|_| base);
                    LocalTree {
                        position_m: base.xy(),
                        ground_z_m: z,
                        has_z: t.z_m.is_some(),
                        radius_m,
                        landmark: l,
                        has_axis: false,
                    }
                }
            };
            out.push(tree);
        }
        let positions_m: Vec<Vector2<f64>> = out.iter().map(|t| t.position_m).collect();
        let grid = Grid::new(&positions_m, grid_cell_m.max(0.5));
        let radii_m = out.iter().map(|t| t.radius_m.unwrap_or(f64::NAN)).collect();
        let map_from_local =
            Isometry3::from_parts(Translation3::from(origin), local_from_shifted.inverse());
        Ok(TreeMap {
            map_from_local,
            has_z: out.iter().any(|t| t.has_z),
            has_axes,
            trees: out,
            positions_m,
            radii_m,
            grid,
        })
    }

    /// Number of trees.
    pub fn len(&self) -> usize {
        self.trees.len()
    }

    /// True without trees (never, for a built map).
    pub fn is_empty(&self) -> bool {
        self.trees.is_empty()
    }

    /// Map trees within `radius_m` of local `p`.
    pub fn near(&self, p: &Vector2<f64>, radius_m: f64) -> Vec<u32> {
        self.grid.within(&self.positions_m, p, radius_m)
    }

    /// A local point in map coordinates.
    pub fn to_map(&self, p: &Vec3) -> Vec3 {
        self.map_from_local
            .transform_point(&Point3::from(*p))
            .coords
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utm_offset_gives_identical_local_positions() {
        let pts = [(1.25, 3.5), (-4.0, 7.125), (10.5, -2.75)];
        let a: Vec<MapTree> = pts.iter().map(|&(x, y)| MapTree::at(x, y)).collect();
        let b: Vec<MapTree> = pts
            .iter()
            .map(|&(x, y)| MapTree::at(x + 512_345.0, y + 5_123_456.0))
            .collect();
        let (ma, mb) = (
            TreeMap::new(&a, 1.3, 5.0).unwrap(),
            TreeMap::new(&b, 1.3, 5.0).unwrap(),
        );
        assert_eq!(ma.positions_m, mb.positions_m);
        let back = mb.to_map(&Vec3::new(mb.positions_m[1].x, mb.positions_m[1].y, 0.0));
        assert_eq!((back.x, back.y), (-4.0 + 512_345.0, 7.125 + 5_123_456.0));
        assert_eq!(
            ma.near(&(ma.positions_m[0] + Vector2::new(0.3, -0.4)), 1.0),
            vec![0]
        );
        assert!(TreeMap::new(&[], 1.3, 5.0).is_err());
        assert!(TreeMap::new(&[MapTree::at(f64::NAN, 0.0)], 1.3, 5.0).is_err());
    }

    #[test]
    fn tilted_odometry_map_is_levelled() {
        let tilt = UnitQuaternion::from_euler_angles(0.1, -0.05, 0.3);
        let trees: Vec<MapTree> = [(3.0, 1.0), (-2.0, 5.0), (6.0, -4.0), (0.0, -7.0)]
            .iter()
            .map(|&(x, y)| {
                let b = tilt * Vec3::new(x, y, -1.0);
                let t = tilt * Vec3::new(x, y, 5.0);
                MapTree {
                    axis_m: Some([[b.x, b.y, b.z], [t.x, t.y, t.z]]),
                    ..MapTree::at(b.x, b.y)
                }
            })
            .collect();
        let m = TreeMap::new(&trees, 1.3, 5.0).unwrap();
        assert!(m.has_axes);
        for (t, &(x, y)) in m
            .trees
            .iter()
            .zip(&[(3.0, 1.0), (-2.0, 5.0), (6.0, -4.0), (0.0, -7.0)])
        {
            assert!((t.landmark.direction - Vec3::z()).norm() < 1e-9);
            let d = (t.position_m - m.trees[0].position_m).norm();
            let e: f64 = (Vector2::new(x, y) - Vector2::new(3.0, 1.0)).norm();
            assert!((d - e).abs() < 1e-9);
        }
    }
}
