//! The CDR (XCDR1) reader and writer of PointCloud2 messages: every size checked against
//! the bytes present before anything is allocated.

use super::{PointCloud2, PointField};
use crate::{Error, Result};
use std::borrow::Cow;

/// Little CDR cursor; `pos` counts from after the encapsulation header.
struct CdrReader<'a> {
    buf: &'a [u8],
    pos: usize,
    big_endian: bool,
}

impl<'a> CdrReader<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8]> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.buf.len());
        let Some(end) = end else {
            return Err(Error::Input(format!(
                "message ends inside {what} (needs {n} bytes at offset {}, has {})",
                self.pos + 4,
                self.buf.len() + 4
            )));
        };
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn align(&mut self, n: usize) {
        self.pos = self.pos.div_ceil(n) * n;
    }

    fn u8(&mut self, what: &str) -> Result<u8> {
        Ok(self.take(1, what)?[0])
    }

    fn u32(&mut self, what: &str) -> Result<u32> {
        self.align(4);
        let b: [u8; 4] = self
            .take(4, what)?
            .try_into()
            .map_err(|_| Error::Input(format!("{what}: short read")))?;
        Ok(if self.big_endian {
            u32::from_be_bytes(b)
        } else {
            u32::from_le_bytes(b)
        })
    }

    fn string(&mut self, what: &str) -> Result<String> {
        let n = self.u32(what)? as usize;
        let b = self.take(n, what)?;
        let b = b.strip_suffix(&[0]).unwrap_or(b);
        Ok(String::from_utf8_lossy(b).into_owned())
    }

    fn remaining(&self) -> usize {
        self.buf.len().saturating_sub(self.pos)
    }
}

/// Decodes a CDR-encoded `sensor_msgs/msg/PointCloud2`.
///
/// Checks the wire structure only (lengths within the message); [`super::CloudLayout::new`]
/// checks that the fields, steps and data agree.
///
/// Errors ([`Error::Input`], saying what and where): an unknown encapsulation, a
/// message that ends inside a field, a sequence longer than the bytes left.
pub fn decode_pointcloud2(msg: &[u8]) -> Result<PointCloud2<'_>> {
    if msg.len() < 4 {
        return Err(Error::Input(format!(
            "message has {} bytes, too short for a CDR encapsulation header",
            msg.len()
        )));
    }
    let big_endian = match (msg[0], msg[1]) {
        (0, 0) => true,
        (0, 1) => false,
        (a, b) => {
            return Err(Error::Input(format!(
                "unsupported CDR encapsulation {a:02x} {b:02x} (expected 00 00 or 00 01, plain CDR)"
            )))
        }
    };
    let mut r = CdrReader {
        buf: &msg[4..],
        pos: 0,
        big_endian,
    };
    let stamp_sec = r.u32("header.stamp.sec")? as i32;
    let stamp_nanosec = r.u32("header.stamp.nanosec")?;
    let frame_id = r.string("header.frame_id")?;
    let height = r.u32("height")?;
    let width = r.u32("width")?;
    let n_fields = r.u32("fields")? as usize;
    // A field takes at least 4 (name length) + 1 (NUL) + 3 (align) + 4 + 1 + 3 + 4 bytes.
    if n_fields > r.remaining() / 13 {
        return Err(Error::Input(format!(
            "fields: {n_fields} announced, the message has room for at most {}",
            r.remaining() / 13
        )));
    }
    let mut fields = Vec::with_capacity(n_fields);
    for _ in 0..n_fields {
        let name = r.string("fields.name")?;
        let offset = r.u32("fields.offset")?;
        let datatype = r.u8("fields.datatype")?;
        let count = r.u32("fields.count")?;
        fields.push(PointField {
            name,
            offset,
            datatype,
            count,
        });
    }
    let is_bigendian = r.u8("is_bigendian")? != 0;
    let point_step = r.u32("point_step")?;
    let row_step = r.u32("row_step")?;
    let n_data = r.u32("data")? as usize;
    let data = r.take(n_data, "data").map_err(|_| {
        Error::Input(format!(
            "data: {n_data} bytes announced, the message has {} left",
            r.remaining()
        ))
    })?;
    // `is_dense` is informational; a message cut right after `data` is accepted.
    let is_dense = r.u8("is_dense").map(|b| b != 0).unwrap_or(false);
    Ok(PointCloud2 {
        stamp_sec,
        stamp_nanosec,
        frame_id,
        height,
        width,
        fields,
        is_bigendian,
        point_step,
        row_step,
        data: Cow::Borrowed(data),
        is_dense,
    })
}

/// Byte order of an encoded message and of its point data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Endianness {
    /// CDR encapsulation big-endian (`00 00`), else little-endian (`00 01`).
    pub cdr_big_endian: bool,
    /// Point data big-endian (`is_bigendian`).
    pub data_big_endian: bool,
}

struct CdrWriter {
    out: Vec<u8>,
    big_endian: bool,
}

impl CdrWriter {
    fn align(&mut self, n: usize) {
        while (self.out.len() - 4) % n != 0 {
            self.out.push(0);
        }
    }
    fn u32(&mut self, v: u32) {
        self.align(4);
        let b = if self.big_endian {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        };
        self.out.extend_from_slice(&b);
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.out.extend_from_slice(s.as_bytes());
        self.out.push(0);
    }
}

/// Encodes `cloud` as CDR (big-endian encapsulation when `cdr_big_endian`); the point
/// data is written as it is (its byte order is `cloud.is_bigendian`).
pub fn encode_pointcloud2(cloud: &PointCloud2<'_>, cdr_big_endian: bool) -> Vec<u8> {
    let mut w = CdrWriter {
        out: Vec::with_capacity(cloud.data.len() + 256),
        big_endian: cdr_big_endian,
    };
    w.out
        .extend_from_slice(&[0, if cdr_big_endian { 0 } else { 1 }, 0, 0]);
    w.u32(cloud.stamp_sec as u32);
    w.u32(cloud.stamp_nanosec);
    w.string(&cloud.frame_id);
    w.u32(cloud.height);
    w.u32(cloud.width);
    w.u32(cloud.fields.len() as u32);
    for f in &cloud.fields {
        w.string(&f.name);
        w.u32(f.offset);
        w.out.push(f.datatype);
        w.u32(f.count);
    }
    w.out.push(cloud.is_bigendian as u8);
    w.u32(cloud.point_step);
    w.u32(cloud.row_step);
    w.u32(cloud.data.len() as u32);
    w.out.extend_from_slice(&cloud.data);
    w.out.push(cloud.is_dense as u8);
    w.out
}
