//! `trunkline crown LEFT RIGHT …`: crown model from two UAV images (Xu et al. / 001).

use super::output::{self, out, outln};
use clap::{Args, ValueEnum};
use serde_json::{json, Value};
use std::path::PathBuf;
use trunkline::crown::{self, CrownParams, CrownReconstruction, PixelRect, StereoRig};
use trunkline::imaging::morphology::StructuringElement;
use trunkline::io::{image as img_io, mesh};

/// Structuring-element shape for the gradient smoothing.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum SeShape {
    /// (2r + 1) × (2r + 1) square.
    Square,
    /// Digital disk of radius r.
    Disk,
}

/// Reconstruct a tree crown from two UAV images (feature regions by watershed, RGB region
/// correlation, triangulation, L-system model).
#[derive(Args, Debug)]
#[command(allow_negative_numbers = true)]
pub struct CrownArgs {
    /// Image 1 (PNG/JPEG).
    #[arg(required_unless_present = "print_params")]
    pub left: Option<PathBuf>,
    /// Image 2, same size.
    #[arg(required_unless_present = "print_params")]
    pub right: Option<PathBuf>,
    /// Crown mask of image 1 (grey > 127 = crown).
    #[arg(long)]
    pub mask: Option<PathBuf>,
    #[command(flatten)]
    pub params_file: super::common::ParamsFile,
    /// Colour-threshold background removal when no mask is given: keep 2G − R − B ≥ T.
    #[arg(long, value_name = "T")]
    pub exg: Option<i32>,
    /// Crop both images to X,Y,W,H pixels before processing.
    #[arg(long, value_name = "X,Y,W,H", value_delimiter = ',')]
    pub crop: Option<Vec<u32>>,
    /// Focal length along u, pixels.
    #[arg(long, required_unless_present = "print_params")]
    pub fu: Option<f64>,
    /// Focal length along v, pixels.
    #[arg(long, required_unless_present = "print_params")]
    pub fv: Option<f64>,
    /// Principal point column, pixels.
    #[arg(long, required_unless_present = "print_params")]
    pub u0: Option<f64>,
    /// Principal point row, pixels.
    #[arg(long, required_unless_present = "print_params")]
    pub v0: Option<f64>,
    /// Tx of the translation t₂ of P₂ = K(I|t₂) (a left → right pair has Tx = −baseline).
    #[arg(long, required_unless_present = "print_params")]
    pub tx: Option<f64>,
    /// Ty of the translation t₂.
    #[arg(long, required_unless_present = "print_params")]
    pub ty: Option<f64>,
    /// Ratio-test threshold K in (0, 1]: reject matches with second/best > K [default: 0.91].
    #[arg(long)]
    pub ratio: Option<f64>,
    /// Smallest disparity searched along the flight direction, pixels [default: 1].
    #[arg(long)]
    pub dmin: Option<u32>,
    /// Largest disparity searched along the flight direction, pixels [default: 64].
    #[arg(long)]
    pub dmax: Option<u32>,
    /// Largest half size of the correlation window (the region's box is capped), pixels
    /// [default: 3].
    #[arg(long)]
    pub window_max: Option<u32>,
    /// Smallest half size of the correlation window, pixels [default: 2].
    #[arg(long)]
    pub window_min: Option<u32>,
    /// Switch off the left–right consistency check (not in the papers).
    #[arg(long)]
    pub no_cross_check: bool,
    /// Structuring-element radius of the opening/closing, pixels [default: 1].
    #[arg(long)]
    pub se_radius: Option<u32>,
    /// Structuring-element shape [default: square].
    #[arg(long, value_enum)]
    pub se_shape: Option<SeShape>,
    /// Deepest trunk level of the skeleton [default: 4].
    #[arg(long)]
    pub max_depth: Option<u32>,
    /// Output mesh (.ply or .obj).
    #[arg(short = 'o', long = "output", required_unless_present = "print_params")]
    pub output: Option<PathBuf>,
    /// Also write the regions, matches, En, 3D points and skeleton as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Largest image accepted, pixels (width × height): the memory budget, about 50
    /// bytes per pixel at the peak.
    #[arg(long, value_name = "N", default_value_t = trunkline::io::image::DEFAULT_MAX_PIXELS)]
    pub max_image_pixels: u64,
}

impl CrownArgs {
    /// `--params` (or the defaults) with the flags applied, validated.
    fn crown_params(&self) -> anyhow::Result<CrownParams> {
        let mut p: CrownParams = super::common::load_toml(self.params_file.params.as_deref())?;
        if let Some(c) = &self.crop {
            anyhow::ensure!(c.len() == 4, "--crop takes X,Y,W,H");
            p.input.crop = Some(PixelRect {
                x: c[0],
                y: c[1],
                width: c[2],
                height: c[3],
            });
        }
        if self.exg.is_some() {
            p.input.excess_green_min = self.exg;
        }
        let radius = self
            .se_radius
            .unwrap_or(match p.regions.structuring_element {
                StructuringElement::Square { radius } | StructuringElement::Disk { radius } => {
                    radius
                }
            });
        let shape = self
            .se_shape
            .unwrap_or(match p.regions.structuring_element {
                StructuringElement::Square { .. } => SeShape::Square,
                StructuringElement::Disk { .. } => SeShape::Disk,
            });
        p.regions.structuring_element = match shape {
            SeShape::Square => StructuringElement::Square { radius },
            SeShape::Disk => StructuringElement::Disk { radius },
        };
        let m = &mut p.matching;
        m.ratio_max = self.ratio.unwrap_or(m.ratio_max);
        m.disparity_min_px = self.dmin.unwrap_or(m.disparity_min_px);
        m.disparity_max_px = self.dmax.unwrap_or(m.disparity_max_px);
        m.window_half_max_px = self.window_max.unwrap_or(m.window_half_max_px);
        m.window_half_min_px = self.window_min.unwrap_or(m.window_half_min_px);
        if self.no_cross_check {
            m.cross_check_px = None;
        }
        p.skeleton.max_depth = self.max_depth.unwrap_or(p.skeleton.max_depth);
        p.validate()?;
        Ok(p)
    }

    /// The camera pair from the calibration flags, validated.
    fn rig(&self) -> anyhow::Result<StereoRig> {
        let need =
            |v: Option<f64>, flag: &str| v.ok_or_else(|| anyhow::anyhow!("{flag} is required"));
        let rig = StereoRig {
            fu_px: need(self.fu, "--fu")?,
            fv_px: need(self.fv, "--fv")?,
            u0_px: need(self.u0, "--u0")?,
            v0_px: need(self.v0, "--v0")?,
            tx_m: need(self.tx, "--tx")?,
            ty_m: need(self.ty, "--ty")?,
        };
        rig.validate()?;
        Ok(rig)
    }
}

fn v3(v: &trunkline::geometry::Vec3) -> Value {
    json!([v.x, v.y, v.z])
}

/// The JSON document of a reconstruction.
pub fn to_json(r: &CrownReconstruction) -> Value {
    let regions: Vec<Value> = r
        .regions
        .regions
        .iter()
        .map(|g| json!({"id": g.id, "centroid": g.centroid_px, "pixels": g.pixel_count}))
        .collect();
    let s = &r.regions.stats;
    let bins: Vec<Value> = s
        .bins
        .iter()
        .map(|b| json!({"min": b.min_px, "max": (b.max_px != u32::MAX).then_some(b.max_px), "count": b.count, "ratio": b.ratio}))
        .collect();
    let matches: Vec<Value> = r
        .accepted
        .iter()
        .map(|m| json!({"u1": m.u1, "v1": m.v1, "u2": m.u2, "v2": m.v2, "score": m.score, "ratio": m.ratio}))
        .collect();
    let points: Vec<Value> = r
        .points
        .iter()
        .zip(&r.points_tree_m)
        .map(|(p, t)| json!({"region": p.region_id, "camera": v3(&p.camera_m), "tree": v3(t)}))
        .collect();
    let limbs: Vec<Value> = r
        .skeleton
        .trunks
        .iter()
        .map(|t| json!({"id": t.id, "parent": t.parent, "depth": t.depth, "start": v3(&t.start_m), "end": v3(&t.end_m)}))
        .collect();
    let warnings = super::output::warnings_json(&r.warnings);
    json!({
        "regions": regions,
        "region_stats": {"count": s.region_count, "min_pixels": s.min_px, "max_pixels": s.max_px, "mean_pixels": s.mean_px, "bins": bins},
        "matches": matches,
        "candidates": r.candidates.candidates.len(),
        "En": r.registration_error_px,
        "points": points,
        "tree_frame": {"ground_depth": r.frame.ground_depth_m, "x": "X", "y": "-Y", "z": "ground_depth - Z"},
        "skeleton": {"height": r.skeleton.height_m, "max_depth": r.skeleton.max_depth, "limbs": limbs},
        "lsystem": r.model.lsystem,
        "warnings": warnings,
    })
}

/// A library error as one message: its `Display` already names the file and the cause,
/// so the source chain is not repeated.
fn one_line(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("{e}")
}

/// Runs the subcommand.
pub fn run(args: CrownArgs) -> anyhow::Result<()> {
    let params = args.crown_params()?;
    if args.params_file.print_params {
        out!("{}", trunkline::validate::to_toml_string(&params)?);
        return Ok(());
    }
    let rig = args.rig().map_err(one_line)?;
    let need = |p: &Option<PathBuf>, what: &str| {
        p.clone()
            .ok_or_else(|| anyhow::anyhow!("{what} is required"))
    };
    let (left_path, right_path) = (need(&args.left, "LEFT")?, need(&args.right, "RIGHT")?);
    let output_path = need(&args.output, "-o")?;
    let mut inputs = vec![left_path.as_path(), right_path.as_path()];
    inputs.extend(args.mask.as_deref());
    output::check(
        &[("-o", Some(&output_path)), ("--json", args.json.as_deref())],
        &inputs,
    )?;
    let max_px = args.max_image_pixels;
    let left = img_io::load_rgb_within(&left_path, max_px).map_err(one_line)?;
    let right = img_io::load_rgb_within(&right_path, max_px).map_err(one_line)?;
    output::check_principal("--u0", rig.u0_px, left.width())?;
    output::check_principal("--v0", rig.v0_px, left.height())?;
    let mask = args
        .mask
        .as_deref()
        .map(|m| img_io::load_mask_within(m, max_px))
        .transpose()
        .map_err(one_line)?;
    let r = crown::reconstruct(&left, &right, mask.as_ref(), &rig, &params).map_err(|e| {
        match &e {
            // Name the files: the library sees only the images.
            trunkline::Error::SizeMismatch { expected, got, .. } => {
                let second = if left.dimensions() != right.dimensions() {
                    &right_path
                } else {
                    args.mask.as_ref().unwrap_or(&right_path)
                };
                anyhow::anyhow!(
                    "{} is {}×{} pixels, {} is {}×{}: they must have one size",
                    left_path.display(),
                    expected.0,
                    expected.1,
                    second.display(),
                    got.0,
                    got.1
                )
            }
            _ => one_line(e),
        }
    })?;
    // All outputs or none: both are staged, then published together.
    let mut staged = vec![
        mesh::stage_mesh(&output_path, &r.model.mesh, Some(&r.model.colors)).map_err(one_line)?,
    ];
    if let Some(path) = &args.json {
        let doc = to_json(&r);
        staged.push(output::stage(path, |w| {
            serde_json::to_writer_pretty(&mut *w, &doc)?;
            writeln!(w)
        })?);
    }
    output::publish(staged)?;
    for w in &r.warnings {
        super::output::warning!("trunkline: warning: crown: {w}");
    }
    outln!(
        "crown: {} regions, {} candidates, {} accepted (K ≤ {}), En = {}, {} limbs (depth ≤ {}), {} vertices, {} warning(s) → {}",
        r.regions.regions.len(),
        r.candidates.candidates.len(),
        r.accepted.len(),
        params.matching.ratio_max,
        r.registration_error_px.map_or("n/a".to_string(), |e| format!("{e:.3} px")),
        r.skeleton.trunks.len(),
        r.skeleton.max_depth,
        r.model.mesh.vertices.len(),
        r.warnings.len(),
        output_path.display()
    );
    Ok(())
}
