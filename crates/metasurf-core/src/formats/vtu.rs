//! Reader for VTK XML unstructured grids (`.vtu`) holding particles, as splashsurf and ParaView
//! write them: point coordinates and point-data arrays, stored `ascii`, `binary` (base64) or
//! `appended` (raw or base64), with or without `vtkZLibDataCompressor`.
//!
//! How it works: the XML head is scanned for the `<Points>` and `<PointData>` `DataArray` tags
//! and their attributes (type, Name, NumberOfComponents, format, offset); appended data starts
//! after the `_` that follows `<AppendedData encoding="raw">`. Each appended array is a header
//! (UInt32 or UInt64, per `header_type`) then the bytes: for uncompressed data one size; for zlib
//! data the block count, block size, last block size and each compressed size, then the blocks.
//! Base64, inline (`format="binary"`) or appended (`<AppendedData encoding="base64">`), is
//! decoded into the same layout first (`base64` crate). Written by hand over a minimal tag
//! scanner because only these few tags matter; zlib goes through `flate2`.

use super::{FormatError, ParticleFrame};
use glam::DVec3;
use std::io::Read;
use std::path::Path;

/// Reads a `.vtu` file.
pub fn read_vtu(path: &Path) -> Result<ParticleFrame, FormatError> {
    let bytes = super::read_file(path)?;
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

/// The values that the arrays of a file may decode to in all, beyond [`VALUES_PER_BYTE`] per
/// byte of the file: room for small files whose zlib arrays are constant.
const VALUES_SLACK: usize = 1 << 20;
/// The values per byte of the file that its arrays may decode to in all (f64 each in memory).
/// Raw and base64 data take at least one byte a value and ascii two; only zlib data of very
/// repetitive arrays come near this, while arrays that share one block of appended data (a
/// hostile file's amplification) are refused before they decode.
const VALUES_PER_BYTE: usize = 8;

/// What the arrays read so far took: their blocks of appended data (file bytes, array name), to
/// refuse an array whose block overlaps another's, and the values decoded in all.
#[derive(Default)]
struct Taken {
    blocks: Vec<(usize, usize, String)>,
    values: usize,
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
    // A cut-off file would lose the arrays past the cut: the root must close.
    let root_close = b"</VTKFile>";
    if !bytes.windows(root_close.len()).rev().any(|w| w == root_close) {
        return Err(err(
            bytes.len(),
            "the file ends without </VTKFile> (cut off?): arrays past the cut would be lost".into(),
        ));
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
    // DataArrays inside <Points> and <PointData>: the section's span, none where the file has
    // no such section, an error where it never closes (a cut-off file would lose arrays).
    let section = |tag: &str| -> Result<Option<(usize, usize)>, FormatError> {
        let Some(s) = head.find(&format!("<{tag}")) else { return Ok(None) };
        let open_end = head[s..]
            .find('>')
            .map(|e| s + e)
            .ok_or_else(|| err(s, format!("the <{tag}> tag has no closing '>'")))?;
        if head[..open_end].ends_with('/') {
            return Ok(Some((open_end, open_end))); // `<PointData/>`: empty
        }
        let e = head[s..].find(&format!("</{tag}>")).map(|e| s + e).ok_or_else(|| {
            err(s, format!("<{tag}> has no closing </{tag}> (cut off?): its arrays would be lost"))
        })?;
        Ok(Some((s, e)))
    };
    // The DataArrays of a section, or an error at a tag that never closes.
    let arrays_in = |(s, e): (usize, usize)| -> Result<Vec<Array>, FormatError> {
        let mut out = Vec::new();
        let mut at = s;
        while let Some(k) = head[at..e].find("<DataArray") {
            let start = at + k;
            let Some(close) = head[start..e].find('>').map(|c| start + c) else {
                return Err(err(start, "a <DataArray tag has no closing '>'".into()));
            };
            let attrs = attributes(&head[start..close]);
            let self_closing = head[..close].ends_with('/');
            let (inline, next) = if self_closing {
                (String::new(), close + 1)
            } else {
                let end =
                    head[close..e].find("</DataArray>").map(|c| close + c).ok_or_else(|| {
                        let name = attrs.iter().find(|(k, _)| k == "Name").map_or("?", |(_, v)| v);
                        err(start, format!("DataArray '{name}' has no closing </DataArray>"))
                    })?;
                (head[close + 1..end].to_string(), end)
            };
            out.push(Array { at: start, attrs, inline });
            at = next;
        }
        Ok(out)
    };
    let points = section("Points")?.map(arrays_in).transpose()?.unwrap_or_default();
    let point_data = section("PointData")?.map(arrays_in).transpose()?.unwrap_or_default();
    // `<AppendedData encoding="base64">` (VTK's default) or raw.
    let mut appended_base64 = false;
    if head_end < bytes.len() {
        let tag = &bytes[head_end..bytes.len().min(head_end + 200)];
        let tag = String::from_utf8_lossy(
            &tag[..tag.iter().position(|&b| b == b'>').unwrap_or(tag.len())],
        );
        match attributes(&tag).into_iter().find(|(k, _)| k == "encoding") {
            Some((_, e)) if e == "base64" => appended_base64 = true,
            Some((_, e)) if e != "raw" => {
                return Err(err(
                    head_end,
                    format!("<AppendedData encoding=\"{e}\"> is not supported (raw or base64)"),
                ));
            }
            _ => {}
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
    let cap = bytes.len().saturating_mul(VALUES_PER_BYTE).saturating_add(VALUES_SLACK);
    let read_array = |a: &Array, taken: &mut Taken| -> Result<(usize, Vec<f64>), FormatError> {
        let array = a.get("Name").unwrap_or("?");
        // Absent: one component; present, it must be a positive whole number (a garbled count
        // read as 1, or 0 read as an empty array, would misread every value after it).
        let comps: usize = match a.get("NumberOfComponents") {
            None => 1,
            Some(c) => match c.parse::<usize>() {
                Ok(k) if k > 0 => k,
                _ => {
                    return Err(err(
                        a.at,
                        format!("DataArray '{array}' has NumberOfComponents=\"{c}\": a positive whole number is expected"),
                    ))
                }
            },
        };
        let ty = a.get("type").unwrap_or("");
        let size = match ty {
            "Float32" | "Int32" | "UInt32" => 4,
            "Float64" | "Int64" | "UInt64" => 8,
            "Int16" | "UInt16" => 2,
            "Int8" | "UInt8" => 1,
            _ => return Err(err(a.at, format!("DataArray type '{ty}' is not supported"))),
        };
        // No array can take more than isize::MAX bytes (nor a file hold them).
        let count = n
            .checked_mul(comps)
            .filter(|c| c.checked_mul(size).is_some_and(|b| b <= isize::MAX as usize))
            .ok_or_else(|| {
                err(
                    a.at,
                    format!(
                        "DataArray '{array}': {n} points × {comps} components of {ty} overflow \
                         (more than {} bytes)",
                        isize::MAX
                    ),
                )
            })?;
        // The arrays together decode to no more than a small multiple of the file's bytes.
        taken.values = taken.values.saturating_add(count);
        if taken.values > cap {
            return Err(err(
                a.at,
                format!(
                    "DataArray '{array}': {count} values bring the file's arrays to {} values, \
                     more than {cap} ({VALUES_PER_BYTE} per byte of the file and {VALUES_SLACK})",
                    taken.values
                ),
            ));
        }
        let values: Vec<f64> = match a.get("format") {
            Some("ascii") => {
                let whole = ty.contains("Int");
                let mut v = Vec::with_capacity(count.min(a.inline.len() / 2 + 1));
                for t in a.inline.split_whitespace() {
                    let x = t
                        .parse::<f64>()
                        .map_err(|e| err(a.at, format!("ascii DataArray '{array}': '{t}': {e}")))?;
                    if whole && !(x.is_finite() && x.fract() == 0.0) {
                        return Err(err(
                            a.at,
                            format!(
                                "ascii DataArray '{array}' of type {ty}: '{t}' is not an integer"
                            ),
                        ));
                    }
                    v.push(x);
                }
                v
            }
            Some(format @ ("appended" | "binary")) => {
                let hsize = if header64 { 8 } else { 4 };
                let want = count * size;
                // The array's block: raw bytes from the file, or decoded from base64 into the
                // same layout (header, then data); `at` is the block's byte in the file.
                let (block, at): (std::borrow::Cow<[u8]>, usize) = if format == "binary" {
                    let text: Vec<u8> =
                        a.inline.bytes().filter(|b| !b.is_ascii_whitespace()).collect();
                    let (block, used) = base64_block(&text, hsize, zlib)
                        .map_err(|m| err(a.at, format!("DataArray '{array}': {m}")))?;
                    // Inline data end with the array: only padding may follow its block.
                    let extra = text[used..].iter().filter(|&&c| c != b'=').count();
                    if extra > 0 {
                        return Err(err(
                            a.at,
                            format!(
                                "DataArray '{array}': {extra} base64 characters follow the \
                                 block its header declares"
                            ),
                        ));
                    }
                    (block.into(), a.at)
                } else {
                    let base = data_start.ok_or_else(|| {
                        err(a.at, "appended DataArray but no <AppendedData>".into())
                    })?;
                    let off: usize = a
                        .get("offset")
                        .and_then(|o| o.parse().ok())
                        .ok_or_else(|| err(a.at, "appended DataArray without offset".into()))?;
                    let at = base.saturating_add(off).min(bytes.len());
                    let (block, used): (std::borrow::Cow<[u8]>, usize) = if appended_base64 {
                        let end = bytes[at..]
                            .iter()
                            .position(|&b| b == b'<' || b.is_ascii_whitespace())
                            .map_or(bytes.len(), |e| at + e);
                        let (block, used) = base64_block(&bytes[at..end], hsize, zlib)
                            .map_err(|m| err(at, format!("DataArray '{array}': {m}")))?;
                        (block.into(), used)
                    } else {
                        let used = block_len(&bytes[at..], hsize, zlib)
                            .map_err(|(k, m)| err(at + k, m))?;
                        (bytes[at..].into(), used)
                    };
                    // Arrays that share appended bytes would multiply what the file holds.
                    let end = at + used;
                    if let Some((s, e, other)) =
                        taken.blocks.iter().find(|(s, e, _)| at < *e && *s < end)
                    {
                        return Err(err(
                            a.at,
                            format!(
                                "DataArray '{array}' at offset {off}: its appended data (bytes \
                                 {at}..{end}) overlap those of DataArray '{other}' (bytes {s}..{e})"
                            ),
                        ));
                    }
                    taken.blocks.push((at, end, array.to_string()));
                    (block, at)
                };
                let raw = unpack(&block, hsize, zlib, want).map_err(|(k, m)| err(at + k, m))?;
                if raw.len() != want {
                    return Err(err(
                        a.at,
                        format!(
                            "DataArray '{array}' holds {} bytes, {count} {ty} values need {want}",
                            raw.len(),
                        ),
                    ));
                }
                raw.chunks_exact(size).map(|c| value(c, ty)).collect()
            }
            other => {
                return Err(err(
                    a.at,
                    format!(
                    "DataArray format {other:?} is not supported (ascii, binary or appended only)"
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
    if let Some(second) = points.get(1) {
        return Err(err(
            second.at,
            "<Points> holds more than one DataArray: which are the positions?".into(),
        ));
    }
    let mut taken = Taken::default();
    let (c, v) = read_array(coords, &mut taken)?;
    if c != 3 {
        return Err(err(coords.at, format!("Points have {c} components, 3 expected")));
    }
    let positions: Vec<DVec3> = v.chunks_exact(3).map(|a| DVec3::new(a[0], a[1], a[2])).collect();
    super::check_positions(&positions, name)?;
    let mut frame = ParticleFrame { positions, ..ParticleFrame::default() };
    // Whether `id` holds the alias of `index` (which a real `id` array replaces).
    let mut aliased = false;
    for a in &point_data {
        let name = a.get("Name").unwrap_or("unnamed").to_string();
        if frame.attributes.contains_key(&name) && !(name == "id" && aliased) {
            return Err(err(a.at, format!("attribute '{name}' appears twice")));
        }
        let arr = read_array(a, &mut taken)?;
        // splashsurf calls the particle id "index"; keep it under `id` as well.
        if name == "index" && arr.0 == 1 && !frame.attributes.contains_key("id") {
            frame.attributes.insert("id".into(), arr.clone());
            aliased = true;
        } else if name == "id" {
            aliased = false;
        }
        frame.attributes.insert(name, arr);
    }
    Ok(frame)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// VTK 9.7.2's vtkXMLUnstructuredGridWriter in appended mode with its default base64
    /// encoding: zlib with UInt32 headers, and uncompressed with UInt64 headers.
    #[test]
    fn base64_appended_data_as_vtk_writes_it() {
        for (name, src) in [("z.vtu", VTK_B64_ZLIB), ("u.vtu", VTK_B64_U64)] {
            let f = parse_vtu(src.as_bytes(), name).expect(name);
            assert_eq!(f.positions[1], DVec3::new(1.0, 2.0, 3.0), "{name}");
            assert_eq!(f.positions[2], DVec3::new(0.5, 0.25, 0.125), "{name}");
            assert_eq!(f.velocities(), Some(vec![DVec3::X, DVec3::Y, DVec3::Z]), "{name}");
        }
    }

    const VTK_B64_ZLIB: &str = r#"<?xml version="1.0"?>
<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian" header_type="UInt32" compressor="vtkZLibDataCompressor">
  <UnstructuredGrid>
    <Piece NumberOfPoints="3"                    NumberOfCells="0"                   >
      <PointData>
        <DataArray type="Float64" Name="velocity" NumberOfComponents="3" format="appended" RangeMin="1"                    RangeMax="1"                    offset="0"                   />
      </PointData>
      <CellData>
      </CellData>
      <Points>
        <DataArray type="Float32" Name="Points" NumberOfComponents="3" format="appended" RangeMin="0"                    RangeMax="3.7416573868"         offset="48"                  />
      </Points>
      <Cells>
        <DataArray type="Int64" Name="connectivity" format="appended" RangeMin=""                     RangeMax=""                     offset="108"                 />
        <DataArray type="Int64" Name="offsets" format="appended" RangeMin=""                     RangeMax=""                     offset="124"                 />
        <DataArray type="UInt8" Name="types" format="appended" RangeMin=""                     RangeMax=""                     offset="140"                 />
      </Cells>
    </Piece>
  </UnstructuredGrid>
  <AppendedData encoding="base64">
   _AQAAAACAAABIAAAAEgAAAA==eF5jYACBD/YMeAFheQB4RQOOAQAAAACAAAAkAAAAGgAAAA==eF5jYEAGDfZAwgGIgJgByG6wA9J2ACH6Ars=AAAAAACAAAAAAAAAAAAAAACAAAAAAAAAAAAAAACAAAAAAAAA
  </AppendedData>
</VTKFile>
"#;

    const VTK_B64_U64: &str = r#"<?xml version="1.0"?>
<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="UInt64">
  <UnstructuredGrid>
    <Piece NumberOfPoints="3"                    NumberOfCells="0"                   >
      <PointData>
        <DataArray type="Float64" Name="velocity" NumberOfComponents="3" format="appended" RangeMin="1"                    RangeMax="1"                    offset="0"                   >
          <InformationKey name="L2_NORM_RANGE" location="vtkDataArray" length="2">
            <Value index="0">
              1
            </Value>
            <Value index="1">
              1
            </Value>
          </InformationKey>
        </DataArray>
      </PointData>
      <CellData>
      </CellData>
      <Points>
        <DataArray type="Float32" Name="Points" NumberOfComponents="3" format="appended" RangeMin="0"                    RangeMax="3.7416573868"         offset="108"                 >
          <InformationKey name="L2_NORM_RANGE" location="vtkDataArray" length="2">
            <Value index="0">
              0
            </Value>
            <Value index="1">
              3.7416573868
            </Value>
          </InformationKey>
        </DataArray>
      </Points>
      <Cells>
        <DataArray type="Int64" Name="connectivity" format="appended" RangeMin=""                     RangeMax=""                     offset="168"                 />
        <DataArray type="Int64" Name="offsets" format="appended" RangeMin=""                     RangeMax=""                     offset="180"                 />
        <DataArray type="UInt8" Name="types" format="appended" RangeMin=""                     RangeMax=""                     offset="192"                 />
      </Cells>
    </Piece>
  </UnstructuredGrid>
  <AppendedData encoding="base64">
   _SAAAAAAAAAAAAAAAAADwPwAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAPA/AAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAA8D8=JAAAAAAAAAAAAAAAAAAAAAAAAAAAAIA/AAAAQAAAQEAAAAA/AACAPgAAAD4=AAAAAAAAAAA=AAAAAAAAAAA=AAAAAAAAAAA=
  </AppendedData>
</VTKFile>
"#;

    /// meshio 5.3.5's `write(..., binary=True)`, uncompressed and zlib: base64 inline arrays.
    #[test]
    fn base64_inline_arrays_as_meshio_writes_them() {
        for (name, src) in [("raw.vtu", MESHIO_RAW), ("zlib.vtu", MESHIO_ZLIB)] {
            let f = parse_vtu(src.as_bytes(), name).expect(name);
            assert_eq!(f.positions[1], DVec3::new(1.0, 2.0, 3.0), "{name}");
            assert_eq!(f.positions[2], DVec3::new(0.5, 0.25, 0.125), "{name}");
            assert_eq!(f.velocities(), Some(vec![DVec3::X, DVec3::Y, DVec3::Z]), "{name}");
        }
        // A byte count past the characters there are: refused before decoding.
        let bad = MESHIO_RAW.replacen("JAAA", "JP//", 1);
        let e = parse_vtu(bad.as_bytes(), "bad.vtu").unwrap_err().to_string();
        assert!(e.starts_with("bad.vtu: byte ") && e.contains("base64 characters"), "{e}");
    }

    const MESHIO_RAW: &str = r#"<?xml version="1.0"?>
<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">
<!--This file was created by meshio v5.3.5-->
<UnstructuredGrid>
<Piece NumberOfPoints="3" NumberOfCells="3">
<Points>
<DataArray type="Float32" Name="Points" NumberOfComponents="3" format="binary">
JAAAAAAAAAAAAAAAAAAAAAAAgD8AAABAAABAQAAAAD8AAIA+AAAAPg==
</DataArray>
</Points>
<Cells>
<DataArray type="Int64" Name="connectivity" format="binary">
GAAAAAAAAAAAAAAAAQAAAAAAAAACAAAAAAAAAA==
</DataArray>
<DataArray type="Int64" Name="offsets" format="binary">
GAAAAAEAAAAAAAAAAgAAAAAAAAADAAAAAAAAAA==
</DataArray>
<DataArray type="Int64" Name="types" format="binary">
GAAAAAEAAAAAAAAAAQAAAAAAAAABAAAAAAAAAA==
</DataArray>
</Cells>
<PointData>
<DataArray type="Float64" Name="velocity" NumberOfComponents="3" format="binary">
SAAAAAAAAAAAAPA/AAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAA8D8AAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAADwPw==
</DataArray>
</PointData>
</Piece>
</UnstructuredGrid>
</VTKFile>
"#;

    const MESHIO_ZLIB: &str = r#"<?xml version="1.0"?>
<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian" compressor="vtkZLibDataCompressor">
<!--This file was created by meshio v5.3.5-->
<UnstructuredGrid>
<Piece NumberOfPoints="3" NumberOfCells="3">
<Points>
<DataArray type="Float32" Name="Points" NumberOfComponents="3" format="binary">
AQAAAACAAAAkAAAAGgAAAA==eJxjYEAGDfZAwgGIgJgByG6wA9J2ACH6Ars=
</DataArray>
</Points>
<Cells>
<DataArray type="Int64" Name="connectivity" format="binary">
AQAAAACAAAAYAAAAEAAAAA==eJxjYIAARijNBKUBADgABA==
</DataArray>
<DataArray type="Int64" Name="offsets" format="binary">
AQAAAACAAAAYAAAAEAAAAA==eJxjZIAAJijNDKUBAGgABw==
</DataArray>
<DataArray type="Int64" Name="types" format="binary">
AQAAAACAAAAYAAAADgAAAA==eJxjZIAARjQaAABIAAQ=
</DataArray>
</Cells>
<PointData>
<DataArray type="Float64" Name="velocity" NumberOfComponents="3" format="binary">
AQAAAACAAABIAAAAEgAAAA==eJxjYACBD/YMeAFheQB4RQOO
</DataArray>
</PointData>
</Piece>
</UnstructuredGrid>
</VTKFile>
"#;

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

/// One value of VTK type `ty` from its little-endian bytes.
fn value(c: &[u8], ty: &str) -> f64 {
    let mut b = [0u8; 8];
    b[..c.len()].copy_from_slice(c);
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
}

/// A little-endian header word of `hsize` bytes at `at` of `b`.
fn header_word(b: &[u8], at: usize, hsize: usize) -> Result<usize, (usize, String)> {
    let s = b
        .get(at..at.saturating_add(hsize))
        .ok_or_else(|| (at, "the array's header runs past the end".to_string()))?;
    let mut w = [0u8; 8];
    w[..hsize].copy_from_slice(s);
    usize::try_from(u64::from_le_bytes(w)).map_err(|_| (at, "a header word overflows".into()))
}

/// The bytes that an array's block of raw appended data spans as its header declares them
/// (header and data, up to the end of `b`), for telling blocks that overlap.
fn block_len(b: &[u8], hsize: usize, zlib: bool) -> Result<usize, (usize, String)> {
    let declared = if zlib {
        let blocks = header_word(b, 0, hsize)?;
        let mut len = hsize.saturating_mul(3);
        for k in 0..blocks {
            if len >= b.len() {
                break; // `unpack` names the size that runs past the end
            }
            let at = hsize.saturating_mul(3 + k);
            len = len.saturating_add(hsize).saturating_add(header_word(b, at, hsize)?);
        }
        len
    } else {
        hsize.saturating_add(header_word(b, 0, hsize)?)
    };
    Ok(declared.min(b.len()))
}

/// The data bytes of an array's block (header, then data: one byte count; or, for zlib, the
/// block count, block size, last block size and each compressed size, then the blocks),
/// inflated no further than the `want` bytes the array needs (a bomb stops there). Each zlib
/// block must inflate to the size the header gives it (the block size; the last one's, where
/// not 0, for the last) and its stream must fill its compressed size (no bytes after it).
/// Errors give the byte within the block.
fn unpack(b: &[u8], hsize: usize, zlib: bool, want: usize) -> Result<Vec<u8>, (usize, String)> {
    if !zlib {
        let len = header_word(b, 0, hsize)?;
        let data = b
            .get(hsize..hsize.saturating_add(len))
            .ok_or_else(|| (hsize, format!("{len} bytes of data run past the end")))?;
        return Ok(data.to_vec());
    }
    let blocks = header_word(b, 0, hsize)?;
    let block_size = header_word(b, hsize, hsize)?;
    let last_size = header_word(b, 2 * hsize, hsize)?;
    let mut at = 3 * hsize;
    let mut sizes = Vec::new();
    for _ in 0..blocks {
        sizes.push(header_word(b, at, hsize)?);
        at += hsize;
    }
    let mut out = Vec::new();
    for (k, &s) in sizes.iter().enumerate() {
        let chunk = b
            .get(at..at.saturating_add(s))
            .ok_or_else(|| (at, format!("compressed block of {s} bytes runs past the end")))?;
        let expect = if k + 1 == blocks && last_size != 0 { last_size } else { block_size };
        if expect > want - out.len() {
            return Err((
                at,
                format!(
                    "zlib block {k} of {blocks} would inflate to {expect} bytes, past the \
                     {want} bytes declared"
                ),
            ));
        }
        let before = out.len();
        let mut d = flate2::bufread::ZlibDecoder::new(chunk);
        (&mut d)
            .take(expect as u64 + 1)
            .read_to_end(&mut out)
            .map_err(|e| (at, format!("zlib block {k} of {blocks}: {e}")))?;
        let got = out.len() - before;
        if got > expect {
            return Err((
                at,
                format!(
                    "zlib block {k} of {blocks} inflates past the {expect} bytes its header \
                     declares"
                ),
            ));
        }
        if got < expect {
            return Err((
                at,
                format!(
                    "zlib block {k} of {blocks} inflates to {got} bytes, its header declares \
                     {expect}"
                ),
            ));
        }
        let used = usize::try_from(d.total_in()).unwrap_or(usize::MAX);
        if used != chunk.len() {
            return Err((
                at + used.min(chunk.len()),
                format!(
                    "zlib block {k} of {blocks}: {} of its {s} bytes follow the end of its \
                     compressed stream",
                    chunk.len().saturating_sub(used)
                ),
            ));
        }
        at += s;
    }
    Ok(out)
}

/// The characters of base64 that encode `n` bytes.
fn b64_chars(n: usize) -> usize {
    n.div_ceil(3).saturating_mul(4)
}

/// Decodes the base64 of a block into the raw layout that [`unpack`] reads, with the number of
/// characters of `text` the block takes. As VTK and meshio write it, uncompressed data are
/// encoded with their header as one stream, and zlib data's header apart from the blocks; both
/// are decoded by the lengths the header declares, checked against the characters there are
/// before anything is decoded. Each stream must decode to exactly the bytes declared: more
/// (data past the declared length, in the stream's last characters) is refused, not dropped.
fn base64_block(text: &[u8], hsize: usize, zlib: bool) -> Result<(Vec<u8>, usize), String> {
    use base64::Engine as _;
    let decode = |t: &[u8]| {
        base64::engine::general_purpose::STANDARD.decode(t).map_err(|e| format!("base64: {e}"))
    };
    // A stream of `len` bytes in `chars` characters from `from`: no byte more.
    let exact = |from: usize, chars: usize, len: usize, what: &str| -> Result<Vec<u8>, String> {
        let all = decode(&text[from..from + chars])?;
        if all.len() > len {
            return Err(format!(
                "the base64 {what} decode to {} bytes, the header declares {len}",
                all.len()
            ));
        }
        Ok(all)
    };
    let prefix = |bytes: usize| -> Result<Vec<u8>, String> {
        let c = b64_chars(bytes);
        let t = text.get(..c).ok_or("the base64 data end inside the array's header")?;
        decode(t)
    };
    let word = |b: &[u8], k: usize| header_word(b, k * hsize, hsize).map_err(|e| e.1);
    let fits = |chars: usize, what: &str| {
        if chars <= text.len() {
            Ok(())
        } else {
            Err(format!("{what} need {chars} base64 characters, only {} follow", text.len()))
        }
    };
    if !zlib {
        let n = word(&prefix(hsize)?, 0)?;
        let total = hsize.saturating_add(n);
        let chars = b64_chars(total);
        fits(chars, &format!("{n} bytes of data"))?;
        let all = exact(0, chars, total, "header and data")?;
        return Ok((all, chars));
    }
    let blocks = word(&prefix(3 * hsize)?, 0)?;
    let head_len = blocks.saturating_add(3).saturating_mul(hsize);
    let head_chars = b64_chars(head_len);
    fits(head_chars, &format!("the header of {blocks} compressed blocks"))?;
    let mut head = exact(0, head_chars, head_len, "header")?;
    let mut data_len = 0usize;
    for k in 0..blocks {
        data_len = data_len.saturating_add(word(&head, 3 + k)?);
    }
    let data_chars = b64_chars(data_len);
    fits(head_chars.saturating_add(data_chars), &format!("{data_len} compressed bytes"))?;
    let data = exact(head_chars, data_chars, data_len, "compressed blocks")?;
    head.extend_from_slice(&data);
    Ok((head, head_chars + data_chars))
}
