//! `trunkline register A B`: the 6D transform between two scans from their trunks.
//!
//! Also home of [`ScanSequence`], the "sequence of scans" that `odometry` reads: LAS/LAZ
//! files in order (one scan each) and MCAP files (one scan per PointCloud2 message).

use super::common::ScanInput;
use super::extract::PipelineArgs;
use anyhow::{bail, Context, Result};
use nalgebra::{Isometry3, Translation3};
use std::io::Write;
use std::path::{Path, PathBuf};
use trunkline::io::mcap::{McapReadOptions, McapScanReader};
use trunkline::io::write_atomic;
use trunkline::localize::{landmarks_from_scan, register, Landmark, RegisterParams, Registration};
use trunkline::params::Params;
use trunkline::scan::Scan;

/// Register scan B onto scan A from their trunk landmarks, without an initial guess.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "The result maps points of B into A's frame (file coordinates). Without enough common\ntrunks the result says \"degenerate\": true and gives no confident transform.\n\nExamples:\n  trunkline register a.laz b.laz\n  trunkline register a.laz b.laz --format json -o a_from_b.json\n  trunkline register drive.mcap drive.mcap --b-index 5"
)]
pub struct RegisterArgs {
    /// Scan A (LAS/LAZ, or MCAP: message `--a-index`).
    pub a: PathBuf,
    /// Scan B (LAS/LAZ, or MCAP: message `--b-index`).
    pub b: PathBuf,
    /// Output format: `json` (the landmark record) or `table` (readable).
    #[arg(long, value_name = "FORMAT", default_value = "table")]
    pub format: String,
    /// Output file (written atomically) instead of standard output.
    #[arg(short = 'o', long, value_name = "OUT")]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub pipeline: PipelineArgs,
    /// Registration parameters (TOML; unknown keys are an error). Print defaults with
    /// `--print-register-params`.
    #[arg(long, value_name = "FILE")]
    pub register_params: Option<PathBuf>,
    /// Print the default registration parameters as TOML and exit.
    #[arg(long)]
    pub print_register_params: bool,
    /// Message index of A when A is an MCAP file (0-based).
    #[arg(long, default_value_t = 0)]
    pub a_index: usize,
    /// Message index of B when B is an MCAP file (0-based).
    #[arg(long, default_value_t = 0)]
    pub b_index: usize,
    /// MCAP topic to read (repeatable) [default: every PointCloud2 topic].
    #[arg(long = "topic", value_name = "TOPIC")]
    pub topics: Vec<String>,
    #[command(flatten)]
    pub input: ScanInput,
}

/// The JSON record of one registration.
#[derive(Debug, serde::Serialize)]
pub struct RegistrationRecord {
    /// 4 × 4 row-major, maps points of B into A's frame.
    pub a_from_b: [f64; 16],
    /// Translation, metres.
    pub translation: [f64; 3],
    /// Rotation quaternion (w, x, y, z).
    pub quaternion_wxyz: [f64; 4],
    /// Inlier correspondences.
    pub inliers: usize,
    /// Inlier pairs `[i_a, i_b]` (trunk indices of `extract` on each scan).
    pub matches: Vec<[usize; 2]>,
    /// RMS point-to-line distance over the inliers, metres.
    pub rms_m: f64,
    /// True when there was not enough structure for a confident transform.
    pub degenerate: bool,
}

impl RegistrationRecord {
    pub fn new(r: &Registration) -> Self {
        RegistrationRecord {
            a_from_b: r.matrix_row_major(),
            translation: r.translation_m(),
            quaternion_wxyz: r.quaternion_wxyz(),
            inliers: r.inliers(),
            matches: r.matches.iter().map(|m| [m.a, m.b]).collect(),
            rms_m: r.rms_m,
            degenerate: r.is_degenerate(),
        }
    }
}

/// Loads `--register-params` or the defaults.
pub fn load_register_params(path: Option<&Path>) -> Result<RegisterParams> {
    let Some(p) = path else {
        return Ok(RegisterParams::default());
    };
    let text = std::fs::read_to_string(p).with_context(|| format!("{}", p.display()))?;
    RegisterParams::from_toml_str(&text).with_context(|| format!("{}", p.display()))
}

/// True for an MCAP file (by magic, else by extension).
fn is_mcap(path: &Path) -> bool {
    super::robot::is_mcap(path)
}

/// Scans in order from LAS/LAZ files (one each) and MCAP files (one per message), with
/// a timestamp (the scan's own, else its index in seconds).
pub struct ScanSequence {
    files: std::collections::VecDeque<PathBuf>,
    mcap: Option<McapScanReader>,
    input: ScanInput,
    topics: Vec<String>,
    index: usize,
}

impl ScanSequence {
    pub fn new(files: &[PathBuf], input: &ScanInput, topics: &[String]) -> Self {
        ScanSequence {
            files: files.iter().cloned().collect(),
            mcap: None,
            input: input.clone(),
            topics: topics.to_vec(),
            index: 0,
        }
    }

    fn stamp(&mut self, scan: Scan) -> (f64, Scan) {
        let t = scan.timestamp_s.unwrap_or(self.index as f64);
        self.index += 1;
        (t, scan)
    }
}

impl Iterator for ScanSequence {
    type Item = Result<(f64, Scan)>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(reader) = &mut self.mcap {
                match reader.next() {
                    Some(Ok(m)) => return Some(Ok(self.stamp(m.cloud.scan))),
                    Some(Err(e)) => return Some(Err(e.into())),
                    None => self.mcap = None,
                }
            }
            let path = self.files.pop_front()?;
            let opts = match self.input.read_options() {
                Ok(o) => o,
                Err(e) => return Some(Err(e)),
            };
            if is_mcap(&path) {
                let mopts = McapReadOptions {
                    topics: self.topics.clone(),
                    scan: opts,
                    ..McapReadOptions::default()
                };
                match McapScanReader::open(&path, &mopts) {
                    Ok(r) => self.mcap = Some(r),
                    Err(e) => return Some(Err(e.into())),
                }
                continue;
            }
            return Some(
                trunkline::io::read_las(&path, &opts)
                    .map(|r| self.stamp(r.scan))
                    .with_context(|| format!("{}", path.display())),
            );
        }
    }
}

/// Reads scan `index` of `path` (0 for LAS/LAZ).
pub fn read_one(path: &Path, index: usize, input: &ScanInput, topics: &[String]) -> Result<Scan> {
    let mut seq = ScanSequence::new(&[path.to_path_buf()], input, topics);
    let skip = if is_mcap(path) { index } else { 0 };
    match seq.nth(skip) {
        Some(r) => Ok(r?.1),
        None => bail!("{}: has no scan {index}", path.display()),
    }
}

/// Trunk landmarks of `scan` (with ground feet) in its sensor frame.
pub fn scan_landmarks(scan: &Scan, params: &Params) -> Result<Vec<Landmark>> {
    let ex = trunkline::trunk::extract(scan, params)?;
    Ok(landmarks_from_scan(scan, &ex.trunks))
}

/// `file_from_sensor`: the scan's points are stored relative to its origin.
pub fn origin_shift(scan: &Scan) -> Isometry3<f64> {
    let [x, y, z] = scan.origin_m;
    Isometry3::from_parts(Translation3::new(x, y, z), Default::default())
}

pub fn run(args: RegisterArgs) -> Result<()> {
    if args.print_register_params {
        print!("{}", RegisterParams::default().to_toml_string()?);
        return Ok(());
    }
    if !matches!(args.format.as_str(), "json" | "table") {
        bail!("--format: expected json or table, got `{}`", args.format);
    }
    let params = args.pipeline.load()?;
    let rp = load_register_params(args.register_params.as_deref())?;
    let sa = read_one(&args.a, args.a_index, &args.input, &args.topics)?;
    let sb = read_one(&args.b, args.b_index, &args.input, &args.topics)?;
    let la = scan_landmarks(&sa, &params).with_context(|| format!("{}", args.a.display()))?;
    let lb = scan_landmarks(&sb, &params).with_context(|| format!("{}", args.b.display()))?;
    let mut reg = register(&la, &lb, &rp)?;
    reg.a_from_b = origin_shift(&sa) * reg.a_from_b * origin_shift(&sb).inverse();
    if let Some(d) = &reg.degeneracy {
        eprintln!("trunkline: {d}");
    }
    let render = |w: &mut dyn Write| -> std::io::Result<()> {
        if args.format == "json" {
            serde_json::to_writer_pretty(&mut *w, &RegistrationRecord::new(&reg))?;
            writeln!(w)
        } else {
            write_table(w, &reg, la.len(), lb.len())
        }
    };
    match &args.output {
        Some(out) => write_atomic(out, |w| render(w).map_err(|e| trunkline::Error::io(out, e)))?,
        None => render(&mut std::io::stdout().lock())?,
    }
    Ok(())
}

fn write_table(w: &mut dyn Write, r: &Registration, na: usize, nb: usize) -> std::io::Result<()> {
    match &r.degeneracy {
        Some(d) => writeln!(w, "{d}")?,
        None => writeln!(w, "a_from_b ({na} and {nb} trunks):")?,
    }
    let m = r.matrix_row_major();
    for row in m.chunks(4) {
        writeln!(
            w,
            "  {:>11.6} {:>11.6} {:>11.6} {:>11.6}",
            row[0], row[1], row[2], row[3]
        )?;
    }
    let [qw, qx, qy, qz] = r.quaternion_wxyz();
    writeln!(w, "quaternion wxyz: {qw:.9} {qx:.9} {qy:.9} {qz:.9}")?;
    let angle = r.a_from_b.rotation.angle().to_degrees();
    let t = r.translation_m();
    writeln!(
        w,
        "translation m: {:.4} {:.4} {:.4} (rotation {angle:.3}°)",
        t[0], t[1], t[2]
    )?;
    writeln!(w, "inliers: {}, rms {:.1} mm", r.inliers(), r.rms_m * 1e3)?;
    if let Some((rs, ts)) = r.std_devs() {
        writeln!(
            w,
            "σ rotation °: {:.3} {:.3} {:.3}   σ translation mm: {:.1} {:.1} {:.1}",
            rs[0].to_degrees(),
            rs[1].to_degrees(),
            rs[2].to_degrees(),
            ts[0] * 1e3,
            ts[1] * 1e3,
            ts[2] * 1e3
        )?;
    }
    let pairs: Vec<String> = r
        .matches
        .iter()
        .map(|m| format!("{}-{}", m.a, m.b))
        .collect();
    writeln!(w, "matches (a-b): {}", pairs.join(" "))
}
