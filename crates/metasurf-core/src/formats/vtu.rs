//! Reader for VTK XML unstructured grids (`.vtu`) holding particles, as splashsurf and ParaView
//! write them: point coordinates and point-data arrays, stored `ascii` or `appended` raw, with or
//! without `vtkZLibDataCompressor`.
//!
//! How it works: the XML head is scanned for the `<Points>` and `<PointData>` `DataArray` tags
//! and their attributes (type, Name, NumberOfComponents, format, offset); appended data starts
//! after the `_` that follows `<AppendedData encoding="raw">`. Each appended array is a header
//! (UInt32 or UInt64, per `header_type`) then the bytes: for uncompressed data one size; for zlib
//! data the block count, block size, last block size and each compressed size, then the blocks.
//! Base64 (`format="binary"`) is rejected with a clear error. Written by hand over a minimal tag
//! scanner because only these few tags matter; zlib goes through `flate2`.

use super::{FormatError, ParticleFrame};
use glam::DVec3;
use std::io::Read;
use std::path::Path;

/// Reads a `.vtu` file.
pub fn read_vtu(path: &Path) -> Result<ParticleFrame, FormatError> {
    let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, e))?;
    parse_vtu(&bytes, &path.display().to_string())
}

/// A `<DataArray>` tag: its attributes, where it sits, and its inline text for ascii data.
struct Array {
    at: usize,
    attrs: Vec<(String, String)>,
    inline: String,
}

impl Array {
    fn get(&self, k: &str) -> Option<&str> {
        self.attrs.iter().find(|(a, _)| a == k).map(|(_, v)| v.as_str())
    }
}

/// The attributes of a tag starting at `<`.
fn attributes(tag: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut rest = tag;
    while let Some(eq) = rest.find("=\"") {
        let key = rest[..eq].rsplit(|c: char| c.is_whitespace()).next().unwrap_or("").to_string();
        let after = &rest[eq + 2..];
        let end = after.find('"').unwrap_or(after.len());
        out.push((key, after[..end].to_string()));
        rest = &after[(end + 1).min(after.len())..];
    }
    out
}

/// Parses the bytes of a `.vtu` file; `name` is used in errors.
pub fn parse_vtu(bytes: &[u8], name: &str) -> Result<ParticleFrame, FormatError> {
    let err = |at: usize, message: String| FormatError {
        path: name.into(),
        place: format!("byte {at}"),
        message,
    };
    // The XML part ends where raw appended data begins.
    let marker = b"<AppendedData";
    let head_end = bytes.windows(marker.len()).position(|w| w == marker).unwrap_or(bytes.len());
    let head = String::from_utf8_lossy(&bytes[..head_end]).into_owned();
    let root =
        head.find("<VTKFile").ok_or_else(|| err(0, "not a VTK XML file (no <VTKFile>)".into()))?;
    let root_end = head[root..].find('>').map_or(head.len(), |e| root + e);
    let root_attrs = attributes(&head[root..root_end]);
    let root_get = |k: &str| root_attrs.iter().find(|(a, _)| a == k).map(|(_, v)| v.as_str());
    if root_get("type") != Some("UnstructuredGrid") {
        return Err(err(
            root,
            format!("VTKFile type {:?}; only UnstructuredGrid is supported", root_get("type")),
        ));
    }
    if root_get("byte_order").is_some_and(|b| b != "LittleEndian") {
        return Err(err(root, "only LittleEndian data is supported".into()));
    }
    let header64 = root_get("header_type") == Some("UInt64");
    let zlib = match root_get("compressor") {
        None => false,
        Some("vtkZLibDataCompressor") => true,
        Some(c) => return Err(err(root, format!("compressor {c} is not supported"))),
    };
    let piece = head.find("<Piece").ok_or_else(|| err(root, "no <Piece>".into()))?;
    let piece_attrs = attributes(&head[piece..piece + head[piece..].find('>').unwrap_or(0)]);
    let n: usize = piece_attrs
        .iter()
        .find(|(k, _)| k == "NumberOfPoints")
        .and_then(|(_, v)| v.parse().ok())
        .ok_or_else(|| err(piece, "<Piece> lacks NumberOfPoints".into()))?;
    if head[piece + 1..].contains("<Piece") {
        return Err(err(piece, "more than one <Piece> is not supported".into()));
    }
    // DataArrays inside <Points> and <PointData>.
    let section = |tag: &str| -> Option<(usize, usize)> {
        let s = head.find(&format!("<{tag}"))?;
        let e = head[s..].find(&format!("</{tag}>")).map_or(head.len(), |e| s + e);
        Some((s, e))
    };
    // The DataArrays of a section, or the byte of a tag that never closes.
    let arrays_in = |(s, e): (usize, usize)| -> Result<Vec<Array>, usize> {
        let mut out = Vec::new();
        let mut at = s;
        while let Some(k) = head[at..e].find("<DataArray") {
            let start = at + k;
            let Some(close) = head[start..e].find('>').map(|c| start + c) else {
                return Err(start);
            };
            let attrs = attributes(&head[start..close]);
            let self_closing = head[..close].ends_with('/');
            let (inline, next) = if self_closing {
                (String::new(), close + 1)
            } else {
                let end = head[close..e].find("</DataArray>").map_or(e, |c| close + c);
                (head[close + 1..end.max(close + 1)].to_string(), end)
            };
            out.push(Array { at: start, attrs, inline });
            at = next;
        }
        Ok(out)
    };
    let unclosed = |at: usize| err(at, "a <DataArray tag has no closing '>'".into());
    let points =
        section("Points").map(arrays_in).transpose().map_err(unclosed)?.unwrap_or_default();
    let point_data =
        section("PointData").map(arrays_in).transpose().map_err(unclosed)?.unwrap_or_default();
    if head_end < bytes.len() {
        let tag = &bytes[head_end..bytes.len().min(head_end + 200)];
        let tag = String::from_utf8_lossy(
            &tag[..tag.iter().position(|&b| b == b'>').unwrap_or(tag.len())],
        );
        if let Some((_, e)) = attributes(&tag).into_iter().find(|(k, _)| k == "encoding") {
            if e != "raw" {
                return Err(err(
                    head_end,
                    format!("<AppendedData encoding=\"{e}\"> is not supported, only raw (e.g. VTK's SetEncodeAppendedData(false), or ParaView's 'Encode Appended Data' off)"),
                ));
            }
        }
    }
    let data_start = if head_end < bytes.len() {
        let u = bytes[head_end..]
            .iter()
            .position(|&b| b == b'_')
            .ok_or_else(|| err(head_end, "no '_' starts the appended data".into()))?;
        Some(head_end + u + 1)
    } else {
        None
    };
    let read_array = |a: &Array| -> Result<(usize, Vec<f64>), FormatError> {
        let comps: usize = a.get("NumberOfComponents").and_then(|c| c.parse().ok()).unwrap_or(1);
        let ty = a.get("type").unwrap_or("");
        let size = match ty {
            "Float32" | "Int32" | "UInt32" => 4,
            "Float64" | "Int64" | "UInt64" => 8,
            "Int16" | "UInt16" => 2,
            "Int8" | "UInt8" => 1,
            _ => return Err(err(a.at, format!("DataArray type '{ty}' is not supported"))),
        };
        let count = n
            .checked_mul(comps)
            .filter(|c| c.checked_mul(size).is_some())
            .ok_or_else(|| err(a.at, format!("{n} points × {comps} components overflow")))?;
        let values: Vec<f64> = match a.get("format") {
            Some("ascii") => {
                let v: Vec<f64> = a
                    .inline
                    .split_whitespace()
                    .map(|t| t.parse::<f64>())
                    .collect::<Result<_, _>>()
                    .map_err(|e| err(a.at, format!("ascii DataArray: {e}")))?;
                v
            }
            Some("appended") => {
                let base = data_start
                    .ok_or_else(|| err(a.at, "appended DataArray but no <AppendedData>".into()))?;
                let off: usize = a
                    .get("offset")
                    .and_then(|o| o.parse().ok())
                    .ok_or_else(|| err(a.at, "appended DataArray without offset".into()))?;
                let mut at = base.saturating_add(off);
                let hsize = if header64 { 8 } else { 4 };
                let word = |at: &mut usize| -> Result<usize, FormatError> {
                    let s = bytes
                        .get(*at..at.saturating_add(hsize))
                        .ok_or_else(|| err(*at, "appended header runs past the end".into()))?;
                    *at += hsize;
                    let mut b = [0u8; 8];
                    b[..hsize].copy_from_slice(s);
                    Ok(u64::from_le_bytes(b) as usize)
                };
                let raw = if zlib {
                    let blocks = word(&mut at)?;
                    let _block = word(&mut at)?;
                    let _last = word(&mut at)?;
                    let sizes: Vec<usize> =
                        (0..blocks).map(|_| word(&mut at)).collect::<Result<_, _>>()?;
                    // Inflated no further than the values need (a bomb stops there).
                    let want = count * size;
                    let mut out = Vec::new();
                    for s in sizes {
                        let chunk = bytes.get(at..at.saturating_add(s)).ok_or_else(|| {
                            err(at, format!("compressed block of {s} bytes runs past the end"))
                        })?;
                        let room = (want + 1 - out.len().min(want)) as u64;
                        flate2::read::ZlibDecoder::new(chunk)
                            .take(room)
                            .read_to_end(&mut out)
                            .map_err(|e| err(at, format!("zlib: {e}")))?;
                        if out.len() > want {
                            return Err(err(
                                at,
                                format!("compressed data inflate past the {want} bytes declared"),
                            ));
                        }
                        at += s;
                    }
                    out
                } else {
                    let len = word(&mut at)?;
                    bytes
                        .get(at..at.saturating_add(len))
                        .ok_or_else(|| err(at, format!("{len} bytes of data run past the end")))?
                        .to_vec()
                };
                if raw.len() != count * size {
                    return Err(err(
                        a.at,
                        format!(
                            "DataArray '{}' holds {} bytes, {count} {ty} values need {}",
                            a.get("Name").unwrap_or("?"),
                            raw.len(),
                            count * size
                        ),
                    ));
                }
                raw.chunks_exact(size)
                    .map(|c| {
                        let mut b = [0u8; 8];
                        b[..size].copy_from_slice(c);
                        match ty {
                            "Float32" => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
                            "Float64" => f64::from_le_bytes(b),
                            "Int32" => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
                            "UInt32" => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
                            "Int64" => i64::from_le_bytes(b) as f64,
                            "UInt64" => u64::from_le_bytes(b) as f64,
                            "Int16" => i16::from_le_bytes([b[0], b[1]]) as f64,
                            "UInt16" => u16::from_le_bytes([b[0], b[1]]) as f64,
                            "Int8" => b[0] as i8 as f64,
                            _ => b[0] as f64,
                        }
                    })
                    .collect()
            }
            other => {
                return Err(err(
                    a.at,
                    format!(
                        "DataArray format {other:?} is not supported (ascii or appended raw only)"
                    ),
                ))
            }
        };
        if values.len() != count {
            return Err(err(
                a.at,
                format!("DataArray has {} values, {count} expected", values.len()),
            ));
        }
        Ok((comps, values))
    };
    let coords = points.first().ok_or_else(|| err(piece, "no <Points> DataArray".into()))?;
    let (c, v) = read_array(coords)?;
    if c != 3 {
        return Err(err(coords.at, format!("Points have {c} components, 3 expected")));
    }
    let positions: Vec<DVec3> = v.chunks_exact(3).map(|a| DVec3::new(a[0], a[1], a[2])).collect();
    super::check_positions(&positions, name)?;
    let mut frame = ParticleFrame { positions, ..ParticleFrame::default() };
    for a in &point_data {
        let name = a.get("Name").unwrap_or("unnamed").to_string();
        let arr = read_array(a)?;
        // splashsurf calls the particle id "index"; keep it under `id` as well.
        if name == "index" && arr.0 == 1 && !frame.attributes.contains_key("id") {
            frame.attributes.insert("id".into(), arr.clone());
        }
        frame.attributes.insert(name, arr);
    }
    Ok(frame)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ascii_vtu() {
        let src = r#"<?xml version="1.0"?><VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian">
<UnstructuredGrid><Piece NumberOfPoints="2" NumberOfCells="0"><Points>
<DataArray type="Float32" Name="Points" NumberOfComponents="3" format="ascii">0 0 0 1 2 3</DataArray>
</Points><PointData><DataArray type="Float64" Name="velocity" NumberOfComponents="3" format="ascii">1 0 0 0 1 0</DataArray>
</PointData></Piece></UnstructuredGrid></VTKFile>"#;
        let f = parse_vtu(src.as_bytes(), "a.vtu").expect("parses");
        assert_eq!(f.positions[1], DVec3::new(1.0, 2.0, 3.0));
        assert_eq!(f.velocities(), Some(vec![DVec3::X, DVec3::Y]));
    }
}
