//! The chunks of an MCAP file: decompressed whole (zstd, lz4 or none) with their length
//! and CRC checked before any of their messages is used, then walked record by record.

use super::{McapScan, State};
use crate::Result;
use std::io::Read;

/// The decompressed chunk being read and the position of its next record.
pub(super) struct ChunkCursor {
    /// The decompressed records.
    pub(super) buf: Vec<u8>,
    /// Byte offset of the next record in `buf`.
    pub(super) pos: usize,
    /// The chunk's index in the file (0-based), for messages.
    pub(super) index: u64,
}

impl State {
    /// Decompresses a chunk and checks its length and CRC.
    pub(super) fn decompress_chunk(
        &self,
        header: &mcap::records::ChunkHeader,
        data: &[u8],
    ) -> std::result::Result<Vec<u8>, String> {
        let size = header.uncompressed_size;
        if size > self.opts.max_chunk_bytes {
            return Err(format!(
                "announces {size} uncompressed bytes, more than the {} accepted (the memory \
                 budget of a chunk; `extract --max-chunk-mb` raises it)",
                self.opts.max_chunk_bytes
            ));
        }
        // Grow with the output, starting from what the input can plausibly back.
        let start = (size as usize).min(data.len().saturating_mul(16).max(1 << 20));
        let mut out = Vec::with_capacity(start);
        let read = |r: &mut dyn Read, out: &mut Vec<u8>| {
            r.take(size + 1)
                .read_to_end(out)
                .map_err(|e| format!("bad {} data: {e}", header.compression))
        };
        match header.compression.as_str() {
            "" => out.extend_from_slice(data),
            "zstd" => {
                let mut d = zstd::stream::read::Decoder::new(data)
                    .map_err(|e| format!("bad zstd data: {e}"))?;
                read(&mut d, &mut out)?;
            }
            "lz4" => {
                let mut d = lz4::Decoder::new(data).map_err(|e| format!("bad lz4 data: {e}"))?;
                read(&mut d, &mut out)?;
            }
            other => return Err(format!("unsupported compression `{other}`")),
        }
        if out.len() as u64 != size {
            return Err(format!(
                "decompressed to {} bytes, header says {size}",
                out.len()
            ));
        }
        if header.uncompressed_crc != 0 {
            let crc = crc32fast::hash(&out);
            if crc != header.uncompressed_crc {
                return Err(format!(
                    "CRC mismatch (stored {:08x}, computed {crc:08x})",
                    header.uncompressed_crc
                ));
            }
        }
        Ok(out)
    }

    /// Next record inside the current chunk, `None` when it is used up.
    pub(super) fn next_in_chunk(&mut self) -> Option<Option<Result<McapScan>>> {
        let mut c = self.chunk.take()?;
        let rest = &c.buf[c.pos..];
        if rest.is_empty() {
            return Some(None);
        }
        let parsed = (rest.len() >= 9)
            .then(|| {
                let opcode = rest[0];
                let mut len = [0u8; 8];
                len.copy_from_slice(&rest[1..9]);
                let len = u64::from_le_bytes(len);
                (len <= (rest.len() - 9) as u64).then_some((opcode, len as usize))
            })
            .flatten();
        let Some((opcode, len)) = parsed else {
            self.last_chunk_bad = true;
            self.stats.chunks_skipped += 1;
            return Some(Some(Err(self.err(format!(
                "chunk {}: record at byte {} runs past the chunk's end; the rest of the chunk is skipped",
                c.index, c.pos
            )))));
        };
        let body_at = c.pos + 9;
        c.pos = body_at + len;
        // Borrow the body out of the cursor without copying the chunk.
        let buf = std::mem::take(&mut c.buf);
        let item = self.on_record(opcode, &buf[body_at..body_at + len], true);
        c.buf = buf;
        self.chunk = Some(c);
        Some(item)
    }
}
