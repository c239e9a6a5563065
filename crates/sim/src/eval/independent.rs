//! Accuracy against the truth of an independent simulator (`STEM.gt.json`: trees as
//! straight cylinder pieces), matched by that data set's own rule.

use super::{greedy_one_to_one, v, Evaluation, TrunkMatch};
use crate::shapes::point_segment_distance;
use crate::trunk::Trunk;

/// Truth of a scan from an independent simulator (`STEM.gt.json`): trees as straight
/// cylinder pieces, in the sensor frame.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
pub struct IndependentTruth {
    /// The trees.
    pub trees: Vec<IndependentTree>,
    /// Height of the sensor above the ground plane below it, metres.
    #[serde(default)]
    pub sensor_height: Option<f64>,
    /// The ground plane's gradient (dz/dx, dz/dy).
    #[serde(default)]
    pub ground_gradient: Option<[f64; 2]>,
}

impl IndependentTruth {
    /// Ground height at (x, y) in the sensor frame, metres, when the truth gives the plane.
    pub fn ground_z_m(&self, x: f64, y: f64) -> Option<f64> {
        let h = self.sensor_height?;
        let g = self.ground_gradient.unwrap_or([0.0, 0.0]);
        Some(-h + g[0] * x + g[1] * y)
    }

    /// Diameter at 1.3 m above the ground plane of `tree`, from the piece whose axis
    /// crosses that height, metres.
    pub fn dbh_m(&self, tree: u32) -> Option<f64> {
        let t = self.trees.iter().find(|t| t.id == tree)?;
        t.pieces.iter().find_map(|p| {
            let top = [0, 1, 2].map(|k| p.base[k] + p.length * p.direction[k]);
            let h = |q: [f64; 3]| Some(q[2] - self.ground_z_m(q[0], q[1])? - 1.3);
            (h(p.base)? <= 0.0 && h(top)? >= 0.0).then_some(2.0 * p.radius)
        })
    }
}

/// One tree of [`IndependentTruth`].
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
pub struct IndependentTree {
    /// Tree id.
    pub id: u32,
    /// Form (`straight`, `tilted`, `bent`, `branched`).
    #[serde(default)]
    pub form: String,
    /// Trunk radius, metres.
    pub radius: f64,
    /// The trunk as straight cylinders.
    pub pieces: Vec<IndependentPiece>,
    /// Rows with at least one return on the trunk.
    pub rows_hit: u32,
    /// Returns on the trunk pieces.
    #[serde(default)]
    pub points: u64,
}

/// One straight cylinder of an [`IndependentTree`].
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
pub struct IndependentPiece {
    /// Bottom centre, metres.
    pub base: [f64; 3],
    /// Unit direction, up.
    pub direction: [f64; 3],
    /// Radius, metres.
    pub radius: f64,
    /// Length along `direction`, metres.
    pub length: f64,
}

impl IndependentTruth {
    /// Parses `STEM.gt.json`.
    pub fn from_json_str(text: &str) -> crate::Result<Self> {
        serde_json::from_str(text).map_err(|e| crate::Error::Input(format!("truth: {e}")))
    }
}

/// Matches `trunks` against independent truth by its own rule: a trunk matches a tree
/// when the midpoint of its bottom–top segment lies within 0.5 R + 0.15 m of one of the
/// tree's pieces; one-to-one, nearest first. Trees hit on ≥ `min_rows` rows must be found;
/// a match to another tree is neutral (see [`Evaluation::precision_detectable`]); the
/// radius error is against the tree's radius, the axis error against the nearest piece.
pub fn evaluate_independent(
    trunks: &[Trunk],
    truth: &IndependentTruth,
    min_rows: u32,
) -> Evaluation {
    let mut pairs = Vec::new();
    for (ti, t) in trunks.iter().enumerate() {
        let mid = (t.bottom_m + t.top_m) * 0.5;
        for tree in &truth.trees {
            let nearest = tree
                .pieces
                .iter()
                .map(|p| {
                    let a = v(p.base);
                    let dir = v(p.direction);
                    (point_segment_distance(&mid, &a, &(a + dir * p.length)), dir)
                })
                .min_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((d, dir)) = nearest {
                if d <= 0.5 * tree.radius + 0.15 {
                    pairs.push((
                        d,
                        ti,
                        tree.id,
                        (dir, tree.radius, tree.rows_hit >= min_rows),
                    ));
                }
            }
        }
    }
    let matches: Vec<TrunkMatch> = greedy_one_to_one(pairs)
        .into_iter()
        .map(|(d, ti, id, (dir, radius, detectable))| {
            let t = &trunks[ti];
            let axis = t.top_m - t.bottom_m;
            let cos = axis.try_normalize(1e-12).map_or(1.0, |a| a.dot(&dir).abs());
            TrunkMatch {
                trunk: ti,
                tree: id,
                radius_error_m: t.radius_m - radius,
                position_error_m: d,
                axis_error_rad: cos.clamp(0.0, 1.0).acos(),
                detectable,
            }
        })
        .collect();
    let detectable = truth
        .trees
        .iter()
        .filter(|t| t.rows_hit >= min_rows)
        .count();
    Evaluation {
        detectable,
        detected: matches.iter().filter(|m| m.detectable).count(),
        trunks: trunks.len(),
        matched_trunks: matches.len(),
        matches,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::DETECTABLE_MIN_ROWS;
    use crate::geometry::Vec3;
    use crate::trunk::Label;

    fn trunk(x: f64, y: f64, radius_m: f64) -> Trunk {
        Trunk {
            id: 0,
            bottom_m: Vec3::new(x, y, 0.0),
            top_m: Vec3::new(x, y, 2.0),
            direction: Vec3::z(),
            radius_m,
            fitting_error_m: 0.0,
            label: Label::Whole,
            sections: 1,
            circles: 5,
            points: 50,
            section_ids: vec![0],
            dbh: None,
        }
    }

    fn tree(id: u32, x: f64, radius: f64, rows_hit: u32) -> IndependentTree {
        IndependentTree {
            id,
            form: "straight".into(),
            radius,
            pieces: vec![IndependentPiece {
                base: [x, 0.0, -1.0],
                direction: [0.0, 0.0, 1.0],
                radius,
                length: 8.0,
            }],
            rows_hit,
            points: 100,
        }
    }

    #[test]
    fn independent_dbh_is_the_piece_crossing_breast_height_above_the_plane() {
        // Ground z = -1 + 0.5 x under a sensor 1 m up; at x = 2 the ground is at 0, so
        // breast height is z = 1.3: the second piece (z 1.0 to 3.0) holds it.
        let mut t = tree(0, 2.0, 0.2, 40);
        t.pieces[0].length = 2.0;
        t.pieces.push(IndependentPiece {
            base: [2.0, 0.0, 1.0],
            direction: [0.0, 0.0, 1.0],
            radius: 0.15,
            length: 2.0,
        });
        let mut truth = IndependentTruth {
            trees: vec![t],
            sensor_height: Some(1.0),
            ground_gradient: Some([0.5, 0.0]),
        };
        assert_eq!(truth.ground_z_m(2.0, 3.0), Some(0.0));
        assert_eq!(truth.dbh_m(0), Some(0.3));
        // On flat ground 1 m below, breast height is z = 0.3: the first piece.
        truth.ground_gradient = Some([0.0, 0.0]);
        assert_eq!(truth.dbh_m(0), Some(0.4));
        assert_eq!(truth.dbh_m(7), None);
        truth.sensor_height = None;
        assert_eq!(truth.dbh_m(0), None);
    }

    #[test]
    fn independent_truth_matching_follows_its_rule() {
        let truth = IndependentTruth {
            trees: vec![
                tree(0, 5.0, 0.2, 40),
                tree(1, 8.0, 0.1, 5),
                tree(2, 12.0, 0.3, 30),
            ],
            sensor_height: None,
            ground_gradient: None,
        };
        // Within 0.5 R + 0.15 = 0.25 m of tree 0 (at 0.2 m); a duplicate of it nearer
        // still is kept instead; one near the non-detectable tree 1; one far from all.
        let trunks = vec![
            trunk(5.2, 0.0, 0.21),
            trunk(5.05, 0.0, 0.19),
            trunk(8.1, 0.0, 0.1),
            trunk(20.0, 0.0, 0.2),
        ];
        let e = evaluate_independent(&trunks, &truth, DETECTABLE_MIN_ROWS);
        assert_eq!(
            (e.detectable, e.detected, e.trunks, e.matched_trunks),
            (2, 1, 4, 2)
        );
        let m0 = e.matches.iter().find(|m| m.tree == 0).unwrap();
        assert_eq!(m0.trunk, 1, "nearest first");
        assert!((m0.radius_error_m + 0.01).abs() < 1e-12);
        assert!(m0.detectable && m0.axis_error_rad.abs() < 1e-9);
        let m1 = e.matches.iter().find(|m| m.tree == 1).unwrap();
        assert!(!m1.detectable);
        // Tree 1's match is neutral; the duplicate and the far trunk are false positives.
        assert!((e.precision_detectable() - 1.0 / 3.0).abs() < 1e-12);
        assert!((e.recall() - 0.5).abs() < 1e-12);
        // Just outside the radius of the rule: no match.
        let out = evaluate_independent(&[trunk(5.26, 0.0, 0.2)], &truth, DETECTABLE_MIN_ROWS);
        assert_eq!(out.matched_trunks, 0);
    }
}
