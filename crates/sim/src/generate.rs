//! Seeded, deterministic forest generation for the three scenes of Song et al. Fig. 13.
//!
//! Each object class draws from its own random stream (derived from the seed), so
//! changing, say, the shrub density leaves the trees where they were.

use super::hit;
use super::params::{SceneKind, SceneParams};
use super::scene::{PieceRole, Scene, Shape, TreeForm, TreePiece};
use super::shapes::{point_segment_distance, segment_segment_distance, Cylinder, GroundPlane};
use crate::geometry::{orthonormal_basis, Vec3};
use crate::{Error, Result};
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, LogNormal};
use rand_pcg::Pcg64;

/// The default scene of `kind` from `seed` (see [`SceneParams::for_kind`]).
pub fn generate_scene(kind: SceneKind, seed: u64) -> Scene {
    generate_scene_with(&SceneParams::for_kind(kind), seed)
        .expect("default scene parameters are valid")
}

/// A scene from explicit parameters; they are validated first.
pub fn generate_scene_with(params: &SceneParams, seed: u64) -> Result<Scene> {
    params.validate()?;
    let p = params;
    let mut rng_ground = stream(seed, 1);
    let azimuth = p
        .ground_slope_azimuth_rad
        .unwrap_or_else(|| rng_ground.random_range(0.0..std::f64::consts::TAU));
    let gradient = p.ground_slope_rad.tan();
    let ground = GroundPlane {
        slope_x: gradient * azimuth.cos(),
        slope_y: gradient * azimuth.sin(),
        height_m: 0.0,
    };
    let mut scene = Scene::new(ground);
    scene.params = p.clone();
    scene.seed = seed;
    place_trees(&mut scene, &mut stream(seed, 2))?;
    add_foliage(&mut scene, &mut stream(seed, 3));
    add_understorey(&mut scene, &mut stream(seed, 4));
    add_occluders(&mut scene, &mut stream(seed, 5));
    Ok(scene)
}

/// Independent random stream `k` of `seed`.
fn stream(seed: u64, k: u64) -> Pcg64 {
    Pcg64::seed_from_u64(seed ^ k.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// Uniform point in the annulus `r0 ≤ |p| ≤ r1` (XY).
fn annulus(rng: &mut Pcg64, r0: f64, r1: f64) -> (f64, f64) {
    let r = (rng.random_range(0.0..=1.0) * (r1 * r1 - r0 * r0) + r0 * r0).sqrt();
    let a = rng.random_range(0.0..std::f64::consts::TAU);
    (r * a.cos(), r * a.sin())
}

/// Uniform in `[lo, hi]`, tolerating `lo >= hi` (returns `lo`).
fn uniform(rng: &mut Pcg64, lo: f64, hi: f64) -> f64 {
    if hi > lo {
        rng.random_range(lo..hi)
    } else {
        lo
    }
}

/// Unit direction at a polar angle uniform in `[lo_rad, hi_rad]` from +Z, random azimuth.
fn lean(rng: &mut Pcg64, lo_rad: f64, hi_rad: f64) -> Vec3 {
    let polar_rad = uniform(rng, lo_rad, hi_rad);
    let a = rng.random_range(0.0..std::f64::consts::TAU);
    let (s, c) = polar_rad.sin_cos();
    Vec3::new(s * a.cos(), s * a.sin(), c)
}

/// Uniform point in the unit ball (z ≥ 0 only when `upper_half`).
fn in_ball(rng: &mut Pcg64, upper_half: bool) -> Vec3 {
    loop {
        let z_lo = if upper_half { 0.0 } else { -1.0 };
        let v = Vec3::new(
            rng.random_range(-1.0..=1.0),
            rng.random_range(-1.0..=1.0),
            rng.random_range(z_lo..=1.0),
        );
        if v.norm_squared() <= 1.0 {
            return v;
        }
    }
}

/// Objects of a class for a density per 100 m² over the scene's annulus.
fn count_for(p: &SceneParams, density_per_100m2: f64) -> usize {
    let (r0, r1) = (p.clear_radius_m, p.max_tree_distance_m);
    let area_m2 = std::f64::consts::PI * (r1 * r1 - r0 * r0);
    (density_per_100m2 * area_m2 / 100.0).round() as usize
}

fn piece(role: PieceRole, bottom_m: Vec3, top_m: Vec3, radius_m: f64) -> TreePiece {
    TreePiece {
        role,
        bottom_m,
        top_m,
        radius_m,
    }
}

/// Pieces of one tree of `form` standing at `base` (world), trunk radius `r`, height `h`.
fn tree_pieces(
    rng: &mut Pcg64,
    p: &SceneParams,
    form: TreeForm,
    base: Vec3,
    r: f64,
    h: f64,
) -> Vec<TreePiece> {
    use PieceRole::{Branch, Trunk};
    match form {
        TreeForm::Straight => {
            let d = lean(rng, 0.0, 2f64.to_radians());
            vec![piece(Trunk, base, base + d * h, r)]
        }
        TreeForm::Tilted => {
            let lo = 5f64.to_radians().min(p.max_tilt_rad);
            let d = lean(rng, lo, p.max_tilt_rad);
            vec![piece(Trunk, base, base + d * h, r)]
        }
        TreeForm::Bent => {
            let d1 = lean(rng, 0.0, 5f64.to_radians());
            let f = uniform(rng, 0.3, 0.6);
            let joint = base + d1 * (f * h);
            let kink = uniform(rng, p.kink_min_rad, p.kink_max_rad);
            let b = orthonormal_basis(d1).expect("unit lean direction");
            let a = rng.random_range(0.0..std::f64::consts::TAU);
            let u = b.u * a.cos() + b.v * a.sin();
            let d2 = d1 * kink.cos() + u * kink.sin();
            vec![
                piece(Trunk, base, joint, r),
                piece(Trunk, joint, joint + d2 * ((1.0 - f) * h), r),
            ]
        }
        TreeForm::Branched => {
            let d = lean(rng, 0.0, 3f64.to_radians());
            if rng.random_bool(0.5) {
                // Side branch from the lower trunk, in the scanner's view.
                let hb = (uniform(rng, 0.25, 0.5) * h).min(4.5);
                let start = base + d * hb;
                let db = lean(rng, 30f64.to_radians(), 60f64.to_radians());
                let len = uniform(rng, 1.5, 4.0).min(0.8 * h);
                let rb = (r * uniform(rng, 0.35, 0.6)).max(0.02);
                vec![
                    piece(Trunk, base, base + d * h, r),
                    piece(Branch, start, start + db * len, rb),
                ]
            } else {
                // Top fork: the stem goes on thinner, a branch leaves at 25–45°.
                let f = uniform(rng, 0.5, 0.7);
                let fork = base + d * (f * h);
                let rest = (1.0 - f) * h;
                let dc = lean(rng, 0.0, 8f64.to_radians());
                let db = lean(rng, 25f64.to_radians(), 45f64.to_radians());
                let lb = rest * uniform(rng, 0.6, 1.0);
                vec![
                    piece(Trunk, base, fork, r),
                    piece(Trunk, fork, fork + dc * rest, 0.8 * r),
                    piece(Branch, fork, fork + db * lb, (0.6 * r).max(0.02)),
                ]
            }
        }
    }
}

/// Places trees by rejection: inside the annulus, clear of the sensor, `min_tree_gap_m`
/// between any two pieces of different trees.
fn place_trees(scene: &mut Scene, rng: &mut Pcg64) -> Result<()> {
    let p = scene.params.clone();
    let target = count_for(&p, p.tree_density_per_100m2);
    let radius_dist = LogNormal::new(p.radius_median_m.ln(), p.radius_log_sigma)
        .map_err(|e| Error::param("scene.radius_log_sigma", e.to_string()))?;
    let slope_tan = p.ground_slope_rad.tan();
    let mut placed: Vec<Vec<TreePiece>> = Vec::new();
    let mut attempts = 0usize;
    while placed.len() < target && attempts < 60 * target + 100 {
        attempts += 1;
        let r = radius_dist
            .sample(rng)
            .clamp(p.radius_min_m, p.radius_max_m);
        if p.max_tree_distance_m - r <= p.clear_radius_m + r {
            continue;
        }
        let (x, y) = annulus(rng, p.clear_radius_m + r, p.max_tree_distance_m - r);
        let base = Vec3::new(x, y, scene.ground.height_at(x, y));
        let size = (r - p.radius_min_m) / (p.radius_max_m - p.radius_min_m).max(1e-9);
        let t = (0.25 + 0.6 * size + uniform(rng, -0.25, 0.25)).clamp(0.0, 1.0);
        let h = p.height_min_m + (p.height_max_m - p.height_min_m) * t;
        let u: f64 = rng.random_range(0.0..1.0);
        let form = if u < p.tilted_fraction {
            TreeForm::Tilted
        } else if u < p.tilted_fraction + p.bent_fraction {
            TreeForm::Bent
        } else if u < p.tilted_fraction + p.bent_fraction + p.branched_fraction {
            TreeForm::Branched
        } else {
            TreeForm::Straight
        };
        let pieces = tree_pieces(rng, &p, form, base, r, h);
        let clear_of_sensor = pieces.iter().all(|q| {
            let flat = |v: Vec3| Vec3::new(v.x, v.y, 0.0);
            point_segment_distance(&Vec3::zeros(), &flat(q.bottom_m), &flat(q.top_m))
                >= p.clear_radius_m + q.radius_m
        });
        let apart = placed.iter().flatten().all(|o| {
            pieces.iter().all(|q| {
                segment_segment_distance(&q.bottom_m, &q.top_m, &o.bottom_m, &o.top_m)
                    >= q.radius_m + o.radius_m + p.min_tree_gap_m
            })
        });
        if clear_of_sensor && apart {
            let bury_m = 0.3 + 2.0 * r * slope_tan + r;
            scene.add_tree(form, pieces.clone(), false, bury_m)?;
            placed.push(pieces);
        }
    }
    Ok(())
}

/// Crowns (an ellipsoid of small leaf spheres on top of the stem) and, in cluttered
/// scenes, low leaf clusters on the trunk.
fn add_foliage(scene: &mut Scene, rng: &mut Pcg64) {
    let p = scene.params.clone();
    for i in 0..scene.trees.len() {
        let (has_crown, low) = (
            rng.random_bool(p.crown_fraction),
            rng.random_bool(p.low_foliage_fraction),
        );
        let tree = scene.trees[i].clone();
        let stem_top = tree
            .pieces
            .iter()
            .rev()
            .find(|q| q.role == PieceRole::Trunk)
            .map(|q| q.top_m)
            .unwrap_or(tree.pieces[0].top_m);
        if has_crown {
            scene.trees[i].has_crown = true;
            let semi_h = uniform(rng, 0.8, 2.0) + 3.0 * tree.radius_m;
            let semi_v = uniform(rng, 0.8, 1.6);
            let center = stem_top + Vec3::z() * (semi_v * uniform(rng, 0.2, 0.6));
            let n = (p.leaves_per_crown as f64 * uniform(rng, 0.7, 1.3)).round() as usize;
            for _ in 0..n {
                let v = in_ball(rng, false);
                let c = center + Vec3::new(v.x * semi_h, v.y * semi_h, v.z * semi_v);
                let r = p.leaf_radius_m * uniform(rng, 0.5, 1.5);
                scene.add_sphere(c, r, hit::LEAF);
            }
        }
        if low {
            let first = tree.pieces[0];
            let axis = (first.top_m - first.bottom_m).normalize();
            for _ in 0..rng.random_range(1..=3) {
                let z = uniform(rng, 1.0, 3.0);
                let a = rng.random_range(0.0..std::f64::consts::TAU);
                let out = tree.radius_m + uniform(rng, 0.1, 0.4);
                let c = first.bottom_m + axis * z + Vec3::new(a.cos(), a.sin(), 0.0) * out;
                let cluster_r = uniform(rng, 0.3, 0.5);
                for _ in 0..rng.random_range(10..=30) {
                    let leaf = c + in_ball(rng, false) * cluster_r;
                    scene.add_sphere(leaf, p.leaf_radius_m * uniform(rng, 0.5, 1.5), hit::LEAF);
                }
            }
        }
    }
}

/// Adds one shrub: spheres in a half-ellipsoid on the ground around (x, y).
fn add_shrub(scene: &mut Scene, rng: &mut Pcg64, x: f64, y: f64, semi_h: f64, height: f64) {
    let n = (scene.params.spheres_per_shrub as f64 * uniform(rng, 0.7, 1.3)).round() as usize;
    for _ in 0..n {
        let v = in_ball(rng, true);
        let (sx, sy) = (x + v.x * semi_h, y + v.y * semi_h);
        let c = Vec3::new(sx, sy, scene.ground.height_at(sx, sy) + v.z * height);
        scene.add_sphere(c, uniform(rng, 0.05, 0.15), hit::SHRUB);
    }
}

/// Shrubs, saplings (thin stems with a few leaves, tagged shrub) and half-buried stones.
fn add_understorey(scene: &mut Scene, rng: &mut Pcg64) {
    let p = scene.params.clone();
    let (r0, r1) = (p.clear_radius_m, p.max_tree_distance_m);
    for _ in 0..count_for(&p, p.shrub_density_per_100m2) {
        let (x, y) = annulus(rng, r0 + 1.2, r1 + 2.0);
        let (semi_h, height) = (uniform(rng, 0.4, 1.2), uniform(rng, 0.4, 1.6));
        add_shrub(scene, rng, x, y, semi_h, height);
    }
    for _ in 0..count_for(&p, p.sapling_density_per_100m2) {
        let (x, y) = annulus(rng, r0 + 0.3, r1);
        let base = Vec3::new(x, y, scene.ground.height_at(x, y) - 0.2);
        let top = base + lean(rng, 0.0, 10f64.to_radians()) * uniform(rng, 1.2, 3.7);
        if let Some(c) = Cylinder::from_segment(base, top, uniform(rng, 0.01, 0.03)) {
            scene.add_primitive(Shape::Cylinder(c), hit::SHRUB);
        }
        for _ in 0..rng.random_range(5..=15) {
            let leaf = top + in_ball(rng, false) * 0.3;
            scene.add_sphere(leaf, p.leaf_radius_m * uniform(rng, 0.5, 1.5), hit::SHRUB);
        }
    }
    for _ in 0..count_for(&p, p.stone_density_per_100m2) {
        let (x, y) = annulus(rng, r0, r1 + 2.0);
        let r = uniform(rng, 0.05, 0.25);
        let c = Vec3::new(x, y, scene.ground.height_at(x, y) - 0.3 * r);
        scene.add_sphere(c, r, hit::GROUND);
    }
}

/// Puts a shrub (even) or a raised leaf cluster (odd) between the sensor and some trees
/// 4–20 m away, so their trunks show up broken into parts.
fn add_occluders(scene: &mut Scene, rng: &mut Pcg64) {
    let p = scene.params.clone();
    let mut candidates: Vec<usize> = (0..scene.trees.len())
        .filter(|&i| {
            let b = scene.trees[i].pieces[0].bottom_m;
            (4.0..=20.0).contains(&b.x.hypot(b.y))
        })
        .collect();
    let sensor_z = scene.ground.height_at(0.0, 0.0) + p.sensor_height_m;
    for k in 0..p.occluders as usize {
        if candidates.is_empty() {
            break;
        }
        let i = candidates.swap_remove(rng.random_range(0..candidates.len()));
        let tree = &scene.trees[i];
        let b = tree.pieces[0].bottom_m;
        let frac = uniform(rng, 0.3, 0.7);
        let (x, y) = (b.x * frac, b.y * frac);
        if x.hypot(y) < p.clear_radius_m + 1.0 {
            continue;
        }
        if k % 2 == 0 {
            let (semi_h, height) = (uniform(rng, 0.4, 0.8), uniform(rng, 1.0, 1.8));
            add_shrub(scene, rng, x, y, semi_h, height);
        } else {
            // On the sight line to the trunk at 1.5–3 m above its foot.
            let z_trunk = b.z + uniform(rng, 1.5, 3.0);
            let c = Vec3::new(x, y, sensor_z + frac * (z_trunk - sensor_z));
            let cluster_r = uniform(rng, 0.3, 0.6);
            for _ in 0..rng.random_range(30..=60) {
                let leaf = c + in_ball(rng, false) * cluster_r;
                scene.add_sphere(leaf, p.leaf_radius_m * uniform(rng, 0.5, 1.5), hit::LEAF);
            }
        }
    }
}
