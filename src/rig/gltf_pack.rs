//! A `.gltf` character (JSON with its buffers and images in other files or data URIs) packed into
//! one glTF binary, so the rest of [`super`] reads and writes one layout: every buffer becomes
//! part of the binary chunk (its views moved by where it landed) and every image with a `uri`
//! becomes a view of it.

use std::path::Path;

use serde_json::{json, Value};

use crate::error::{Error, Result};

/// The GLB bytes of the `.gltf` file at `path`.
pub fn pack(path: &Path) -> Result<Vec<u8>> {
    let text = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let mut gltf: Value = serde_json::from_slice(&text)
        .map_err(|e| Error::invalid(path, format!("bad glTF JSON: {e}")))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut bin: Vec<u8> = Vec::new();
    let align = |bin: &mut Vec<u8>| {
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
    };
    // Buffers, one after the other.
    let mut starts = Vec::new();
    for (i, b) in gltf["buffers"]
        .as_array()
        .cloned()
        .unwrap_or_default()
        .iter()
        .enumerate()
    {
        let uri = b["uri"].as_str().ok_or_else(|| {
            Error::invalid(
                path,
                format!("buffer {i} has no uri (a .gltf keeps its data outside)"),
            )
        })?;
        let bytes = load(uri, dir, path)?;
        align(&mut bin);
        starts.push(bin.len());
        bin.extend_from_slice(&bytes);
    }
    if let Some(views) = gltf["bufferViews"].as_array_mut() {
        for (k, v) in views.iter_mut().enumerate() {
            let b = v["buffer"].as_u64().unwrap_or(0) as usize;
            let start = *starts.get(b).ok_or_else(|| {
                Error::invalid(
                    path,
                    format!("bufferView {k} names buffer {b}, which is not there"),
                )
            })?;
            let offset = v["byteOffset"].as_u64().unwrap_or(0) as usize;
            v["buffer"] = json!(0);
            v["byteOffset"] = json!(start + offset);
        }
    }
    // Images given by uri become views of the binary chunk.
    let mut images = gltf["images"].as_array().cloned().unwrap_or_default();
    for (i, img) in images.iter_mut().enumerate() {
        let Some(uri) = img["uri"].as_str().map(str::to_string) else {
            continue;
        };
        let bytes = load(&uri, dir, path)?;
        let mime = match () {
            _ if bytes.starts_with(b"\x89PNG") => "image/png",
            _ if bytes.starts_with(&[0xff, 0xd8]) => "image/jpeg",
            _ => {
                return Err(Error::invalid(
                    path,
                    format!("image {i} ('{uri}') is neither PNG nor JPEG"),
                ))
            }
        };
        align(&mut bin);
        let view = gltf["bufferViews"].as_array().map_or(0, Vec::len);
        let entry = json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len()});
        match gltf["bufferViews"].as_array_mut() {
            Some(views) => views.push(entry),
            None => gltf["bufferViews"] = json!([entry]),
        }
        bin.extend_from_slice(&bytes);
        let obj = img.as_object_mut().expect("an image is an object");
        obj.remove("uri");
        obj.insert("bufferView".into(), json!(view));
        obj.insert("mimeType".into(), json!(mime));
    }
    if !images.is_empty() {
        gltf["images"] = Value::Array(images);
    }
    align(&mut bin);
    gltf["buffers"] = json!([{"byteLength": bin.len()}]);
    let text = serde_json::to_vec(&gltf).map_err(|e| Error::Clip(e.to_string()))?;
    crate::io::glb::container(text, bin)
}

/// The bytes a glTF `uri` names: a base64 data URI, or a file relative to `dir`
/// (percent-escapes decoded).
fn load(uri: &str, dir: &Path, path: &Path) -> Result<Vec<u8>> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, data) = rest.split_once(";base64,").ok_or_else(|| {
            Error::invalid(path, "a data URI that is not base64 (expected ';base64,')")
        })?;
        return base64(data).ok_or_else(|| Error::invalid(path, "a data URI with bad base64"));
    }
    let file = dir.join(percent_decode(uri));
    std::fs::read(&file).map_err(|e| Error::io(&file, e))
}

fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let hex = |c: u8| (c as char).to_digit(16);
        match (
            b[i],
            b.get(i + 1).and_then(|&c| hex(c)),
            b.get(i + 2).and_then(|&c| hex(c)),
        ) {
            (b'%', Some(h), Some(l)) => {
                out.push((h * 16 + l) as u8);
                i += 3;
            }
            (c, _, _) => {
                out.push(c);
                i += 1;
            }
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Standard base64 (`=` padding optional, whitespace ignored); `None` on a bad character.
fn base64(s: &str) -> Option<Vec<u8>> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => Some(c - b'A'),
        b'a'..=b'z' => Some(c - b'a' + 26),
        b'0'..=b'9' => Some(c - b'0' + 52),
        b'+' => Some(62),
        b'/' => Some(63),
        _ => None,
    };
    let mut out = Vec::with_capacity(s.len() * 3 / 4);
    let (mut acc, mut bits) = (0u32, 0);
    for c in s.bytes().filter(|c| !c.is_ascii_whitespace() && *c != b'=') {
        acc = (acc << 6) | u32::from(value(c)?);
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_and_percent_escapes_decode() {
        assert_eq!(base64("aGVsbG8gd29ybGQ=").unwrap(), b"hello world");
        assert_eq!(base64("AAEC/w==").unwrap(), [0, 1, 2, 255]);
        assert!(base64("a*b").is_none());
        assert_eq!(percent_decode("my%20fox.bin"), "my fox.bin");
        assert_eq!(percent_decode("100%"), "100%");
    }
}
