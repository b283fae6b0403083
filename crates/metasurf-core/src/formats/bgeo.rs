//! Reader for Houdini BGEO particle files (the binary "Bgeo" V5 layout that partio and
//! SPlisHSPlasH write), gzipped or not.
//!
//! How it works: after the magic `Bgeo`, `V` and the version, nine big-endian i32 counts follow
//! (points, primitives, point and primitive groups, point/vertex/primitive/detail attributes).
//! Each point attribute is declared by name, component count, type (0 float, 1 int, 4 index into
//! a string table, 5 vector) and default values; then each point is stored as x y z w (f32)
//! followed by its attribute values (4 bytes each). We read the points and their attributes and
//! reject files whose counts do not fit the bytes. Primitives and groups are not read: a file that
//! declares any is an error rather than half-read. Houdini's own geometry since Houdini 12 is
//! JSON (binary, magic `\x7fNSJb`, in `.bgeo`; text in `.geo`), another format: it is named as
//! such in the error (`not_classic`), not read. Hand-written because no maintained Rust crate
//! reads BGEO; gzip goes through `flate2`.

use super::{FormatError, ParticleFrame};
use glam::DVec3;
use std::io::Read;
use std::path::Path;

/// Reads a `.bgeo` or `.bgeo.gz` file.
pub fn read_bgeo(path: &Path) -> Result<ParticleFrame, FormatError> {
    let raw = super::read_file(path)?;
    let name = path.display().to_string();
    let bytes = if raw.starts_with(&[0x1f, 0x8b]) {
        // Inflated in two steps, so a bomb stops early: the header first, then no more than
        // the size it declares.
        let gz = |e: std::io::Error| FormatError {
            path: name.clone(),
            place: "gzip".into(),
            message: e.to_string(),
        };
        let mut stream = flate2::read::MultiGzDecoder::new(&raw[..]);
        let mut out = Vec::new();
        (&mut stream).take(HEADER_READ).read_to_end(&mut out).map_err(gz)?;
        if out.len() as u64 == HEADER_READ {
            let size = declared_size(&out, &name)?;
            (&mut stream)
                .take(size.saturating_sub(out.len() as u64) + TRAILER)
                .read_to_end(&mut out)
                .map_err(gz)?;
            if out.len() as u64 > size + TRAILER {
                return Err(FormatError {
                    path: name,
                    place: format!("byte {size}"),
                    message: "the data inflate past the size that the header declares".into(),
                });
            }
        }
        out
    } else {
        raw
    };
    parse_bgeo(&bytes, &name)
}

/// The inflated bytes read before the header is parsed (it holds the attribute definitions).
const HEADER_READ: u64 = 1 << 20;
/// The end marker that partio writes after the data.
const END_MARKER: [u8; 2] = [0x00, 0xff];
/// What may follow the point data (partio writes a few bytes of end marker).
const TRAILER: u64 = 1 << 16;

/// The bytes that the header of an inflated BGEO (its first [`HEADER_READ`] bytes at least)
/// declares: the header itself and the point data.
fn declared_size(bytes: &[u8], name: &str) -> Result<u64, FormatError> {
    let mut r = Reader { b: bytes, at: 0, name };
    let (points, width) = header(&mut r)?;
    Ok((r.at as u64).saturating_add((points as u64).saturating_mul(4 * width as u64)))
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
    name: &'a str,
}

impl Reader<'_> {
    fn err(&self, message: impl Into<String>) -> FormatError {
        FormatError {
            path: self.name.into(),
            place: format!("byte {}", self.at),
            message: message.into(),
        }
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&[u8], FormatError> {
        if self.b.len() - self.at < n {
            return Err(
                self.err(format!("{what} needs {n} bytes, only {} left", self.b.len() - self.at))
            );
        }
        self.at += n;
        Ok(&self.b[self.at - n..self.at])
    }

    fn u16(&mut self, what: &str) -> Result<u16, FormatError> {
        let s = self.take(2, what)?;
        Ok(u16::from_be_bytes([s[0], s[1]]))
    }

    fn i32(&mut self, what: &str) -> Result<i32, FormatError> {
        let s = self.take(4, what)?;
        Ok(i32::from_be_bytes([s[0], s[1], s[2], s[3]]))
    }

    fn count(&mut self, what: &str) -> Result<usize, FormatError> {
        let at = self.at;
        let v = self.i32(what)?;
        usize::try_from(v).map_err(|_| FormatError {
            path: self.name.into(),
            place: format!("byte {at}"),
            message: format!("{what} is negative ({v})"),
        })
    }
}

/// Why a file without the classic magic is not read: Houdini's own geometry since Houdini 12
/// is JSON (binary in `.bgeo`, text in `.geo`), not the classic layout that partio and
/// SPlisHSPlasH write, and is named as such with the ways out.
fn not_classic(bytes: &[u8]) -> String {
    let first = bytes.iter().copied().find(|b| !b.is_ascii_whitespace());
    let json = if bytes.starts_with(b"\x7fNSJb") {
        Some("binary JSON")
    } else if first == Some(b'[') || first == Some(b'{') {
        Some("JSON text")
    } else {
        None
    };
    match json {
        Some(kind) => format!(
            "Houdini's {kind} geometry (the format Houdini writes since version 12) is not read, \
             only the classic BGEO V5 of partio and SPlisHSPlasH: write the particles from \
             Houdini as VTK or through partio, or convert them (e.g. with partio's partconv)"
        ),
        None => "not a BGEO file (no 'BgeoV' magic)".into(),
    }
}

/// The point count and the per-point width in words (position included).
fn header(r: &mut Reader) -> Result<(usize, usize), FormatError> {
    let (points, defs, _) = header_defs(r)?;
    Ok((points, 4 + defs.iter().map(|d| d.1).sum::<usize>()))
}

/// An attribute's name, component count, and whether its values are integers.
type AttributeDef = (String, usize, bool);

/// The point count, the point attributes' definitions, and the detail attribute count.
fn header_defs(r: &mut Reader) -> Result<(usize, Vec<AttributeDef>, usize), FormatError> {
    if r.take(5, "the header")? != b"BgeoV" {
        r.at = 0;
        return Err(r.err(not_classic(r.b)));
    }
    let version = r.i32("the version")?;
    if version != 5 {
        return Err(r.err(format!("BGEO version {version}; only version 5 is supported")));
    }
    let points = r.count("the point count")?;
    let mut other = [0usize; 3];
    for (k, what) in
        ["primitive count", "point group count", "primitive group count"].iter().enumerate()
    {
        other[k] = r.count(what)?;
    }
    let attribs = r.count("the point attribute count")?;
    for what in ["vertex attribute count", "primitive attribute count"] {
        r.count(what)?;
    }
    let detail = r.count("the detail attribute count")?;
    if other.iter().any(|&c| c > 0) {
        return Err(r.err(format!(
            "{} primitives, {} point groups, {} primitive groups: only plain particle files are supported",
            other[0], other[1], other[2]
        )));
    }
    Ok((points, attribute_defs(r, attribs, "point")?, detail))
}

/// `count` attribute definitions (name, size, type, defaults or string table), as partio writes
/// them for the point attributes and, after the points, for the detail ones. A name given twice
/// is refused (the second would replace the first).
fn attribute_defs(
    r: &mut Reader,
    count: usize,
    kind: &str,
) -> Result<Vec<AttributeDef>, FormatError> {
    // Each definition takes at least 8 bytes: the count reserves no more than the file holds.
    let mut defs: Vec<AttributeDef> = Vec::with_capacity(count.min(r.b.len() / 8));
    for _ in 0..count {
        let start = r.at;
        let len = r.u16("an attribute name length")? as usize;
        let attr = String::from_utf8_lossy(r.take(len, "an attribute name")?).into_owned();
        if defs.iter().any(|d| d.0 == attr) {
            return Err(FormatError {
                path: r.name.into(),
                place: format!("byte {start}"),
                message: format!("{kind} attribute '{attr}' appears twice"),
            });
        }
        let size = r.u16("an attribute size")? as usize;
        let ty = r.i32("an attribute type")?;
        match ty {
            0 | 5 => {
                r.take(4 * size, "float defaults")?;
                defs.push((attr, size, false));
            }
            1 => {
                r.take(4 * size, "int defaults")?;
                defs.push((attr, size, true));
            }
            4 => {
                let strings = r.count("a string count")?;
                for _ in 0..strings {
                    let l = r.u16("a string length")? as usize;
                    r.take(l, "a string")?;
                }
                defs.push((attr, size, true));
            }
            _ => return Err(r.err(format!("attribute '{attr}' has unsupported type {ty}"))),
        }
    }
    Ok(defs)
}

/// Parses the (decompressed) bytes of a BGEO file; `name` is used in errors.
pub fn parse_bgeo(bytes: &[u8], name: &str) -> Result<ParticleFrame, FormatError> {
    let mut r = Reader { b: bytes, at: 0, name };
    let (points, defs, detail) = header_defs(&mut r)?;
    let width: usize = 4 + defs.iter().map(|d| d.1).sum::<usize>();
    let need = points.checked_mul(width * 4).ok_or_else(|| r.err("point data size overflows"))?;
    let data_at = r.at;
    r.take(need, &format!("{points} points of {} bytes", width * 4))?;
    let data = &bytes[data_at..data_at + need];
    // After the points partio writes the detail attributes (definitions, then one value each)
    // and a 2-byte end marker, 00 ff: anything more is points or data that the header does
    // not declare (a point count too small), refused rather than left unread.
    let detail_defs = attribute_defs(&mut r, detail, "detail")?;
    let detail_words = detail_defs.iter().map(|d| d.1).sum::<usize>();
    r.take(detail_words.saturating_mul(4), "the detail attribute values")?;
    let rest = &r.b[r.at..];
    if !(rest.is_empty() || rest == END_MARKER) {
        return Err(r.err(format!(
            "{} bytes follow the {points} points the header declares{}, where only partio's \
             2-byte end marker 00 ff may: a point count too small?",
            rest.len(),
            if detail > 0 {
                format!(" and their {detail} detail attributes")
            } else {
                String::new()
            },
        )));
    }
    let word = |k: usize| [data[4 * k], data[4 * k + 1], data[4 * k + 2], data[4 * k + 3]];
    let f = |k: usize| f32::from_be_bytes(word(k)) as f64;
    let positions =
        (0..points).map(|p| DVec3::new(f(p * width), f(p * width + 1), f(p * width + 2))).collect();
    let mut frame = ParticleFrame { positions, ..ParticleFrame::default() };
    let mut offset = 4;
    for (attr, size, is_int) in defs {
        let mut values = Vec::with_capacity(points * size);
        for p in 0..points {
            for c in 0..size {
                let k = p * width + offset + c;
                values.push(if is_int { i32::from_be_bytes(word(k)) as f64 } else { f(k) });
            }
        }
        frame.attributes.insert(attr, (size, values));
        offset += size;
    }
    super::check_positions(&frame.positions, name)?;
    Ok(frame)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(points: &[[f32; 3]], ids: &[i32]) -> Vec<u8> {
        let mut b = b"BgeoV".to_vec();
        b.extend(5i32.to_be_bytes());
        for v in [points.len() as i32, 0, 0, 0, 1, 0, 0, 0] {
            b.extend(v.to_be_bytes());
        }
        b.extend(2u16.to_be_bytes());
        b.extend(b"id");
        b.extend(1u16.to_be_bytes());
        b.extend(1i32.to_be_bytes());
        b.extend(0i32.to_be_bytes());
        for (p, id) in points.iter().zip(ids) {
            for v in [p[0], p[1], p[2], 1.0] {
                b.extend(v.to_be_bytes());
            }
            b.extend(id.to_be_bytes());
        }
        b.extend([0x00, 0xff]);
        b
    }

    #[test]
    fn reads_points_and_an_int_attribute() {
        let f = parse_bgeo(&file(&[[1.0, 2.0, 3.0], [-1.0, 0.5, 0.0]], &[4, 7]), "x.bgeo")
            .expect("parses");
        assert_eq!(f.positions, vec![DVec3::new(1.0, 2.0, 3.0), DVec3::new(-1.0, 0.5, 0.0)]);
        assert_eq!(f.ids(), Some(vec![4, 7]));
    }

    #[test]
    fn truncated_file_names_the_byte() {
        let b = file(&[[1.0, 2.0, 3.0], [-1.0, 0.5, 0.0]], &[4, 7]);
        let e = parse_bgeo(&b[..b.len() - 10], "y.bgeo").expect_err("short").to_string();
        assert!(
            e.starts_with("y.bgeo: byte 55: 2 points of 20 bytes needs 40 bytes, only 32 left"),
            "{e}"
        );
    }
}
