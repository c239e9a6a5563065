//! Writing scans as LAS 1.4 or LAZ, with their rows and columns as extra bytes.

use crate::extra_bytes::ExtraBytes;
use crate::scan::Scan;
use crate::{Error, Result};
use std::io::{BufWriter, Seek};
use std::path::Path;

/// Writes `scan` as LAS 1.4 (LAZ when `path` ends in `.laz`), with extra bytes `row` and
/// `column`; coordinates are shifted back by `scan.origin_m`. Atomic.
pub fn write_las(path: &Path, scan: &Scan) -> Result<()> {
    stage_las(path, scan)?.publish()
}

/// [`write_las`], the file kept staged to publish with the other outputs of a command.
pub fn stage_las(path: &Path, scan: &Scan) -> Result<crate::atomic::Staged> {
    let extra = ExtraBytes::row_column_u32();
    let compress = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("laz"));
    let mut format = las::point::Format::new(6).map_err(|e| Error::Input(e.to_string()))?;
    format.extra_bytes = extra.record_len() as u16;
    format.is_compressed = compress;
    let [ox, oy, oz] = scan.origin_m;
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in scan.points() {
        for (k, v) in [p.x as f64 + ox, p.y as f64 + oy, p.z as f64 + oz]
            .into_iter()
            .enumerate()
        {
            lo[k] = lo[k].min(v);
            hi[k] = hi[k].max(v);
        }
    }
    let offset = |k: usize| {
        if lo[k].is_finite() {
            (lo[k] / 1000.0).floor() * 1000.0
        } else {
            0.0
        }
    };
    let tr = |k: usize| las::Transform {
        scale: 1e-4,
        offset: offset(k),
    };
    let mut builder = las::Builder::from((1, 4));
    builder.point_format = format;
    builder.transforms = las::Vector {
        x: tr(0),
        y: tr(1),
        z: tr(2),
    };
    builder.gps_time_type = las::GpsTimeType::Standard;
    builder.generating_software = format!("trunkline {}", env!("CARGO_PKG_VERSION"));
    builder.vlrs.push(extra.to_vlr());
    let header = builder
        .into_header()
        .map_err(|e| Error::Input(format!("LAS header: {e}")))?;

    let tmp = crate::atomic::temp_beside(path)?;
    {
        let file = tmp.as_file().try_clone().map_err(|e| Error::io(path, e))?;
        let mut w = BufWriter::new(file);
        w.rewind().map_err(|e| Error::io(path, e))?;
        let werr = |e: las::Error| Error::format(path, format!("cannot write LAS: {e}"));
        let mut writer = las::Writer::new(w, header).map_err(werr)?;
        for p in scan.points() {
            let mut extra_bytes = Vec::with_capacity(8);
            extra_bytes.extend_from_slice(&p.row.to_le_bytes());
            extra_bytes.extend_from_slice(&p.column.to_le_bytes());
            let point = las::Point {
                x: p.x as f64 + ox,
                y: p.y as f64 + oy,
                z: p.z as f64 + oz,
                intensity: p
                    .intensity()
                    .map(|v| v.clamp(0.0, 65535.0) as u16)
                    .unwrap_or(0),
                gps_time: Some(p.time_s().unwrap_or(0.0)),
                extra_bytes,
                return_number: 1,
                number_of_returns: 1,
                ..Default::default()
            };
            writer.write_point(point).map_err(werr)?;
        }
        let w = writer.into_inner().map_err(werr)?;
        let mut file = w
            .into_inner()
            .map_err(|e| Error::io(path, e.into_error()))?;
        zero_legacy_counts(&mut file).map_err(|e| Error::io(path, e))?;
    }
    Ok(crate::atomic::Staged::new(tmp, path))
}

/// LAS 1.4 (R15, header): for point formats 6–10 the legacy point count (u32 at byte 107)
/// and legacy counts by return (5 × u32 at 111) must be 0; the 64-bit counts hold them.
/// The `las` crate fills them whenever the numbers fit.
pub(crate) fn zero_legacy_counts(file: &mut std::fs::File) -> std::io::Result<()> {
    use std::io::{SeekFrom, Write};
    file.seek(SeekFrom::Start(107))?;
    file.write_all(&[0u8; 24])?;
    file.flush()
}
