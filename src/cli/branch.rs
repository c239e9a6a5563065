//! `trunkline branch`: branch model from a rectified stereo pair (the stereo fruit-tree paper).

use super::output::{self, out, outln};
use anyhow::Context;
use clap::Args;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use trunkline::branch::{
    self, BranchParams, BranchWarning, Channel, Foreground, MatchMeasure, StereoCamera,
};
use trunkline::io::middlebury::{read_calib, MiddleburyCalib};
use trunkline::io::{image as img, mesh::stage_mesh, pfm::encode_pfm};

/// Flags of `trunkline branch`.
#[derive(Args, Debug)]
pub struct BranchArgs {
    /// Left image (reference), rectified.
    #[arg(required_unless_present = "print_params")]
    pub left: Option<PathBuf>,
    /// Right image, rectified.
    #[arg(required_unless_present = "print_params")]
    pub right: Option<PathBuf>,
    /// Branch mask of the left image (non-zero = branch); default: Otsu's threshold.
    #[arg(long)]
    pub mask: Option<PathBuf>,
    #[command(flatten)]
    pub params_file: super::common::ParamsFile,
    /// Focal length, pixels.
    #[arg(long, required_unless_present_any = ["print_params", "calib"])]
    pub focal: Option<f64>,
    /// Baseline, metres.
    #[arg(long, required_unless_present_any = ["print_params", "calib"])]
    pub baseline: Option<f64>,
    /// Disparity offset `cx_right − cx_left`, pixels (Middlebury 2014 `doffs`): depth is
    /// f·B/(d + doffs) [default: 0].
    #[arg(long)]
    pub doffs: Option<f64>,
    /// A Middlebury `calib.txt`: focal length, principal point, baseline (mm), doffs and
    /// the scene's disparity range; flags given beside it override its values.
    #[arg(long, value_name = "CALIB.TXT")]
    pub calib: Option<PathBuf>,
    /// Principal point column, pixels (default: image centre).
    #[arg(long)]
    pub cx: Option<f64>,
    /// Principal point row, pixels (default: image centre).
    #[arg(long)]
    pub cy: Option<f64>,
    /// Smallest disparity searched, pixels [default: 48].
    #[arg(long)]
    pub dmin: Option<u32>,
    /// Largest disparity searched, pixels [default: 96].
    #[arg(long)]
    pub dmax: Option<u32>,
    /// Matching window side, pixels (odd) [default: 15].
    #[arg(long)]
    pub window: Option<usize>,
    /// Similarity measure [default: ncc].
    #[arg(long, value_enum)]
    pub measure: Option<MeasureArg>,
    /// Channel thresholded for the mask when no --mask is given [default: gray].
    #[arg(long, value_enum)]
    pub channel: Option<ChannelArg>,
    /// Side of Otsu's threshold that is branch, when no --mask is given [default: auto,
    /// the side covering less of the image].
    #[arg(long, value_enum)]
    pub foreground: Option<ForegroundArg>,
    /// Same as --foreground bright.
    #[arg(long, conflicts_with = "foreground")]
    pub bright: bool,
    /// Output mesh (.ply or .obj).
    #[arg(short = 'o', long = "output", required_unless_present = "print_params")]
    pub output: Option<PathBuf>,
    /// Write the disparity map (PFM, Middlebury layout, invalid = +inf).
    #[arg(long)]
    pub disparity: Option<PathBuf>,
    /// Write the skeleton branches as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Largest image accepted, pixels (width × height): the memory budget, about 50
    /// bytes per pixel at the peak.
    #[arg(long, value_name = "N", default_value_t = trunkline::io::image::DEFAULT_MAX_PIXELS)]
    pub max_image_pixels: u64,
}

/// `--measure`.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum MeasureArg {
    /// Zero-mean normalised cross-correlation (eq. 3).
    Ncc,
    /// Sum of absolute differences (eq. 1).
    Sad,
    /// Sum of squared differences (eq. 2).
    Ssd,
}

/// `--foreground`.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum ForegroundArg {
    /// The side of the threshold covering less of the image.
    Auto,
    /// Branches darker than the background.
    Dark,
    /// Branches brighter than the background.
    Bright,
}

/// `--channel`.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum ChannelArg {
    /// Red.
    Red,
    /// Green.
    Green,
    /// Blue.
    Blue,
    /// Luma.
    Gray,
}

/// `--params` (or the defaults) with `--calib`'s disparity range and the flags applied,
/// validated.
fn branch_params(a: &BranchArgs, calib: Option<&MiddleburyCalib>) -> anyhow::Result<BranchParams> {
    let mut params: BranchParams = super::common::load_toml(a.params_file.params.as_deref())?;
    let d = &mut params.disparity;
    if let Some((lo, hi)) = calib.and_then(|c| c.disparity_range_px) {
        // The scene's range, widened to whole pixels.
        d.d_min = lo.floor().max(1.0) as u32;
        d.d_max = (hi.ceil() as u32).max(d.d_min);
    }
    d.d_min = a.dmin.unwrap_or(d.d_min);
    d.d_max = a.dmax.unwrap_or(d.d_max);
    d.window = a.window.unwrap_or(d.window);
    if let Some(m) = a.measure {
        d.measure = match m {
            MeasureArg::Ncc => MatchMeasure::Ncc,
            MeasureArg::Sad => MatchMeasure::Sad,
            MeasureArg::Ssd => MatchMeasure::Ssd,
        };
    }
    if let Some(c) = a.channel {
        params.mask.channel = match c {
            ChannelArg::Red => Channel::Red,
            ChannelArg::Green => Channel::Green,
            ChannelArg::Blue => Channel::Blue,
            ChannelArg::Gray => Channel::Gray,
        };
    }
    if a.bright {
        params.mask.foreground = Foreground::Bright;
    }
    if let Some(f) = a.foreground {
        params.mask.foreground = match f {
            ForegroundArg::Auto => Foreground::Auto,
            ForegroundArg::Dark => Foreground::Dark,
            ForegroundArg::Bright => Foreground::Bright,
        };
    }
    trunkline::validate::Validate::validate(&params)?;
    Ok(params)
}

/// Runs the command.
pub fn run(a: BranchArgs) -> anyhow::Result<()> {
    let calib = a.calib.as_deref().map(read_calib).transpose()?;
    let params = branch_params(&a, calib.as_ref())?;
    if a.params_file.print_params {
        out!("{}", trunkline::validate::to_toml_string(&params)?);
        return Ok(());
    }
    let need = |p: &Option<PathBuf>, what: &str| {
        p.clone()
            .ok_or_else(|| anyhow::anyhow!("{what} is required"))
    };
    let (left_path, right_path) = (need(&a.left, "LEFT")?, need(&a.right, "RIGHT")?);
    let output_path = need(&a.output, "-o")?;
    let focal = a
        .focal
        .or(calib.map(|c| c.focal_px))
        .ok_or_else(|| anyhow::anyhow!("--focal is required"))?;
    let baseline = a
        .baseline
        .or(calib.map(|c| c.baseline_m))
        .ok_or_else(|| anyhow::anyhow!("--baseline is required"))?;
    let mut inputs = vec![left_path.as_path(), right_path.as_path()];
    inputs.extend(a.mask.as_deref());
    inputs.extend(a.calib.as_deref());
    output::check(
        &[
            ("-o", Some(&output_path)),
            ("--disparity", a.disparity.as_deref()),
            ("--json", a.json.as_deref()),
        ],
        &inputs,
    )?;
    let max_px = a.max_image_pixels;
    let left = img::load_rgb_within(&left_path, max_px)?;
    let right = img::load_rgb_within(&right_path, max_px)?;
    let mask = a
        .mask
        .as_deref()
        .map(|m| img::load_mask_within(m, max_px))
        .transpose()?;
    let mut camera = StereoCamera::centered(focal, baseline, left.width(), left.height());
    if let Some(c) = &calib {
        if let Some((w, h)) = c.size_px.filter(|&s| s != left.dimensions()) {
            output::warning!(
                "trunkline: warning: branch: {} is for {w}×{h} images, {} is {}×{}",
                a.calib.as_deref().unwrap_or(Path::new("")).display(),
                left_path.display(),
                left.width(),
                left.height()
            );
        }
        (camera.cx_px, camera.cy_px, camera.doffs_px) = (c.cx_px, c.cy_px, c.doffs_px);
    }
    camera.cx_px = a.cx.unwrap_or(camera.cx_px);
    camera.cy_px = a.cy.unwrap_or(camera.cy_px);
    camera.doffs_px = a.doffs.unwrap_or(camera.doffs_px);
    output::check_principal("--cx", camera.cx_px, left.width())?;
    output::check_principal("--cy", camera.cy_px, left.height())?;
    let pair = format!("{} / {}", left_path.display(), right_path.display());
    let rec = branch::reconstruct(&left, &right, mask.as_ref(), &camera, &params)
        .with_context(|| pair.clone())?;
    let doubts = || {
        rec.warnings
            .iter()
            .filter(|w| !matches!(w, BranchWarning::Empty))
            .map(|w| format!("; {w}"))
            .collect::<String>()
    };
    if rec.model.pieces.is_empty() {
        anyhow::bail!(
            "{pair}: no branch could be placed in 3D: no piece of the skeleton has a disparity \
             at both ends ({} mask pixels, disparity density {:.1}%){}; nothing written",
            rec.mask.count(),
            100.0 * rec.disparity.density(),
            doubts()
        );
    }
    // All outputs or none: each is staged, then they are published together.
    let mut staged = vec![stage_mesh(&output_path, &rec.model.mesh, None)?];
    if let Some(p) = &a.disparity {
        let d = &rec.disparity;
        let bytes = encode_pfm(d.width, d.height, &d.disparity_px)?;
        staged.push(output::stage(p, |w| w.write_all(&bytes))?);
    }
    if let Some(p) = &a.json {
        let text = serde_json::to_string_pretty(&report(&rec, &camera, &params))?;
        staged.push(output::stage(p, |w| w.write_all(text.as_bytes()))?);
    }
    output::publish(staged)?;
    for w in &rec.warnings {
        output::warning!("trunkline: warning: branch: {w}");
    }
    let mask_from = match rec.otsu {
        None => "given".to_string(),
        Some(o) => format!(
            "Otsu level {}, {} side",
            o.level,
            match o.foreground {
                Foreground::Bright => "bright",
                _ => "dark",
            }
        ),
    };
    let median_px = rec.model.median_branch_px().unwrap_or(0);
    let px = (rec.mask.width * rec.mask.height).max(1) as f64;
    outln!(
        "branch: mask {:.1}% of the image ({mask_from}), disparity {:.1}% dense, {} skeleton \
         branches (median {median_px} px), {} pieces, {} vertices, {} warning(s) → {}",
        100.0 * rec.mask.count() as f64 / px,
        100.0 * rec.disparity.density(),
        rec.model.branches.len(),
        rec.model.pieces.len(),
        rec.model.mesh.vertices.len(),
        rec.warnings.len(),
        output_path.display()
    );
    Ok(())
}

fn point(p: Option<trunkline::geometry::Vec3>) -> Value {
    p.map_or(Value::Null, |p| json!([p.x, p.y, p.z]))
}

/// The JSON document: skeleton branches with polyline vertices (pixels), radii and 3D
/// points, the pieces, and the counts of each stage.
fn report(
    rec: &branch::BranchReconstruction,
    camera: &StereoCamera,
    params: &BranchParams,
) -> Value {
    let branches: Vec<Value> = rec
        .model
        .branches
        .iter()
        .enumerate()
        .map(|(i, b)| {
            let vertices: Vec<Value> = b
                .vertices
                .iter()
                .map(|v| {
                    json!({
                        "u_px": v.u_px, "v_px": v.v_px, "radius_px": v.radius_px,
                        "disparity_px": v.disparity_px, "point_m": point(v.point_m), "radius_m": v.radius_m,
                    })
                })
                .collect();
            let ends = [b.vertices.first(), b.vertices.last()].map(|v| point(v.and_then(|v| v.point_m)));
            json!({ "id": i, "skeleton_px": b.skeleton_px, "vertices": vertices, "end_points_m": ends })
        })
        .collect();
    let pieces: Vec<Value> = rec
        .model
        .pieces
        .iter()
        .map(|p| {
            json!({
                "branch": p.branch, "vertex": p.vertex,
                "bottom_m": point(Some(p.bottom_m)), "r_bottom_m": p.r_bottom_m,
                "top_m": point(Some(p.top_m)), "r_top_m": p.r_top_m,
            })
        })
        .collect();
    json!({
        "image": { "width": rec.disparity.width, "height": rec.disparity.height },
        "camera": camera,
        "params": params,
        "disparity": { "density": rec.disparity.density(), "stats": rec.disparity.stats },
        "mask_px": rec.mask.count(),
        "mask_otsu": rec.otsu,
        "warnings": output::warnings_json(&rec.warnings),
        "skeleton_px": rec.skeleton.count(),
        "pruning": rec.pruning,
        "branches": branches,
        "pieces": pieces,
        "mesh": { "vertices": rec.model.mesh.vertices.len(), "faces": rec.model.mesh.faces.len() },
    })
}
