//! LAS/LAZ scans (the `las` crate, LAZ through its `laz` feature).
//!
//! Reading: any point format; row/column from the extra-bytes dimensions `row` and
//! `column` (`ring` accepted for `row`, any integer type, names case-insensitive);
//! without them, virtual rows are built from an origin ([`crate::scan::virtual_rows`]).
//! Points are decoded in batches, so a header that promises more points than the file
//! holds costs no more memory than the file can back. [`stream_las_rows`] hands rows
//! over as they are decoded, without holding the scan (what `extract` uses).
//!
//! Writing: LAS 1.4, point format 6, scale 0.1 mm, extra bytes `row` and `column`
//! (uint32), compressed when the path ends in `.laz`; atomic (temp file + rename).

use super::extra_bytes::{ExtraBytes, ExtraField};
use super::rows::{assemble_rings, assemble_virtual, check_point, named, RowPlan};
pub use super::rows::{ReadOptions, RowProvenance};
use crate::scan::{Point, Row, RowSource, Scan, ScanBuilder};
use crate::{Error, Result};
use std::path::Path;

mod stream;
mod write;
pub(crate) use stream::{on_decoder_stack, DECODER_THREAD};
pub use stream::{on_decoder_thread, stream_las_rows, RowSink};
use stream::{RowSender, RowStream};
pub(crate) use write::zero_legacy_counts;
pub use write::{stage_las, write_las};

/// Points decoded per batch.
const BATCH: u64 = 4_096;

/// Largest batch of raw records, bytes (4096 records of 256 bytes; the usual formats
/// take 20–67 bytes plus extra bytes).
const BATCH_BYTES: u64 = 1 << 20;

/// What a LAS/LAZ header says, plus what was found while reading.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LasInfo {
    /// LAS version, e.g. "1.4".
    pub version: String,
    /// Point data record format number.
    pub point_format: u8,
    /// True for LAZ.
    pub compressed: bool,
    /// Points announced by the header.
    pub points: u64,
    /// Header bounds `[min_x, min_y, min_z, max_x, max_y, max_z]`, metres.
    pub bounds_m: [f64; 6],
    /// Names of the extra-bytes dimensions.
    pub extra_dimensions: Vec<String>,
    /// Whether the file has a row dimension (`row` or `ring`) and a `column` one.
    pub has_rows: bool,
    /// The coordinate reference system the header declares, in words (WKT name and
    /// EPSG code, or GeoTIFF keys); `None` when it declares none.
    pub crs: Option<String>,
}

/// A scan read from a LAS/LAZ file.
#[derive(Debug, Clone)]
pub struct LasScan {
    /// The scan, points relative to `scan.origin_m`.
    pub scan: Scan,
    /// The header summary.
    pub info: LasInfo,
    /// Where the rows come from (for virtual rows: how their grid was chosen and how
    /// much of the cloud it keeps).
    pub rows: RowProvenance,
}

fn las_err(path: &Path, e: las::Error) -> Error {
    match e {
        // Inside the compressed stream: the data is damaged (or cut), whatever `laz` says.
        las::Error::LasZipError(laz::LasZipError::IoError(io))
            if io.kind() == std::io::ErrorKind::UnexpectedEof =>
        {
            Error::format(
                path,
                "corrupt or truncated compressed LAZ data (the decoder ran out of data)",
            )
        }
        las::Error::LasZipError(_) => corrupt_laz(path),
        las::Error::Io(io)
            if io.kind() == std::io::ErrorKind::UnexpectedEof && is_compressed(path) =>
        {
            Error::format(
                path,
                "corrupt or truncated compressed LAZ data (the decoder ran out of data)",
            )
        }
        las::Error::Io(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => Error::format(
            path,
            "file is truncated: fewer points than the header promises",
        ),
        las::Error::Io(io) => Error::io(path, io),
        other => Error::format(path, format!("not a readable LAS/LAZ file: {other}")),
    }
}

pub(crate) fn open(path: &Path) -> Result<las::Reader> {
    super::regular::require_regular_file(path)?;
    // Open the file ourselves first so that a missing file is an I/O error, not a format one.
    let mut file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    // The guard decodes the LAZ chunk table with `laz`, which can panic as well.
    let opened = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        super::las_guard::check_raw_header(path, &mut file)?;
        las::Reader::new(std::io::BufReader::new(file)).map_err(|e| las_err(path, e))
    }));
    opened.map_err(|_| corrupt_laz(path))?
}

/// True when the header of `path` marks its points compressed (bit 7 of the point
/// format, byte 104).
fn is_compressed(path: &Path) -> bool {
    use std::io::{Read, Seek, SeekFrom};
    let mut b = [0u8; 1];
    std::fs::File::open(path)
        .and_then(|mut f| {
            f.seek(SeekFrom::Start(104))?;
            f.read_exact(&mut b)
        })
        .is_ok_and(|()| b[0] & 0x80 != 0)
}

/// Points decoded per batch for records of `record_len` bytes: [`BATCH`], fewer for
/// long records, so a batch takes at most [`BATCH_BYTES`] whatever the header says.
pub(crate) fn batch_points(record_len: usize) -> u64 {
    (BATCH_BYTES / record_len.max(1) as u64).clamp(1, BATCH)
}

/// `laz` 0.13 indexes its decoding tables with values read from the compressed stream
/// and panics on some corrupt streams; such a file cannot be checked short of decoding
/// it, so its panics are caught where the reader calls it and become this error (the
/// binary keeps them off the terminal, see `main`).
fn corrupt_laz(path: &Path) -> Error {
    Error::format(path, "corrupt compressed LAZ data (the decoder failed)")
}

/// True when `p` (file coordinates) lies within the header's bounds, with a margin of
/// 1 m or a thousandth of their size for rounding.
pub(crate) fn within_bounds(info: &LasInfo, p: [f64; 3]) -> bool {
    let b = info.bounds_m;
    (0..3).all(|k| {
        let margin = 1.0 + 1e-3 * (b[k + 3] - b[k]).abs();
        p[k] >= b[k] - margin && p[k] <= b[k + 3] + margin
    })
}

/// A decoded LAZ point far from the origin and outside the header's bounds: the
/// compressed stream is damaged (an intact one gives points within the bounds).
pub(crate) fn corrupt_point(path: &Path, index: u64) -> Error {
    Error::format(
        path,
        format!(
            "corrupt compressed LAZ data: point {index} decodes far outside the header's bounds"
        ),
    )
}

fn info_of(path: &Path, header: &las::Header, extra: &ExtraBytes) -> Result<LasInfo> {
    let v = header.version();
    let f = header.point_format();
    let b = header.bounds();
    let t = header.transforms();
    for (axis, tr) in [("x", t.x), ("y", t.y), ("z", t.z)] {
        if !(tr.scale.is_finite() && tr.scale != 0.0 && tr.offset.is_finite()) {
            return Err(Error::format(
                path,
                format!(
                    "non-finite coordinates: {axis} scale {} offset {}",
                    tr.scale, tr.offset
                ),
            ));
        }
    }
    Ok(LasInfo {
        version: format!("{}.{}", v.major, v.minor),
        point_format: f.to_u8().unwrap_or(255),
        compressed: f.is_compressed,
        points: header.number_of_points(),
        bounds_m: [b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z],
        extra_dimensions: extra.fields.iter().map(|f| f.name.clone()).collect(),
        has_rows: extra.find_row().is_some() && extra.find("column").is_some(),
        crs: super::crs::describe_crs(header),
    })
}

/// Reads only the header of a LAS/LAZ file.
pub fn read_las_info(path: &Path) -> Result<LasInfo> {
    on_decoder_stack(path, || read_las_info_here(path))
}

fn read_las_info_here(path: &Path) -> Result<LasInfo> {
    let reader = open(path)?;
    let extra = ExtraBytes::from_header(reader.header()).map_err(|m| Error::format(path, m))?;
    info_of(path, reader.header(), &extra)
}

/// Reads a LAS/LAZ file into a scan.
///
/// Errors (each naming the file): not LAS, truncated data, a header promising more
/// points than present, non-finite coordinates, a `row`/`column` extra dimension that is
/// not an integer, or no usable point for virtual rows.
pub fn read_las(path: &Path, opts: &ReadOptions) -> Result<LasScan> {
    match on_decoder_stack(path, || decode(path, opts, None))? {
        Decoded::Scan(s) => Ok(*s),
        Decoded::Streamed(_) | Decoded::NotStreamable => unreachable!("no row sink given"),
    }
}

/// What [`decode`] produced.
enum Decoded {
    /// The whole scan (no row sink).
    Scan(Box<LasScan>),
    /// Every row went to the sink.
    Streamed(LasInfo),
    /// The file cannot be streamed.
    NotStreamable,
}

fn decode(path: &Path, opts: &ReadOptions, sink: Option<&mut RowSender<'_>>) -> Result<Decoded> {
    let mut reader = open(path)?;
    let header = reader.header().clone();
    let extra = ExtraBytes::from_header(&header).map_err(|m| Error::format(path, m))?;
    let info = info_of(path, &header, &extra)?;
    let record_len = header.point_format().len() as usize;
    let extra_offset = record_len - header.point_format().extra_bytes as usize;
    let int_field = |name: &str,
                     f: Option<&super::extra_bytes::ExtraField>|
     -> Result<Option<(usize, ExtraField)>> {
        match f {
            None => Ok(None),
            Some(f) if f.kind.is_scalar() => Ok(Some((extra_offset + f.offset, f.clone()))),
            Some(f) => Err(Error::format(
                path,
                format!(
                    "extra-bytes dimension `{}` is {:?}, not a number: cannot be a {name}",
                    f.name, f.kind
                ),
            )),
        }
    };
    let plan = RowPlan::new(
        info.has_rows,
        extra.find_row().is_some(),
        opts.force_virtual,
    );
    let row_field = match plan {
        RowPlan::Virtual => None,
        _ => int_field("row", extra.find_row())?,
    };
    let col_field = match plan {
        RowPlan::Recorded => int_field("column", extra.find("column"))?,
        _ => None,
    };
    let mut stream = match sink {
        Some(_) if plan != RowPlan::Recorded => return Ok(Decoded::NotStreamable),
        Some(sink) => Some(RowStream {
            sink,
            row: Row::default(),
            started: false,
            ascending: None,
        }),
        None => None,
    };

    let file_len = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    let plausible =
        (file_len / record_len.max(1) as u64).saturating_mul(if info.compressed { 8 } else { 1 });
    let capacity = info.points.min(plausible).min(50_000_000) as usize;
    let [ox, oy, oz] = opts.origin_m;
    let mut xyz: Vec<[f64; 3]> = Vec::new();
    let mut points: Vec<Point> = Vec::new(); // ring-only files: columns come later
    let mut builder = ScanBuilder::new(); // files with row and column
    if plan == RowPlan::Virtual {
        xyz.reserve(capacity);
    }
    let mut pd = las::PointDataBuilder::new().for_header(&header).build();
    let mut read_total = 0u64;
    let batch = batch_points(record_len);
    loop {
        let n = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            reader.fill_points(batch, &mut pd)
        }))
        .map_err(|_| corrupt_laz(path))?
        .map_err(|e| las_err(path, e))?;
        if n == 0 {
            break;
        }
        let raw = pd.raw_bytes();
        let times: Vec<f64> = pd.gps_time().map(|t| t.collect()).unwrap_or_default();
        for (i, ((x, y), (z, intensity))) in pd
            .x()
            .zip(pd.y())
            .zip(pd.z().zip(pd.intensity()))
            .enumerate()
        {
            let (x, y, z) = (x - ox, y - oy, z - oz);
            let index_in_file = read_total + i as u64;
            let checked = check_point(Some(path), index_in_file, [x, y, z], opts.origin_m);
            // A compressed point far outside the header's bounds is corrupt data, not a
            // file read from the wrong origin.
            if matches!(checked, Err(Error::FarFromOrigin { .. }))
                && info.compressed
                && !within_bounds(&info, [x + ox, y + oy, z + oz])
            {
                return Err(corrupt_point(path, index_in_file));
            }
            checked?;
            if plan != RowPlan::Virtual {
                let rec = &raw[i * record_len..(i + 1) * record_len];
                let index = |field: &Option<(usize, ExtraField)>, what: &str| -> Result<u32> {
                    let Some((o, k)) = field else { return Ok(0) };
                    let pi = read_total + i as u64;
                    let v = k.read_index(&rec[*o..]).ok_or_else(|| {
                        Error::format(
                            path,
                            format!(
                                "point {pi}: {what} value {} is not an integer",
                                k.read_f64(&rec[*o..])
                            ),
                        )
                    })?;
                    u32::try_from(v).map_err(|_| {
                        Error::format(path, format!("point {pi}: {what} {v} is out of range"))
                    })
                };
                let (row, column) = (index(&row_field, "row")?, index(&col_field, "column")?);
                let mut p = Point::new(x as f32, y as f32, z as f32, row, column);
                p.set_intensity(Some(intensity as f32));
                p.set_time_s(times.get(i).copied());
                if plan == RowPlan::Rings {
                    points.push(p);
                } else if let Some(stream) = stream.as_mut() {
                    if !stream.push(p)? {
                        return Ok(Decoded::NotStreamable);
                    }
                } else {
                    builder
                        .push(p)
                        .map_err(|e| Error::format(path, e.to_string()))?;
                }
            } else {
                xyz.push([x, y, z]);
            }
        }
        read_total += n;
    }
    if read_total < info.points {
        return Err(Error::format(
            path,
            format!(
                "header promises {} points, file holds {read_total}",
                info.points
            ),
        ));
    }
    if let Some(mut stream) = stream {
        if stream.started {
            stream.emit()?;
        }
        return Ok(Decoded::Streamed(info));
    }
    let (scan, rows) = match plan {
        RowPlan::Rings => assemble_rings(points, opts).map_err(named(path))?,
        RowPlan::Recorded => {
            let mut scan = builder.finish(RowSource::Real);
            scan.origin_m = opts.origin_m;
            (scan, RowProvenance::Recorded)
        }
        // Virtual rows: points are already relative to the origin.
        RowPlan::Virtual => assemble_virtual(&xyz, opts).map_err(named(path))?,
    };
    Ok(Decoded::Scan(Box::new(LasScan { scan, info, rows })))
}
