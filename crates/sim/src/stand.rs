//! Stands for relocalisation: a forest stand of a given area (the scene generator with a
//! larger radius and an inventory-like density), a regular plantation, the inventory a
//! forester would have of them (trees missing, phantom trees, position and DBH noise, a
//! UTM-like offset), and query poses anywhere inside.

use crate::geometry::Vec3;
use crate::localize_sim::{clearance_m, MIN_CLEARANCE_M};
use crate::{generate_scene_with, pose_on_ground, Result, Scene, SceneKind, SceneParams};
use crate::{GroundPlane, PieceRole, TreeForm, TreePiece};
use nalgebra::Isometry3;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use trunkline_core::localize::relocate::MapTree;

/// Trees per 100 m² of [`stand_params`]: 420 stems per hectare, a managed stand.
pub const STAND_DENSITY_PER_100M2: f64 = 4.2;

/// Scene parameters of a round stand of `area_ha` hectares (default scene of `kind`
/// otherwise, [`STAND_DENSITY_PER_100M2`] trees).
pub fn stand_params(kind: SceneKind, area_ha: f64) -> SceneParams {
    SceneParams {
        max_tree_distance_m: (area_ha * 1e4 / std::f64::consts::PI).sqrt(),
        tree_density_per_100m2: STAND_DENSITY_PER_100M2,
        ..SceneParams::for_kind(kind)
    }
}

/// A round stand of `area_ha` hectares ([`stand_params`]).
pub fn stand_scene(kind: SceneKind, area_ha: f64, seed: u64) -> Result<Scene> {
    generate_scene_with(&stand_params(kind, area_ha), seed)
}

/// A plantation: straight trunks on a square grid of `spacing_m` within a disc of
/// `radius_m`, each moved by a Gaussian `jitter_m` (σ per axis), radii 0.12 ± 0.02 m,
/// no crowns or understorey, flat ground.
pub fn plantation_scene(radius_m: f64, spacing_m: f64, jitter_m: f64, seed: u64) -> Result<Scene> {
    let mut scene = Scene::new(GroundPlane {
        slope_x: 0.0,
        slope_y: 0.0,
        height_m: 0.0,
    });
    scene.seed = seed;
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let jitter =
        Normal::new(0.0, jitter_m.max(0.0)).map_err(|e| crate::Error::Input(e.to_string()))?;
    let n = (radius_m / spacing_m).ceil() as i64;
    for i in -n..=n {
        for j in -n..=n {
            // Offset by half a step so the sensor spot at the origin is clear.
            let x = (i as f64 + 0.5) * spacing_m + jitter.sample(&mut rng);
            let y = (j as f64 + 0.5) * spacing_m + jitter.sample(&mut rng);
            if x.hypot(y) > radius_m {
                continue;
            }
            let r = rng.random_range(0.10..0.14);
            let base = Vec3::new(x, y, 0.0);
            let top = base
                + Vec3::new(
                    rng.random_range(-0.05..0.05),
                    rng.random_range(-0.05..0.05),
                    1.0,
                )
                .normalize()
                    * 10.0;
            let piece = TreePiece {
                role: PieceRole::Trunk,
                bottom_m: base,
                top_m: top,
                radius_m: r,
            };
            scene.add_tree(TreeForm::Straight, vec![piece], false, 0.5)?;
        }
    }
    Ok(scene)
}

/// How an inventory differs from the truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InventoryNoise {
    /// Share of the trees left out, 0..1.
    pub missing_fraction: f64,
    /// Phantom trees added, as a share of the trees, at random spots in the stand.
    pub phantom_fraction: f64,
    /// Position error σ per axis, metres.
    pub position_sigma_m: f64,
    /// DBH error σ, metres.
    pub dbh_sigma_m: f64,
    /// Added to every (x, y), metres (e.g. a UTM zone's false easting and northing).
    pub offset_m: [f64; 2],
    /// Whether the rows carry the ground elevation.
    pub with_z: bool,
}

impl Default for InventoryNoise {
    fn default() -> Self {
        InventoryNoise {
            missing_fraction: 0.0,
            phantom_fraction: 0.0,
            position_sigma_m: 0.0,
            dbh_sigma_m: 0.0,
            offset_m: [0.0; 2],
            with_z: false,
        }
    }
}

/// The breast-height position (1.3 m above the axis foot, along the first trunk piece)
/// and DBH of every tree of `scene`, truth frame.
pub fn tree_positions(scene: &Scene, breast_height_m: f64) -> Vec<(Vec3, f64)> {
    scene
        .trees
        .iter()
        .map(|t| {
            let q = t.pieces[0];
            let d = (q.top_m - q.bottom_m).normalize();
            let p = q.bottom_m + d * (breast_height_m / d.z.max(0.2));
            (Vec3::new(p.x, p.y, q.bottom_m.z), 2.0 * q.radius_m)
        })
        .collect()
}

/// An inventory of `scene` (tree order kept, phantoms appended) and, per row, the tree it
/// stands for (`None` for a phantom).
pub fn inventory(
    scene: &Scene,
    noise: &InventoryNoise,
    seed: u64,
) -> (Vec<MapTree>, Vec<Option<u32>>) {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let pos = Normal::new(0.0, noise.position_sigma_m.max(0.0)).expect("finite σ");
    let dbh = Normal::new(0.0, noise.dbh_sigma_m.max(0.0)).expect("finite σ");
    let [ox, oy] = noise.offset_m;
    let truth = tree_positions(scene, 1.3);
    let (mut rows, mut ids) = (Vec::new(), Vec::new());
    for (i, (p, d)) in truth.iter().enumerate() {
        if rng.random_bool(noise.missing_fraction.clamp(0.0, 1.0)) {
            continue;
        }
        rows.push(MapTree {
            x_m: p.x + pos.sample(&mut rng) + ox,
            y_m: p.y + pos.sample(&mut rng) + oy,
            z_m: noise.with_z.then_some(p.z),
            dbh_m: Some((d + dbh.sample(&mut rng)).max(0.02)),
            axis_m: None,
        });
        ids.push(Some(i as u32));
    }
    let radius = truth.iter().map(|(p, _)| p.xy().norm()).fold(0.0, f64::max);
    let phantoms = (noise.phantom_fraction.max(0.0) * truth.len() as f64).round() as usize;
    for _ in 0..phantoms {
        let r = radius * rng.random_range(0.0f64..1.0).sqrt();
        let a = rng.random_range(0.0..std::f64::consts::TAU);
        let (x, y) = (r * a.cos(), r * a.sin());
        let d = truth[rng.random_range(0..truth.len())].1;
        rows.push(MapTree {
            x_m: x + ox,
            y_m: y + oy,
            z_m: noise.with_z.then_some(scene.ground.height_at(x, y)),
            dbh_m: Some(d),
            axis_m: None,
        });
        ids.push(None);
    }
    (rows, ids)
}

/// A sensor pose inside the stand: uniform in the disc of `radius_m`, at least
/// [`MIN_CLEARANCE_M`] from any trunk, any heading, roll and pitch uniform in
/// `±max_tilt_rad`.
pub fn query_pose<R: Rng>(
    scene: &Scene,
    rng: &mut R,
    radius_m: f64,
    max_tilt_rad: f64,
) -> Isometry3<f64> {
    let (mut x, mut y) = (0.0, 0.0);
    for _ in 0..200 {
        let r = radius_m * rng.random_range(0.0f64..1.0).sqrt();
        let a = rng.random_range(0.0..std::f64::consts::TAU);
        (x, y) = (r * a.cos(), r * a.sin());
        if clearance_m(scene, x, y) >= MIN_CLEARANCE_M {
            break;
        }
    }
    let mut tilt = || {
        if max_tilt_rad > 0.0 {
            rng.random_range(-max_tilt_rad..=max_tilt_rad)
        } else {
            0.0
        }
    };
    let (roll, pitch) = (tilt(), tilt());
    let yaw = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
    pose_on_ground(scene, x, y, yaw, roll, pitch)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stand_and_inventory_have_the_asked_size_and_noise() {
        let p = stand_params(SceneKind::Normal, 1.0);
        assert!((std::f64::consts::PI * p.max_tree_distance_m.powi(2) - 1e4).abs() < 1.0);
        let s = plantation_scene(20.0, 3.0, 0.0, 1).unwrap();
        let truth = tree_positions(&s, 1.3);
        let noise = InventoryNoise {
            missing_fraction: 0.2,
            phantom_fraction: 0.05,
            position_sigma_m: 0.1,
            offset_m: [500_000.0, 5_000_000.0],
            ..InventoryNoise::default()
        };
        let (rows, ids) = inventory(&s, &noise, 3);
        let kept = ids.iter().filter(|i| i.is_some()).count();
        let frac = kept as f64 / truth.len() as f64;
        assert!((frac - 0.8).abs() < 0.08, "{frac}");
        assert_eq!(
            rows.len() - kept,
            (0.05 * truth.len() as f64).round() as usize
        );
        let err: Vec<f64> = rows
            .iter()
            .zip(&ids)
            .filter_map(|(r, i)| i.map(|i| r.x_m - 500_000.0 - truth[i as usize].0.x))
            .collect();
        let sd = (err.iter().map(|e| e * e).sum::<f64>() / err.len() as f64).sqrt();
        assert!((sd - 0.1).abs() < 0.03, "{sd}");
        let mut rng = rand_pcg::Pcg64::seed_from_u64(2);
        for _ in 0..10 {
            let q = query_pose(&s, &mut rng, 15.0, 8f64.to_radians());
            assert!(q.translation.vector.xy().norm() <= 15.0);
            assert!(clearance_m(&s, q.translation.x, q.translation.y) >= MIN_CLEARANCE_M);
        }
    }
}
