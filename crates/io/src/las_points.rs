//! The points of a LAS/LAZ file as plain coordinates, for pipelines that need no rows
//! (the multi-view stem pipeline, [`trunkline_core::stems`]).

use super::las::{read_las_info, LasInfo};
use crate::{Error, Result};
use std::path::Path;

/// Stack of the decoding thread (see the LAS reader: corrupt LAZ streams recurse deep).
const DECODER_STACK_BYTES: usize = 512 << 20;

/// Reads every point of `path` as `[x, y, z]` relative to `origin_m`, metres, with the
/// header summary.
///
/// Errors (each naming the file): not LAS, truncated or corrupt data, a non-finite
/// coordinate, or a point farther than 10 km from the origin.
pub fn read_las_xyz(path: &Path, origin_m: [f64; 3]) -> Result<(Vec<[f64; 3]>, LasInfo)> {
    let info = read_las_info(path)?;
    let decoded = std::thread::scope(|s| {
        std::thread::Builder::new()
            .name(super::las::DECODER_THREAD.into())
            .stack_size(DECODER_STACK_BYTES)
            .spawn_scoped(s, || decode(path, origin_m, info.points))
            .map_err(|e| Error::io(path, e))?
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
    })?;
    Ok((decoded, info))
}

fn decode(path: &Path, [ox, oy, oz]: [f64; 3], announced: u64) -> Result<Vec<[f64; 3]>> {
    let corrupt = || Error::format(path, "corrupt compressed LAZ data (the decoder failed)");
    super::regular::require_regular_file(path)?;
    let mut file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut reader = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        super::las_guard::check_raw_header(path, &mut file)?;
        las::Reader::new(std::io::BufReader::new(file))
            .map_err(|e| Error::format(path, format!("not a readable LAS/LAZ file: {e}")))
    }))
    .map_err(|_| corrupt())??;
    let header = reader.header().clone();
    let file_len = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    let record_len = header.point_format().len().max(1) as u64;
    // What the file can back: one record per `record_len` bytes (a LAZ file: 8 times).
    let compressed = header.point_format().is_compressed;
    let plausible = (file_len / record_len).saturating_mul(if compressed { 8 } else { 1 });
    let mut out = Vec::with_capacity(announced.min(plausible).min(50_000_000) as usize);
    let mut pd = las::PointDataBuilder::new().for_header(&header).build();
    let batch = super::las::batch_points(record_len as usize);
    loop {
        let n = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            reader.fill_points(batch, &mut pd)
        }))
        .map_err(|_| corrupt())?
        .map_err(|e| match e {
            las::Error::LasZipError(_) => corrupt(),
            las::Error::Io(_) if compressed => corrupt(),
            e => Error::format(path, format!("cannot decode points: {e}")),
        })?;
        if n == 0 {
            break;
        }
        for ((x, y), z) in pd.x().zip(pd.y()).zip(pd.z()) {
            let q = [x - ox, y - oy, z - oz];
            let checked = super::rows::check_point(Some(path), out.len() as u64, q, [ox, oy, oz]);
            if matches!(checked, Err(Error::FarFromOrigin { .. })) && compressed {
                let info = read_las_info(path)?;
                if !super::las::within_bounds(&info, [x, y, z]) {
                    return Err(super::las::corrupt_point(path, out.len() as u64));
                }
            }
            checked?;
            out.push(q);
        }
    }
    if (out.len() as u64) < announced {
        return Err(Error::format(
            path,
            format!(
                "header promises {announced} points, file holds {}",
                out.len()
            ),
        ));
    }
    Ok(out)
}
