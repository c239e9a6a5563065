//! Flags shared by the subcommands that read scans.

use anyhow::{bail, Context, Result};
use trunkline::io::ReadOptions;
use trunkline::scan::Projection;

/// How to read scans: sensor origin and virtual-row grid.
#[derive(clap::Args, Debug, Clone)]
pub struct ScanInput {
    /// Sensor origin in the file's coordinates, metres ("X,Y,Z"); points are taken
    /// relative to it and results are reported back in file coordinates.
    #[arg(
        long,
        value_name = "X,Y,Z",
        default_value = "0,0,0",
        allow_hyphen_values = true
    )]
    pub origin: String,
    /// Row step of virtual rows for files without row/column, degrees [default: from the
    /// cloud's own spacing].
    #[arg(long, value_name = "DEG")]
    pub row_step_deg: Option<f64>,
    /// Column step of virtual rows, degrees [default: from the cloud's own spacing].
    #[arg(long, value_name = "DEG")]
    pub col_step_deg: Option<f64>,
    /// Angle convention of virtual rows: `spinning` (elevation × azimuth), `nodding` (nod
    /// angle × in-plane angle) or `auto`: the one whose range image holds the cloud best
    /// (most points one per cell, continuing into their row neighbour).
    #[arg(long, value_name = "KIND", default_value = "auto")]
    pub projection: String,
    /// Build virtual rows even when the file has row/column dimensions.
    #[arg(long)]
    pub virtual_rows: bool,
    /// LAS/LAZ clouds without row/column: always run the multi-view stem pipeline
    /// (ground, slices, stacking, DBH) for registered plots and SLAM submaps [default:
    /// decided per cloud by the occlusion test, `[stems] view` in --params].
    #[arg(long, conflicts_with = "single_view")]
    pub multiview: bool,
    /// LAS/LAZ clouds without row/column: always build virtual rows from the origin.
    #[arg(long)]
    pub single_view: bool,
}

impl ScanInput {
    pub fn read_options(&self) -> Result<ReadOptions> {
        let origin_m = parse_xyz(&self.origin).context("--origin")?;
        let projection = match self.projection.as_str() {
            "auto" => None,
            "spinning" => Some(Projection::Spinning),
            "nodding" => Some(Projection::Nodding),
            other => {
                bail!("--projection: expected `auto`, `spinning` or `nodding`, got `{other}`")
            }
        };
        let step = |v: Option<f64>, name: &str| -> Result<Option<f64>> {
            match v {
                Some(d) if !(d.is_finite() && d > 0.0 && d < 90.0) => {
                    bail!("{name}: expected an angle in (0, 90) degrees, got {d}")
                }
                other => Ok(other.map(f64::to_radians)),
            }
        };
        Ok(ReadOptions {
            origin_m,
            projection,
            row_step_rad: step(self.row_step_deg, "--row-step-deg")?,
            col_step_rad: step(self.col_step_deg, "--col-step-deg")?,
            force_virtual: self.virtual_rows,
        })
    }
}

impl ScanInput {
    /// The multi-view choice: the flags, else `[stems] view` of the parameters.
    pub fn view_mode(&self, from_params: trunkline::stems::ViewMode) -> trunkline::stems::ViewMode {
        use trunkline::stems::ViewMode;
        match (self.multiview, self.single_view) {
            (true, _) => ViewMode::Multiview,
            (_, true) => ViewMode::SingleView,
            _ => from_params,
        }
    }
}

/// Parses "X,Y,Z" into three finite numbers.
pub fn parse_xyz(s: &str) -> Result<[f64; 3]> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        bail!("expected three comma-separated numbers X,Y,Z, got `{s}`");
    }
    let mut out = [0.0; 3];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = p
            .parse::<f64>()
            .with_context(|| format!("`{p}` is not a number"))?;
        if !o.is_finite() {
            bail!("`{p}` is not finite");
        }
    }
    Ok(out)
}

/// The parameters of any module from a TOML file (unknown keys are an error, every value
/// is range-checked), or their defaults without a file. The error names the file.
pub fn load_toml<T>(path: Option<&std::path::Path>) -> Result<T>
where
    T: serde::de::DeserializeOwned + trunkline::validate::Validate + Default,
{
    let Some(p) = path else {
        return Ok(T::default());
    };
    let text = std::fs::read_to_string(p).with_context(|| format!("{}", p.display()))?;
    trunkline::validate::from_toml_str(&text).with_context(|| format!("{}", p.display()))
}

/// `--params` and `--print-params` of the camera commands.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ParamsFile {
    /// Parameters (TOML; unknown keys are an error); the flags of this command override
    /// them. Print the defaults with `--print-params`.
    #[arg(long, value_name = "FILE")]
    pub params: Option<std::path::PathBuf>,
    /// Print the parameters as TOML and exit: the defaults, or those of `--params` with
    /// the flags applied.
    #[arg(long)]
    pub print_params: bool,
}
