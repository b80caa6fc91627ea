//! NumPy `.npy` arrays: a reader for little-endian float arrays and a small `float32` writer.
//!
//! The format (NumPy's `format.py` documentation): the magic `\x93NUMPY`, a major and minor version
//! byte, the header length (`u16` little-endian in version 1, `u32` in versions 2 and 3), an ASCII
//! (v1, v2) or UTF-8 (v3) header holding a Python dict literal such as
//! `{'descr': '<f4', 'fortran_order': False, 'shape': (30, 22, 3), }`, padded with spaces and a
//! final newline, then the raw data. This reader accepts `<f4` and `<f8` in C order, any shape.

use std::path::Path;

use crate::error::{Error, Result};

const MAGIC: &[u8; 6] = b"\x93NUMPY";

/// The data types [`read_f64`] accepts, as NumPy writes them in `descr`.
pub const ACCEPTED_DTYPES: [&str; 2] = ["<f4", "<f8"];

/// Reads a `.npy` file: its shape and its values in C (row-major) order, converted to `f64`.
///
/// A 0-d array has shape `[]` and one value. Errors name the file: bad magic, unknown version,
/// unsupported dtype, Fortran order, a malformed header, or data shorter or longer than the shape.
pub fn read_f64(path: &Path) -> Result<(Vec<usize>, Vec<f64>)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    decode_f64(&bytes, path)
}

/// Decodes the bytes of a `.npy` file; `origin` names it in errors. See [`read_f64`].
pub fn decode_f64(bytes: &[u8], origin: &Path) -> Result<(Vec<usize>, Vec<f64>)> {
    let bad = |message: String| Error::invalid(origin, message);
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err(bad(
            "not a numpy .npy file (expected the magic bytes \\x93NUMPY at the start)".into(),
        ));
    }
    let (major, minor) = (bytes[6], bytes[7]);
    let (header_len, start) = match major {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        2 | 3 => return Err(bad("npy header is truncated".into())),
        _ => {
            return Err(bad(format!(
                "unsupported npy version {major}.{minor} (expected 1.0, 2.0 or 3.0)"
            )))
        }
    };
    let data_start = start + header_len;
    if bytes.len() < data_start {
        return Err(bad(format!(
            "npy header is truncated (declares {header_len} bytes, file has {})",
            bytes.len() - start
        )));
    }
    let header = std::str::from_utf8(&bytes[start..data_start])
        .map_err(|_| bad("npy header is not valid text".into()))?;
    let header = Header::parse(header).map_err(|m| bad(format!("npy header {m}")))?;
    if header.fortran_order {
        return Err(bad(
            "array is stored in fortran order (expected fortran_order: False; save it with numpy.ascontiguousarray)".into(),
        ));
    }
    let width = match header.descr.as_str() {
        "<f4" => 4,
        "<f8" => 8,
        other => {
            return Err(bad(format!(
                "unsupported dtype '{other}' (accepted: {})",
                ACCEPTED_DTYPES.map(|d| format!("'{d}'")).join(", ")
            )))
        }
    };
    let count = header
        .shape
        .iter()
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .ok_or_else(|| bad(format!("shape {:?} is too large", header.shape)))?;
    let data = &bytes[data_start..];
    let expected = count.saturating_mul(width);
    if data.len() != expected {
        let what = if data.len() < expected {
            "truncated"
        } else {
            "longer than its shape"
        };
        return Err(bad(format!(
            "data is {what}: shape {} of '{}' needs {expected} bytes, found {}",
            shape_text(&header.shape),
            header.descr,
            data.len()
        )));
    }
    let values = if width == 4 {
        data.chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f64)
            .collect()
    } else {
        data.chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("chunk of 8")))
            .collect()
    };
    Ok((header.shape, values))
}

/// The bytes of a version 1.0 `.npy` file holding `data` (`<f4`, C order) with `shape`.
///
/// Panics if `data.len()` is not the product of `shape`.
pub fn encode_f32(shape: &[usize], data: &[f32]) -> Vec<u8> {
    assert_eq!(
        shape.iter().product::<usize>(),
        data.len(),
        "npy shape {shape:?} does not match {} values",
        data.len()
    );
    let mut header = format!(
        "{{'descr': '<f4', 'fortran_order': False, 'shape': {}, }}",
        shape_text(shape)
    );
    // Pad so that magic + version + length + header is a multiple of 64, ending in a newline.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + 4 * data.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in data {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// Writes `data` (`<f4`, C order) with `shape` to `path` atomically, creating parent folders.
///
/// Errors if `data.len()` is not the product of `shape`, or on I/O failure.
pub fn write_f32(path: &Path, shape: &[usize], data: &[f32]) -> Result<()> {
    if shape.iter().product::<usize>() != data.len() {
        return Err(Error::Argument(format!(
            "{}: shape {} needs {} values, got {}",
            path.display(),
            shape_text(shape),
            shape.iter().product::<usize>(),
            data.len()
        )));
    }
    super::atomic::write_atomic(path, &encode_f32(shape, data))
}

/// A shape as Python writes a tuple: `()`, `(3,)`, `(2, 3)`.
fn shape_text(shape: &[usize]) -> String {
    match shape {
        [] => "()".into(),
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// The three keys of an npy header.
struct Header {
    descr: String,
    fortran_order: bool,
    shape: Vec<usize>,
}

impl Header {
    /// Parses the dict literal; the error completes the sentence "npy header ...".
    fn parse(text: &str) -> std::result::Result<Header, String> {
        let text = text.trim();
        let body = text
            .strip_prefix('{')
            .and_then(|t| t.strip_suffix('}'))
            .ok_or_else(|| format!("'{text}' is not a dict literal"))?;
        let descr = value_of(body, "descr")?;
        let descr = descr
            .strip_prefix('\'')
            .and_then(|d| d.strip_suffix('\''))
            .or_else(|| descr.strip_prefix('"').and_then(|d| d.strip_suffix('"')))
            .ok_or_else(|| format!("descr {descr} is not a simple dtype string"))?
            .to_string();
        let fortran_order = match value_of(body, "fortran_order")? {
            "True" => true,
            "False" => false,
            other => return Err(format!("fortran_order '{other}' is not True or False")),
        };
        let shape = value_of(body, "shape")?;
        let inner = shape
            .strip_prefix('(')
            .and_then(|s| s.strip_suffix(')'))
            .ok_or_else(|| format!("shape '{shape}' is not a tuple"))?;
        let shape = inner
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(|s| {
                s.trim_end_matches('L')
                    .parse::<usize>()
                    .map_err(|_| format!("shape entry '{s}' is not a non-negative integer"))
            })
            .collect::<std::result::Result<_, _>>()?;
        Ok(Header {
            descr,
            fortran_order,
            shape,
        })
    }
}

/// The raw value text after `'key':` in a dict body: a quoted string, a tuple or a bare word.
fn value_of<'a>(body: &'a str, key: &str) -> std::result::Result<&'a str, String> {
    let at = [format!("'{key}'"), format!("\"{key}\"")]
        .iter()
        .find_map(|k| body.find(k.as_str()).map(|i| i + k.len()))
        .ok_or_else(|| format!("has no '{key}' key"))?;
    let rest = body[at..].trim_start();
    let rest = rest
        .strip_prefix(':')
        .ok_or_else(|| format!("key '{key}' is not followed by ':'"))?
        .trim_start();
    let end = match rest.chars().next() {
        Some(q @ ('\'' | '"')) => rest[1..].find(q).map(|i| i + 2),
        Some('(') => rest.find(')').map(|i| i + 1),
        Some(_) => Some(rest.find([',', '}']).unwrap_or(rest.len())),
        None => None,
    }
    .ok_or_else(|| format!("value of '{key}' is unterminated"))?;
    Ok(rest[..end].trim())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw(header: &str, data: &[u8], major: u8) -> Vec<u8> {
        let mut out = MAGIC.to_vec();
        out.extend_from_slice(&[major, 0]);
        if major == 1 {
            out.extend_from_slice(&(header.len() as u16).to_le_bytes());
        } else {
            out.extend_from_slice(&(header.len() as u32).to_le_bytes());
        }
        out.extend_from_slice(header.as_bytes());
        out.extend_from_slice(data);
        out
    }

    fn err(bytes: &[u8]) -> String {
        decode_f64(bytes, Path::new("x.npy"))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn round_trips_f32_of_any_shape() {
        for shape in [vec![], vec![0], vec![3], vec![2, 3], vec![2, 1, 3]] {
            let n: usize = shape.iter().product();
            let data: Vec<f32> = (0..n).map(|i| i as f32 * 0.5 - 1.0).collect();
            let bytes = encode_f32(&shape, &data);
            assert_eq!((bytes.len() - 4 * n) % 64, 0);
            let (s, v) = decode_f64(&bytes, Path::new("x.npy")).unwrap();
            assert_eq!(s, shape);
            assert_eq!(v, data.iter().map(|&x| x as f64).collect::<Vec<_>>());
        }
    }

    #[test]
    fn reads_f8_and_versions_2_and_3() {
        let data: Vec<u8> = [1.5f64, -2.25]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        for major in [1, 2, 3] {
            let h = "{\"descr\": \"<f8\", \"fortran_order\": False, \"shape\": (2,)}\n";
            let (s, v) = decode_f64(&raw(h, &data, major), Path::new("x.npy")).unwrap();
            assert_eq!((s, v), (vec![2], vec![1.5, -2.25]));
        }
    }

    #[test]
    fn clear_errors() {
        assert!(err(b"PK\x03\x04 not numpy").contains("x.npy: not a numpy .npy file"));
        let h =
            |d: &str, f: &str| format!("{{'descr': '{d}', 'fortran_order': {f}, 'shape': (2,), }}");
        let e = err(&raw(&h("<i4", "False"), &[0; 8], 1));
        assert!(
            e.contains("unsupported dtype '<i4' (accepted: '<f4', '<f8')"),
            "{e}"
        );
        let e = err(&raw(&h(">f4", "False"), &[0; 8], 1));
        assert!(e.contains("'>f4'"), "{e}");
        let e = err(&raw(&h("<f4", "True"), &[0; 8], 1));
        assert!(e.contains("fortran order"), "{e}");
        let e = err(&raw(&h("<f4", "False"), &[0; 6], 1));
        assert!(
            e.contains("truncated") && e.contains("needs 8 bytes, found 6"),
            "{e}"
        );
        let e = err(&raw(&h("<f4", "False"), &[0; 8], 7));
        assert!(e.contains("unsupported npy version 7.0"), "{e}");
        let e = err(&raw("{'descr': '<f4', 'shape': (2,)}", &[0; 8], 1));
        assert!(e.contains("has no 'fortran_order' key"), "{e}");
    }
}
