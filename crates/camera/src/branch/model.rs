//! Branch model (the stereo fruit-tree paper §2, §3, §4): each skeleton branch is approximated by a polyline
//! (multi-segment approximation), each vertex gets a radius from the distance transform
//! and a 3D point by triangulation, and each pair of consecutive vertices becomes a piece
//! `{(x1, y1, z1), R1; (x2, y2, z2), R2}` drawn as a 12-sided frustum.

use super::disparity::DisparityMap;
use super::graph::SkeletonBranch;
use super::params::{BranchModelParams, StereoCamera};
use crate::geometry::{frustum, polyline, TriMesh, Vec2, Vec3};
use crate::imaging::DistanceMap;

/// One polyline vertex of a branch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BranchVertex {
    /// Column `u`, pixels of the left image.
    pub u_px: f64,
    /// Row `v`, pixels of the left image.
    pub v_px: f64,
    /// Branch radius in the image: distance transform at the vertex − 0.5 (the distance
    /// runs between pixel centres; the branch edge lies half a pixel before the first
    /// background centre), pixels.
    pub radius_px: f64,
    /// Disparity used for the vertex (median of nearby valid branch pixels), pixels.
    pub disparity_px: Option<f64>,
    /// Triangulated point, metres, left camera frame (X right, Y down, Z forward).
    pub point_m: Option<Vec3>,
    /// Radius in space, `radius_px · Z / f`, metres.
    pub radius_m: Option<f64>,
}

/// A skeleton branch and its polyline.
#[derive(Debug, Clone, PartialEq)]
pub struct Branch {
    /// Skeleton pixels on the branch.
    pub skeleton_px: usize,
    /// Polyline vertices, in order along the branch.
    pub vertices: Vec<BranchVertex>,
}

/// One module of the model, `{(x1, y1, z1), R1; (x2, y2, z2), R2}` (paper §4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BranchPiece {
    /// Index of the branch in [`BranchModel::branches`].
    pub branch: usize,
    /// Index of the first vertex; the piece joins it to the next one.
    pub vertex: usize,
    /// First end, metres.
    pub bottom_m: Vec3,
    /// Radius at the first end, metres.
    pub r_bottom_m: f64,
    /// Second end, metres.
    pub top_m: Vec3,
    /// Radius at the second end, metres.
    pub r_top_m: f64,
}

/// Branches, their pieces and the joined mesh.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BranchModel {
    /// One entry per skeleton branch.
    pub branches: Vec<Branch>,
    /// Pieces whose two vertices both have a 3D point.
    pub pieces: Vec<BranchPiece>,
    /// All pieces as 12-sided frustums (24 vertices each), one mesh.
    pub mesh: TriMesh,
}

impl BranchModel {
    /// Median skeleton pixels per branch (the upper middle for an even count); `None`
    /// without branches.
    pub fn median_branch_px(&self) -> Option<usize> {
        let mut lengths: Vec<usize> = self.branches.iter().map(|b| b.skeleton_px).collect();
        if lengths.is_empty() {
            return None;
        }
        let mid = lengths.len() / 2;
        Some(*lengths.select_nth_unstable(mid).1)
    }
}

/// Median of the valid disparities at branch pixels within `r` (Chebyshev) of `(u, v)`.
fn local_disparity(
    map: &DisparityMap,
    mask: &[bool],
    u: usize,
    v: usize,
    r: usize,
    buf: &mut Vec<f32>,
) -> Option<f64> {
    buf.clear();
    let (w, h) = (map.width, map.height);
    for y in v.saturating_sub(r)..(v + r + 1).min(h) {
        for x in u.saturating_sub(r)..(u + r + 1).min(w) {
            let i = y * w + x;
            let d = map.disparity_px[i];
            if mask[i] && d.is_finite() {
                buf.push(d);
            }
        }
    }
    if buf.is_empty() {
        return None;
    }
    let mid = buf.len() / 2;
    let (_, m, _) = buf.select_nth_unstable_by(mid, f32::total_cmp);
    Some(*m as f64)
}

/// Builds the model of `branches` (paper §2–§4).
///
/// `mask` is the branch mask the skeleton came from (row-major, the size of `distance`
/// and `disparity`).
pub fn build_model(
    branches: &[SkeletonBranch],
    distance: &DistanceMap,
    disparity: &DisparityMap,
    mask: &[bool],
    camera: &StereoCamera,
    p: &BranchModelParams,
) -> BranchModel {
    let mut model = BranchModel::default();
    let mut buf = Vec::new();
    for (bi, sb) in branches.iter().enumerate() {
        let pts: Vec<Vec2> = sb
            .pixels
            .iter()
            .map(|&(x, y)| Vec2::new(x as f64, y as f64))
            .collect();
        let keep = polyline::simplify(&pts, p.polyline_tolerance_px);
        let vertices: Vec<BranchVertex> = keep
            .iter()
            .map(|&k| {
                let (u, v) = (sb.pixels[k].0 as usize, sb.pixels[k].1 as usize);
                let edt = distance.get(u, v).unwrap_or(0.0) as f64;
                let radius_px = if edt.is_finite() {
                    (edt - 0.5).max(0.5)
                } else {
                    0.5
                };
                let disparity_px =
                    local_disparity(disparity, mask, u, v, p.disparity_radius_px, &mut buf);
                let point_m = disparity_px.and_then(|d| camera.triangulate(u as f64, v as f64, d));
                let radius_m = point_m.map(|pt| radius_px * pt.z / camera.focal_px);
                BranchVertex {
                    u_px: u as f64,
                    v_px: v as f64,
                    radius_px,
                    disparity_px,
                    point_m,
                    radius_m,
                }
            })
            .collect();
        for (k, pair) in vertices.windows(2).enumerate() {
            let (a, b) = (&pair[0], &pair[1]);
            let (Some(pa), Some(pb), Some(ra), Some(rb)) =
                (a.point_m, b.point_m, a.radius_m, b.radius_m)
            else {
                continue;
            };
            if let Some(m) = frustum(pa, ra, pb, rb) {
                model.mesh.append(&m);
                model.pieces.push(BranchPiece {
                    branch: bi,
                    vertex: k,
                    bottom_m: pa,
                    r_bottom_m: ra,
                    top_m: pb,
                    r_top_m: rb,
                });
            }
        }
        model.branches.push(Branch {
            skeleton_px: sb.pixels.len(),
            vertices,
        });
    }
    model
}
