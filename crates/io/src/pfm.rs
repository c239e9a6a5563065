//! Portable Float Map (PFM) disparity maps in Middlebury's layout: header `Pf`, width and
//! height, a negative scale for little-endian data, then float32 rows **bottom-up**;
//! unknown or invalid pixels are `+∞`.

use super::atomic::{write_atomic, write_err};
use crate::{Error, Result};
use std::path::Path;

/// A single-channel float image, rows top-down in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct PfmImage {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Row-major values, first row = top of the image.
    pub data: Vec<f32>,
}

/// Encodes a `width × height` top-down row-major map as a little-endian grey PFM.
pub fn encode_pfm(width: usize, height: usize, data: &[f32]) -> Result<Vec<u8>> {
    if data.len() != width * height || width == 0 || height == 0 {
        return Err(Error::Input(format!(
            "PFM: {} values for a {width} × {height} image",
            data.len()
        )));
    }
    let mut out = format!("Pf\n{width} {height}\n-1.0\n").into_bytes();
    out.reserve(4 * data.len());
    for row in data.chunks_exact(width).rev() {
        for v in row {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    Ok(out)
}

/// Writes a map as PFM, atomically (see [`encode_pfm`]).
pub fn save_pfm(path: &Path, width: usize, height: usize, data: &[f32]) -> Result<()> {
    let bytes = encode_pfm(width, height, data)?;
    write_atomic(path, |w| w.write_all(&bytes).map_err(write_err(path)))
}

/// Decodes PFM bytes (`Pf` grey; of a `PF` colour file the first channel), either
/// endianness, into a top-down image. `path` only names the file in errors.
pub fn decode_pfm(bytes: &[u8], path: &Path) -> Result<PfmImage> {
    let bad = |m: &str| Error::format(path, format!("PFM: {m}"));
    // Three whitespace-separated tokens after the magic; one whitespace byte ends the header.
    let mut pos = 0usize;
    let mut token = || -> Option<String> {
        while pos < bytes.len() && bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        let start = pos;
        while pos < bytes.len() && !bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        (pos > start).then(|| String::from_utf8_lossy(&bytes[start..pos]).into_owned())
    };
    let channels = match token().as_deref() {
        Some("Pf") => 1,
        Some("PF") => 3,
        _ => return Err(bad("missing `Pf`/`PF` magic")),
    };
    let mut num =
        |what: &str| -> Result<String> { token().ok_or_else(|| bad(&format!("missing {what}"))) };
    let width: usize = num("width")?.parse().map_err(|_| bad("bad width"))?;
    let height: usize = num("height")?.parse().map_err(|_| bad("bad height"))?;
    let scale: f32 = num("scale")?.parse().map_err(|_| bad("bad scale"))?;
    if width == 0 || height == 0 || scale == 0.0 || !scale.is_finite() {
        return Err(bad("zero size or scale"));
    }
    let body = pos + 1;
    let need = width
        .checked_mul(height)
        .and_then(|n| n.checked_mul(4 * channels))
        .ok_or_else(|| bad("size overflows"))?;
    if bytes.len() < body + need {
        return Err(bad(&format!(
            "{} data bytes for {width} × {height} × {channels} floats",
            bytes.len().saturating_sub(body)
        )));
    }
    let little = scale < 0.0;
    let mut data = vec![0f32; width * height];
    for (i, c) in bytes[body..body + need]
        .chunks_exact(4 * channels)
        .enumerate()
    {
        let b = [c[0], c[1], c[2], c[3]];
        let v = if little {
            f32::from_le_bytes(b)
        } else {
            f32::from_be_bytes(b)
        };
        // File rows are bottom-up.
        let (fy, x) = (i / width, i % width);
        data[(height - 1 - fy) * width + x] = v;
    }
    Ok(PfmImage {
        width,
        height,
        data,
    })
}

/// Reads a PFM file (see [`decode_pfm`]).
pub fn load_pfm(path: &Path) -> Result<PfmImage> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    decode_pfm(&bytes, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_keeps_values_and_bottom_up_rows() {
        let data = vec![1.0, 2.0, 3.0, f32::INFINITY, 5.5, -6.0];
        let bytes = encode_pfm(3, 2, &data).unwrap();
        assert!(bytes.starts_with(b"Pf\n3 2\n-1.0\n"));
        // First stored row is the bottom one.
        let body = &bytes[b"Pf\n3 2\n-1.0\n".len()..];
        assert_eq!(
            f32::from_le_bytes(body[0..4].try_into().unwrap()),
            f32::INFINITY
        );
        let back = decode_pfm(&bytes, Path::new("x.pfm")).unwrap();
        assert_eq!(
            back,
            PfmImage {
                width: 3,
                height: 2,
                data
            }
        );
    }

    #[test]
    fn rejects_bad_files() {
        let p = Path::new("bad.pfm");
        assert!(decode_pfm(b"P6\n1 1\n255\n", p).is_err());
        assert!(decode_pfm(b"Pf\n2 2\n-1.0\n\0\0\0\0", p).is_err());
        assert!(decode_pfm(b"Pf\n0 2\n-1.0\n", p).is_err());
        assert!(encode_pfm(2, 2, &[0.0; 3]).is_err());
        let be = [b"Pf\n1 1\n1.0\n".as_slice(), &2.5f32.to_be_bytes()].concat();
        assert_eq!(decode_pfm(&be, p).unwrap().data, vec![2.5]);
    }
}
