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
use trunkline::io::write_atomic;
use trunkline::io::{open_scans, read_scan_at, FileScan, OpenOptions, ScanFile};
use trunkline::localize::{landmarks_from_scan, register, Landmark, RegisterParams, Registration};
use trunkline::params::Params;
use trunkline::scan::Scan;

/// Register scan B onto scan A from their trunk landmarks, without an initial guess.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "The result maps points of B into A's frame (file coordinates). Without enough common\ntrunks the result says \"degenerate\": true and gives no confident transform: it is still\nwritten, the reason is said once on stderr, and the command exits with 1.\n\nExamples:\n  trunkline register a.laz b.laz\n  trunkline register a.laz b.laz --format json -o a_from_b.json\n  trunkline register drive.mcap drive.mcap --b-index 5"
)]
pub struct RegisterArgs {
    /// Scan A (LAS/LAZ, or MCAP: message `--a-index`); `-` is standard input (A or B).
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
    /// Rotation quaternion (x, y, z, w), the order of the TUM trajectories `odometry`
    /// writes.
    pub quaternion_xyzw: [f64; 4],
    /// Standard deviations of the rotation about x, y, z, degrees (absent when the
    /// registration is degenerate).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rotation_sigma_deg: Option<[f64; 3]>,
    /// Standard deviations of the translation along x, y, z, metres (absent when the
    /// registration is degenerate).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub translation_sigma_m: Option<[f64; 3]>,
    /// Inlier correspondences.
    pub inliers: usize,
    /// Inlier pairs `[i_a, i_b]` (trunk indices of `extract` on each scan).
    pub matches: Vec<[usize; 2]>,
    /// RMS point-to-line distance over the inliers, metres.
    pub rms_m: f64,
    /// True when there was not enough structure for a confident transform.
    pub degenerate: bool,
    /// Why the result is doubtful, in words (absent when none).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

impl RegistrationRecord {
    pub fn new(r: &Registration) -> Self {
        let [qw, qx, qy, qz] = r.quaternion_wxyz();
        let sigma = r.std_devs();
        RegistrationRecord {
            a_from_b: r.matrix_row_major(),
            translation: r.translation_m(),
            quaternion_xyzw: [qx, qy, qz, qw],
            rotation_sigma_deg: sigma.map(|(rs, _)| rs.map(f64::to_degrees)),
            translation_sigma_m: sigma.map(|(_, ts)| ts),
            inliers: r.inliers(),
            matches: r.matches.iter().map(|m| [m.a, m.b]).collect(),
            rms_m: r.rms_m,
            degenerate: r.is_degenerate(),
            warnings: r.degeneracy.iter().map(|d| d.to_string()).collect(),
        }
    }
}

/// Loads `--register-params` or the defaults.
pub fn load_register_params(path: Option<&Path>) -> Result<RegisterParams> {
    super::common::load_toml(path)
}

/// Scans in order from LAS/LAZ files (one each) and MCAP files (one per message), each
/// opened by [`open_scans`], with a timestamp (the scan's own, else its index in seconds).
pub struct ScanSequence {
    files: std::collections::VecDeque<PathBuf>,
    current: Option<ScanFile>,
    input: ScanInput,
    topics: Vec<String>,
    index: usize,
    /// The one MCAP topic read so far, when no topic was chosen.
    topic_seen: Option<String>,
    last_time_s: Option<f64>,
}

impl ScanSequence {
    pub fn new(files: &[PathBuf], input: &ScanInput, topics: &[String]) -> Self {
        ScanSequence {
            files: files.iter().cloned().collect(),
            current: None,
            input: input.clone(),
            topics: topics.to_vec(),
            index: 0,
            topic_seen: None,
            last_time_s: None,
        }
    }

    /// The scan with its time, after the checks a trajectory needs: one sensor (one MCAP
    /// topic unless `--topic` chose them), and time never going backwards.
    fn stamp(&mut self, item: FileScan) -> Result<(f64, Scan)> {
        if let (Some(topic), true) = (item.topic(), self.topics.is_empty()) {
            match &self.topic_seen {
                None => self.topic_seen = Some(topic.to_string()),
                Some(first) if first != topic => bail!(
                    "the input holds PointCloud2 messages on several topics ({first}, {topic}): \
                     a trajectory follows one sensor, choose it with --topic"
                ),
                Some(_) => {}
            }
        }
        let scan = item.into_scan();
        let t = scan.timestamp_s.unwrap_or(self.index as f64);
        if let Some(last) = self.last_time_s.filter(|&last| t < last) {
            bail!(
                "scan {} has time {t:.6} s, earlier than the scan before it ({last:.6} s): a \
                 trajectory needs its scans in time order",
                self.index
            );
        }
        self.last_time_s = Some(t);
        self.index += 1;
        Ok((t, scan))
    }
}

impl Iterator for ScanSequence {
    type Item = Result<(f64, Scan)>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(file) = &mut self.current {
                match file.next() {
                    Some(Ok(s)) => return Some(self.stamp(s)),
                    Some(Err(e)) => return Some(Err(e.into())),
                    None => self.current = None,
                }
            }
            let path = self.files.pop_front()?;
            let opened = self
                .input
                .read_options()
                .and_then(|read| Ok(open_scans(&path, &OpenOptions::new(read, &self.topics))?));
            match opened {
                Ok(f) => self.current = Some(f),
                Err(e) => return Some(Err(e)),
            }
        }
    }
}

/// Reads scan `index` of `path` (0 for LAS/LAZ).
pub fn read_one(path: &Path, index: usize, input: &ScanInput, topics: &[String]) -> Result<Scan> {
    let opts = OpenOptions::new(input.read_options()?, topics);
    Ok(read_scan_at(path, index, &opts)?.into_scan())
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
        super::output::out!("{}", RegisterParams::default().to_toml_string()?);
        return Ok(());
    }
    if !matches!(args.format.as_str(), "json" | "table") {
        bail!("--format: expected json or table, got `{}`", args.format);
    }
    let params = args.pipeline.load()?;
    // `-`: standard input, copied to a temporary file kept until the end.
    let (scans, _stdin) = super::extract::stdin_inputs(&[args.a.clone(), args.b.clone()])?;
    let (path_a, path_b) = (&scans[0], &scans[1]);
    super::output::check(
        &[("-o", args.output.as_deref())],
        &[path_a.as_path(), path_b.as_path()],
    )?;
    let rp = load_register_params(args.register_params.as_deref())?;
    let sa = read_one(path_a, args.a_index, &args.input, &args.topics)?;
    let sb = read_one(path_b, args.b_index, &args.input, &args.topics)?;
    let la = scan_landmarks(&sa, &params).with_context(|| format!("{}", args.a.display()))?;
    let lb = scan_landmarks(&sb, &params).with_context(|| format!("{}", args.b.display()))?;
    let mut reg = register(&la, &lb, &rp)?;
    reg.a_from_b = origin_shift(&sa) * reg.a_from_b * origin_shift(&sb).inverse();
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
        None => super::output::to_stdout(render)?,
    }
    // A degenerate registration is written (marked so) and said once, with exit code 1.
    match &reg.degeneracy {
        Some(d) => Err(super::output::PartialFailure(format!(
            "no confident transform: {d} (the output is marked degenerate)"
        ))
        .into()),
        None => Ok(()),
    }
}

fn write_table(w: &mut dyn Write, r: &Registration, na: usize, nb: usize) -> std::io::Result<()> {
    match &r.degeneracy {
        Some(_) => writeln!(
            w,
            "a_from_b ({na} and {nb} trunks; degenerate, not confident):"
        )?,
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
