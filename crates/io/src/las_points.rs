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

fn decode(path: &Path, origin_m: [f64; 3], announced: u64) -> Result<Vec<[f64; 3]>> {
    let mut out = Vec::new();
    decode_with(path, origin_m, announced, &mut |batch, reserve| {
        if out.is_empty() {
            out.reserve_exact(reserve);
        }
        out.extend_from_slice(batch);
        Ok(())
    })?;
    Ok(out)
}

/// Receives the decoded points batch by batch, with a capacity hint (the points the
/// file can hold) on each call.
type Sink<'a> = dyn FnMut(&[[f64; 3]], usize) -> Result<()> + Send + 'a;

/// The sequential decoder: every point through `las`'s reader, in batches to `sink`;
/// returns the points decoded.
fn decode_with(
    path: &Path,
    [ox, oy, oz]: [f64; 3],
    announced: u64,
    sink: &mut Sink<'_>,
) -> Result<u64> {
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
    let reserve = announced.min(plausible).min(50_000_000) as usize;
    let mut out: Vec<[f64; 3]> = Vec::new();
    let mut decoded = 0u64;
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
        out.clear();
        for ((x, y), z) in pd.x().zip(pd.y()).zip(pd.z()) {
            let index = decoded + out.len() as u64;
            out.push(checked_point(
                path,
                index,
                [x, y, z],
                [ox, oy, oz],
                compressed,
            )?);
        }
        decoded += out.len() as u64;
        sink(&out, reserve)?;
    }
    if decoded < announced {
        return Err(Error::format(
            path,
            format!("header promises {announced} points, file holds {decoded}"),
        ));
    }
    Ok(decoded)
}

/// Point `index` of `path` (file coordinates `p`) relative to the origin, checked: finite
/// and near the origin; a compressed point far from it and outside the header's bounds
/// is corrupt data.
fn checked_point(
    path: &Path,
    index: u64,
    p: [f64; 3],
    origin_m: [f64; 3],
    compressed: bool,
) -> Result<[f64; 3]> {
    let q = [p[0] - origin_m[0], p[1] - origin_m[1], p[2] - origin_m[2]];
    let checked = super::rows::check_point(Some(path), index, q, origin_m);
    if matches!(checked, Err(Error::FarFromOrigin { .. })) && compressed {
        let info = read_las_info(path)?;
        if !super::las::within_bounds(&info, p) {
            return Err(super::las::corrupt_point(path, index));
        }
    }
    checked.map(|()| q)
}

/// The scale and offset of `path`'s coordinates per axis (x, y, z), metres: a point's
/// coordinate is `scale · n + offset` for its stored integer `n`.
///
/// Errors: not LAS, or an unreadable header.
pub fn read_las_scale_offset(path: &Path) -> Result<([f64; 3], [f64; 3])> {
    read_las_info(path)?;
    let header = std::thread::scope(|s| {
        std::thread::Builder::new()
            .name(super::las::DECODER_THREAD.into())
            .stack_size(DECODER_STACK_BYTES)
            .spawn_scoped(s, || {
                super::regular::require_regular_file(path)?;
                let mut file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
                open_header(path, &mut file)
            })
            .map_err(|e| Error::io(path, e))?
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
    })?;
    let t = header.transforms();
    Ok((
        [t.x.scale, t.y.scale, t.z.scale],
        [t.x.offset, t.y.offset, t.z.offset],
    ))
}

/// The header of `path` as `las` reads it, after the size checks; `file` is left at its
/// start.
fn open_header(path: &Path, file: &mut std::fs::File) -> Result<las::Header> {
    use std::io::Seek;
    let corrupt = || Error::format(path, "corrupt compressed LAZ data (the decoder failed)");
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        super::las_guard::check_raw_header(path, file)?;
        let header = las::Reader::new(std::io::BufReader::new(
            file.try_clone().map_err(|e| Error::io(path, e))?,
        ))
        .map_err(|e| Error::format(path, format!("not a readable LAS/LAZ file: {e}")))?
        .header()
        .clone();
        file.rewind().map_err(|e| Error::io(path, e))?;
        Ok(header)
    }))
    .map_err(|_| corrupt())?
}

/// Points per chunk of a LAZ file decoded per batch, per decoding thread.
const CHUNKS_PER_THREAD: u64 = 2;

/// A batch of decoded points, as [`stream_las_points`] hands them on.
#[derive(Debug, Clone, Copy)]
pub enum PointBatch<'a> {
    /// Metres, relative to the origin.
    Meters(&'a [[f64; 3]]),
    /// The file's integers: coordinate k of a point is `scale[k] · n + offset[k]` (the
    /// header's, [`read_las_scale_offset`]), minus the origin; checked as the points of
    /// [`Self::Meters`] are.
    Integers(&'a [[i32; 3]]),
}

/// Streams every point of `path` to `sink` as `[x, y, z]` relative to `origin_m`, metres,
/// in batches, holding one batch at a time; returns the header summary. LAZ files with a
/// chunk table decode their chunks in parallel (on as many threads as rayon's global
/// pool has: `RAYON_NUM_THREADS`), others through the sequential reader of
/// [`read_las_xyz`]. The points, their order and the checks are those of
/// [`read_las_xyz`]; `sink` runs on the decoding thread, and its error ends the read.
///
/// Errors: as [`read_las_xyz`], or the sink's.
pub fn stream_las_xyz(
    path: &Path,
    origin_m: [f64; 3],
    sink: &mut (dyn FnMut(&[[f64; 3]]) -> Result<()> + Send),
) -> Result<LasInfo> {
    stream_las_points(path, origin_m, false, &mut |batch| match batch {
        PointBatch::Meters(points) => sink(points),
        // Not asked for: never sent.
        PointBatch::Integers(_) => Ok(()),
    })
}

/// [`stream_las_xyz`], with the points of chunk-parallel LAZ files handed on as the file's
/// integers when `integers` is set (the points are the same, and cost no rounding to
/// store in the file's steps); other files send metres.
///
/// Errors: as [`stream_las_xyz`].
pub fn stream_las_points(
    path: &Path,
    origin_m: [f64; 3],
    integers: bool,
    sink: &mut (dyn FnMut(PointBatch<'_>) -> Result<()> + Send),
) -> Result<LasInfo> {
    let info = read_las_info(path)?;
    let announced = info.points;
    std::thread::scope(|s| {
        std::thread::Builder::new()
            .name(super::las::DECODER_THREAD.into())
            .stack_size(DECODER_STACK_BYTES)
            .spawn_scoped(s, || {
                if info.compressed {
                    if let Some(done) = decode_parallel(path, origin_m, announced, integers, sink)?
                    {
                        return Ok(done);
                    }
                }
                decode_with(path, origin_m, announced, &mut |b, _| {
                    sink(PointBatch::Meters(b))
                })
            })
            .map_err(|e| Error::io(path, e))?
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
    })?;
    Ok(info)
}

/// Decodes a LAZ file chunk-parallel with `laz`'s `ParLasZipDecompressor`, on a pool of
/// decoder threads with the decoder's stack; batches go to `sink` as integers when
/// `integers` is set. `Ok(None)` when the file has no chunk table (or a compressor the
/// parallel decoder does not take): the caller reads it sequentially.
fn decode_parallel(
    path: &Path,
    origin_m: [f64; 3],
    announced: u64,
    integers: bool,
    sink: &mut (dyn FnMut(PointBatch<'_>) -> Result<()> + Send),
) -> Result<Option<u64>> {
    use std::io::{Seek, SeekFrom};
    let corrupt = || Error::format(path, "corrupt compressed LAZ data (the decoder failed)");
    super::regular::require_regular_file(path)?;
    let mut file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let header = open_header(path, &mut file)?;
    let opened = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let raw = las::raw::Header::read_from(&mut file)
            .map_err(|e| Error::format(path, format!("not a readable LAS/LAZ file: {e}")))?;
        let Ok(vlr) = header.laz_vlr() else {
            return Ok(None);
        };
        file.seek(SeekFrom::Start(raw.offset_to_point_data.into()))
            .map_err(|e| Error::io(path, e))?;
        let record_len = vlr.items_size() as usize;
        let chunk = u64::from(vlr.chunk_size());
        match laz::ParLasZipDecompressor::new(std::io::BufReader::new(file), vlr) {
            Ok(d) => Ok(Some((d, record_len, chunk))),
            Err(_) => Ok(None),
        }
    }))
    .map_err(|_| corrupt())??;
    let Some((mut decompressor, record_len, chunk)) = opened else {
        return Ok(None);
    };
    if record_len < 12 {
        return Err(corrupt());
    }
    let threads = rayon::current_num_threads().max(1);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .stack_size(DECODER_STACK_BYTES)
        .thread_name(|_| super::las::DECODER_THREAD.into())
        .build()
        .map_err(|e| Error::io(path, std::io::Error::other(e)))?;
    // Whole chunks per thread per batch (variable-size chunks: 50k-point batches).
    let per_chunk = if chunk == 0 || chunk == u64::from(u32::MAX) {
        50_000
    } else {
        chunk
    };
    let batch = (per_chunk * CHUNKS_PER_THREAD * threads as u64)
        .clamp(1, (512u64 << 20) / record_len as u64);
    let t = header.transforms();
    // Batch k + 1 decodes while the sink takes batch k.
    let mut decode_next = |bytes: &mut Vec<u8>, from: u64| -> Result<()> {
        let n = (announced - from).min(batch) as usize;
        bytes.resize(n * record_len, 0);
        if n > 0 {
            decompressor.decompress_many(bytes).map_err(|_| corrupt())?;
        }
        Ok(())
    };
    let (mut bytes, mut next): (Vec<u8>, Vec<u8>) = (Vec::new(), Vec::new());
    let mut out: Vec<[f64; 3]> = Vec::new();
    let mut ints: Vec<[i32; 3]> = Vec::new();
    let mut decoded = 0u64;
    let guarded = |f: &mut (dyn FnMut() -> Result<()> + Send)| {
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| pool.install(&mut *f)))
            .map_err(|_| corrupt())?
    };
    guarded(&mut || decode_next(&mut bytes, 0))?;
    let [ox, oy, oz] = origin_m;
    while decoded < announced {
        let n = bytes.len() / record_len;
        out.clear();
        ints.clear();
        for (k, r) in bytes.chunks_exact(record_len).enumerate() {
            let int = |o: usize| i32::from_le_bytes([r[o], r[o + 1], r[o + 2], r[o + 3]]);
            let i = [int(0), int(4), int(8)];
            let p = [t.x.direct(i[0]), t.y.direct(i[1]), t.z.direct(i[2])];
            if integers {
                let q = [p[0] - ox, p[1] - oy, p[2] - oz];
                // `checked_point` names the cause of anything else.
                if !super::rows::near_origin(&q) {
                    checked_point(path, decoded + k as u64, p, origin_m, true)?;
                }
                ints.push(i);
            } else {
                out.push(checked_point(path, decoded + k as u64, p, origin_m, true)?);
            }
        }
        decoded += n as u64;
        let from = decoded;
        let batch = if integers {
            PointBatch::Integers(&ints)
        } else {
            PointBatch::Meters(&out)
        };
        guarded(&mut || {
            let (a, b) = rayon::join(|| decode_next(&mut next, from), || sink(batch));
            a.and(b)
        })?;
        std::mem::swap(&mut bytes, &mut next);
    }
    Ok(Some(decoded))
}
