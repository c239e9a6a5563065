//! Checks of the sizes that the `las` 0.11 and `laz` 0.13 crates trust before they read:
//! each is an allocation made as announced, so a hostile header could ask for gigabytes.
//! Everything here runs before `las` opens the file; anything else wrong is left for
//! `las` to report (FUZZING.md lists the inputs that found each).

use crate::{Error, Result};
use laz::{LazItemType, LazVlr};
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

/// Checks the sizes the `las` crate trusts when it opens a file: the extended VLR it reads
/// (a u64 length, allocated as announced) must fit in the file, and the point count times
/// the record length must not overflow; for LAZ, see [`check_laz`].
pub(crate) fn check_raw_header(path: &Path, file: &mut std::fs::File) -> Result<()> {
    let file_len = file.metadata().map_err(|e| Error::io(path, e))?.len();
    let raw = las::raw::Header::read_from(&mut *file);
    // `las` reads the VLRs from where the raw header ends (not from `header_size` when
    // that is shorter than the version's header).
    let vlr_start = file.stream_position().map_err(|e| Error::io(path, e))?;
    file.rewind().map_err(|e| Error::io(path, e))?;
    let Ok(raw) = raw else { return Ok(()) };
    // The count `las` uses: the legacy field unless it is zero.
    let points = match raw.number_of_point_records {
        0 => raw.large_file.map_or(0, |l| l.number_of_point_records),
        legacy => legacy as u64,
    };
    if points
        .checked_mul(raw.point_data_record_length as u64)
        .and_then(|n| n.checked_add(raw.offset_to_point_data as u64))
        .is_none()
    {
        return Err(Error::format(
            path,
            format!("header promises {points} points, more than any file can hold"),
        ));
    }
    check_counts(path, &raw, points, file_len)?;
    let laz = check_laz(path, file, &raw, vlr_start, points, file_len);
    file.rewind().map_err(|e| Error::io(path, e))?;
    laz?;
    let Some(evlr) = raw.evlr else { return Ok(()) };
    // EVLR header: reserved u16, user id [u8; 16], record id u16, record length u64, …
    let mut head = [0u8; 60];
    let start = evlr.start_of_first_evlr;
    let read = file
        .seek(SeekFrom::Start(start))
        .and_then(|_| file.read_exact(&mut head));
    file.rewind().map_err(|e| Error::io(path, e))?;
    if read.is_err() {
        return Ok(()); // past the end: `las` reports the truncation
    }
    let len = u64::from_le_bytes(head[20..28].try_into().expect("8 bytes"));
    let left = file_len.saturating_sub(start + 60);
    if len > left {
        return Err(Error::format(
            path,
            format!(
                "extended VLR at byte {start} announces {len} bytes, the file has {left} after it"
            ),
        ));
    }
    Ok(())
}

/// Reconciles the point counts of the header with each other and, for uncompressed
/// files, with the bytes present: the legacy 32-bit count must be 0 or the 64-bit one
/// (LAS 1.4), and the point data must hold exactly the records announced. A file that
/// disagrees would otherwise be read short (`las` takes the legacy count when it is not
/// 0) or seek past any real file (the OS answers EINVAL).
fn check_counts(path: &Path, raw: &las::raw::Header, points: u64, file_len: u64) -> Result<()> {
    let record_len = u64::from(raw.point_data_record_length);
    let offset = u64::from(raw.offset_to_point_data);
    let compressed = raw.point_data_record_format & 0x80 != 0;
    // Where the point data ends: the first extended VLR, else the end of the file.
    let data_end = match raw.evlr {
        Some(e) if e.start_of_first_evlr >= offset && e.start_of_first_evlr <= file_len => {
            e.start_of_first_evlr
        }
        _ => file_len,
    };
    let room =
        (!compressed && record_len > 0).then(|| data_end.saturating_sub(offset) / record_len);
    let room_text = room.map_or(String::new(), |r| {
        format!(" (the point data has room for {r} records)")
    });
    if let Some(large) = raw.large_file {
        let legacy = raw.number_of_point_records;
        if legacy != 0 && u64::from(legacy) != large.number_of_point_records {
            return Err(Error::format(
                path,
                format!(
                    "the header's point counts disagree: legacy 32-bit count {legacy}, 64-bit count {}{room_text}; the header is damaged",
                    large.number_of_point_records
                ),
            ));
        }
    }
    match room {
        Some(room) if points > room => Err(Error::format(
            path,
            format!(
                "file is truncated: the header promises {points} points of {record_len} bytes, the point data holds {room}"
            ),
        )),
        Some(room) if points < room => Err(Error::format(
            path,
            format!(
                "the header promises {points} points, the point data holds {room} records of {record_len} bytes: the point count is wrong"
            ),
        )),
        // LAZ: the 64-bit count times the record length is where `las` seeks (past the
        // data); no real file holds 2^50 bytes of points (1 PiB).
        None if points.saturating_mul(record_len) > 1 << 50 => Err(Error::format(
            path,
            format!(
                "header promises {points} points, more than a file of {file_len} bytes can hold"
            ),
        )),
        _ => Ok(()),
    }
}

/// Checks what the `laz` crate trusts in a LAZ file: the laszip VLR lists at least one
/// point item (`laz` panics otherwise), the chunk table announces no more chunks than
/// the file has bytes (`laz` allocates the table as announced), and every layer of a
/// layered chunk (point formats 6–10) fits in the file (`laz` reserves each as announced).
fn check_laz(
    path: &Path,
    file: &mut std::fs::File,
    raw: &las::raw::Header,
    vlr_start: u64,
    points: u64,
    file_len: u64,
) -> Result<()> {
    let mut r = std::io::BufReader::new(&mut *file);
    if r.seek(SeekFrom::Start(vlr_start)).is_err() {
        return Ok(());
    }
    let mut laszip = None;
    for _ in 0..raw.number_of_variable_length_records {
        let Ok(vlr) = las::raw::Vlr::read_from(&mut r, false) else {
            break;
        };
        if vlr.user_id.starts_with(b"laszip encoded") && vlr.record_id == 22204 {
            laszip = Some(vlr.data);
            break;
        }
    }
    let Some(data) = laszip else { return Ok(()) };
    // Fixed part of the laszip VLR: 34 bytes, the item count (u16) at 32.
    let items = data
        .get(32..34)
        .map_or(0, |b| u16::from_le_bytes([b[0], b[1]]));
    if items == 0 {
        return Err(Error::format(path, "LAZ VLR describes no point items"));
    }
    let data_start = raw.offset_to_point_data as u64;
    let mut head = [0u8; 8];
    // Where `laz` looks for the chunk table: the offset at the start of the point data,
    // or, when that is not past the start (a writer that could not seek back), the
    // last 8 bytes of the file.
    let mut offset_at = |at: SeekFrom| -> Option<u64> {
        let mut b = [0u8; 8];
        r.seek(at).and_then(|_| r.read_exact(&mut b)).ok()?;
        let v = i64::from_le_bytes(b);
        (v > data_start as i64).then_some(v as u64)
    };
    let table_start = offset_at(SeekFrom::Start(data_start))
        .or_else(|| offset_at(SeekFrom::End(-8)))
        .ok_or(());
    // Chunk table: version (u32), number of chunks (u32), entries.
    let mut chunks = None;
    if let Ok(at) = table_start {
        if r.seek(SeekFrom::Start(at))
            .and_then(|_| r.read_exact(&mut head))
            .is_ok()
        {
            let n = u32::from_le_bytes(head[4..8].try_into().expect("4 bytes"));
            // `laz` reserves 16 bytes per entry; a chunk takes more than 16 bytes.
            if n as u64 > file_len / 16 {
                return Err(Error::format(
                    path,
                    format!("LAZ chunk table announces {n} chunks, more than the file can hold"),
                ));
            }
            chunks = Some(n as u64);
        }
    }
    let Ok(vlr) = LazVlr::from_buffer(&data) else {
        return Ok(()); // `laz` reports what it cannot parse
    };
    let Some(head) = chunk_head(&vlr) else {
        return Ok(()); // point formats 0–5: no layers, nothing allocated as announced
    };
    // Where the first chunk starts and how many `laz` reads. Point-wise compression (1)
    // is one chunk right at the data start. Chunked compression (2, 3) starts after the
    // 8-byte table offset when `laz` can read the table; when it cannot, `laz` skips 8
    // more bytes from wherever the failed read left it and decodes from there, so a
    // layered file whose table `laz` cannot read is refused.
    let compressor = u16::from_le_bytes([data[0], data[1]]);
    let (mut pos, chunks) = if compressor == 1 {
        (data_start, 1)
    } else {
        let table = r
            .seek(SeekFrom::Start(data_start))
            .map_err(laz::LasZipError::from)
            .and_then(|_| laz::laszip::ChunkTable::read_from(&mut r, &vlr));
        if table.is_err() {
            return Err(Error::format(
                path,
                "LAZ chunk table missing or unreadable (the file may be truncated)",
            ));
        }
        let n = match (vlr.uses_variable_size_chunks(), chunks) {
            (true, Some(n)) => n,
            (true, None) => return Ok(()), // `laz` needs the table and reports its absence
            (false, _) => points.div_ceil(u64::from(vlr.chunk_size().max(1))),
        };
        // `laz` decodes the first chunk whatever the table says.
        (data_start + 8, n.max(u64::from(points > 0)))
    };
    // The chunks lie back to back; each holds its first point raw, a point count (u32),
    // one u32 size per layer, then the layers.
    let end = match table_start {
        Ok(at) if at > data_start && at <= file_len => at,
        _ => file_len,
    };
    let mut sizes = vec![0u8; 4 * head.layers];
    for chunk in 0..chunks {
        let sizes_at = pos + head.first_point_bytes + 4;
        if r.seek(SeekFrom::Start(sizes_at))
            .and_then(|_| r.read_exact(&mut sizes))
            .is_err()
        {
            break; // truncated: `laz` stops here too, before any layer is reserved
        }
        let announced: u64 = sizes
            .chunks_exact(4)
            .map(|b| u64::from(u32::from_le_bytes(b.try_into().expect("4 bytes"))))
            .sum();
        let layers_at = sizes_at + sizes.len() as u64;
        let left = end.saturating_sub(layers_at);
        if announced > left {
            return Err(Error::format(
                path,
                format!(
                    "LAZ chunk {chunk} at byte {pos} announces {announced} bytes of layers, \
                     the file has {left} after them"
                ),
            ));
        }
        pos = layers_at + announced;
    }
    Ok(())
}

/// What `laz` reads at the start of a layered chunk before its layers.
struct ChunkHead {
    /// Bytes of the first point, stored raw.
    first_point_bytes: u64,
    /// Number of u32 layer sizes that follow the point count.
    layers: usize,
}

/// The head of a layered chunk as `laz` 0.13 reads it (items of version 3 or 4, the
/// first item's version decides); `None` for the point-by-point formats 0–5. The sizes
/// are the decoders' own (`size_of_field`), not the VLR's item sizes, which may lie.
fn chunk_head(vlr: &LazVlr) -> Option<ChunkHead> {
    if !matches!(vlr.items().first()?.version(), 3 | 4) {
        return None;
    }
    let mut head = ChunkHead {
        first_point_bytes: 0,
        layers: 0,
    };
    for item in vlr.items() {
        let (bytes, layers) = match item.item_type() {
            LazItemType::Point14 => (30, 9),
            LazItemType::RGB14 => (6, 1),
            LazItemType::RGBNIR14 => (8, 2), // an RGB and a NIR decoder
            LazItemType::WavePacket14 => (29, 1),
            LazItemType::Byte14(n) => (u64::from(n), usize::from(n)),
            _ => return None, // `laz` rejects the mix before reading a chunk
        };
        head.first_point_bytes += bytes;
        head.layers += layers;
    }
    Some(head)
}
