//! Reader for legacy VTK particle files (`# vtk DataFile Version 2.0–5.1`, ASCII or BINARY),
//! as SPlisHSPlasH and splashsurf write them.
//!
//! How it works: the header is read line by line; each keyword announces how many values of which
//! type follow, either as whitespace-separated text (ASCII) or as big-endian binary (BINARY). We
//! read `POINTS` and every `POINT_DATA` array (`SCALARS`, `VECTORS`, `NORMALS`, `FIELD`), and skip
//! cells and cell data by their declared sizes. Any mismatch (too few bytes, a count that differs
//! from the point count, an unknown keyword or type) is an error that names the byte offset or
//! the line, never a partial read. Written by hand: the crates that read VTK (`vtkio`) are far
//! larger than this and do not report positions in errors.

use super::{FormatError as VtkError, ParticleFrame};
use glam::DVec3;
use std::path::Path;

/// Writes `points` (and their velocities, if given, as a `velocity` array) as an ASCII legacy VTK
/// file that [`read_vtk`] and ParaView read: synthetic frames for tests and tools.
pub fn write_vtk_ascii(
    path: &Path,
    points: &[DVec3],
    velocities: Option<&[DVec3]>,
) -> std::io::Result<()> {
    write_vtk_ascii_with_ids(path, points, velocities, None)
}

/// [`write_vtk_ascii`] with an `id` array (one integer per point), as SPlisHSPlasH writes one.
pub fn write_vtk_ascii_with_ids(
    path: &Path,
    points: &[DVec3],
    velocities: Option<&[DVec3]>,
    ids: Option<&[u64]>,
) -> std::io::Result<()> {
    use std::fmt::Write as _;
    let mut s = format!(
        "# vtk DataFile Version 3.0\nmetasurf points\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS {} float\n",
        points.len()
    );
    for p in points {
        let _ = writeln!(s, "{} {} {}", p.x, p.y, p.z);
    }
    if velocities.is_some() || ids.is_some() {
        let _ = writeln!(s, "POINT_DATA {}", points.len());
    }
    if let Some(v) = velocities {
        let _ = writeln!(s, "VECTORS velocity float");
        for p in v {
            let _ = writeln!(s, "{} {} {}", p.x, p.y, p.z);
        }
    }
    if let Some(ids) = ids {
        let _ = writeln!(s, "SCALARS id int 1\nLOOKUP_TABLE default");
        for id in ids {
            let _ = writeln!(s, "{id}");
        }
    }
    std::fs::write(path, s)
}

/// Writes `frames` in other units, positions `x · scale + shift` and velocities `v · scale` (ids
/// kept), as ASCII VTK files `dir/{prefix}_{k}.vtk`: the same sequence as a program working in
/// millimetres or far from the origin would have written it, for tests and tools.
pub fn write_frames_in_units(
    dir: &Path,
    prefix: &str,
    frames: &[ParticleFrame],
    scale: f64,
    shift: DVec3,
) -> std::io::Result<Vec<std::path::PathBuf>> {
    let mut paths = Vec::with_capacity(frames.len());
    for (k, f) in frames.iter().enumerate() {
        let pos: Vec<DVec3> = f.positions.iter().map(|p| *p * scale + shift).collect();
        let vel = f.velocities().map(|v| v.iter().map(|v| *v * scale).collect::<Vec<_>>());
        let path = dir.join(format!("{prefix}_{k}.vtk"));
        write_vtk_ascii_with_ids(&path, &pos, vel.as_deref(), f.ids().as_deref())?;
        paths.push(path);
    }
    Ok(paths)
}

/// Reads a legacy VTK file.
pub fn read_vtk(path: &Path) -> Result<ParticleFrame, VtkError> {
    let bytes = super::read_file(path)?;
    parse_vtk(&bytes, &path.display().to_string())
}

struct Cursor<'a> {
    b: &'a [u8],
    at: usize,
    line: usize,
    name: &'a str,
    binary: bool,
    /// Newlines before `counted`: line numbers are counted on from there, not from the start
    /// (a file of many short lines would otherwise take quadratic time).
    counted: (usize, usize),
}

impl<'a> Cursor<'a> {
    fn err(&self, message: impl Into<String>) -> VtkError {
        VtkError {
            path: self.name.into(),
            place: format!("line {}", self.line),
            message: message.into(),
        }
    }

    /// An error in ASCII data: the line of byte `offset`.
    fn err_text(&self, offset: usize, message: impl Into<String>) -> VtkError {
        let line = 1 + newlines(&self.b[..offset.min(self.b.len())]);
        VtkError { path: self.name.into(), place: format!("line {line}"), message: message.into() }
    }

    /// The line number of byte `at`, counted on from the last one asked for.
    fn line_of(&mut self, at: usize) -> usize {
        let (from, lines) = if at >= self.counted.0 { self.counted } else { (0, 0) };
        let lines = lines + newlines(&self.b[from..at]);
        self.counted = (at, lines);
        1 + lines
    }

    fn err_byte(&self, message: impl Into<String>) -> VtkError {
        VtkError {
            path: self.name.into(),
            place: format!("byte {}", self.at),
            message: message.into(),
        }
    }

    /// The next non-empty text line, or None at the end.
    fn line(&mut self) -> Option<String> {
        while self.at < self.b.len() {
            let end = self.b[self.at..]
                .iter()
                .position(|&c| c == b'\n')
                .map_or(self.b.len(), |p| self.at + p);
            let text = String::from_utf8_lossy(&self.b[self.at..end]).trim().to_string();
            // Counted from the offset, since ASCII data and binary blocks span lines too.
            self.line = self.line_of(self.at);
            self.at = (end + 1).min(self.b.len());
            if !text.is_empty() {
                return Some(text);
            }
        }
        None
    }

    fn ascii_token(&mut self) -> Option<&'a [u8]> {
        while self.at < self.b.len() && self.b[self.at].is_ascii_whitespace() {
            self.at += 1;
        }
        let start = self.at;
        while self.at < self.b.len() && !self.b[self.at].is_ascii_whitespace() {
            self.at += 1;
        }
        (self.at > start).then(|| &self.b[start..self.at])
    }

    /// `n` values of VTK type `ty`, converted to f64.
    fn values(&mut self, n: usize, ty: &str) -> Result<Vec<f64>, VtkError> {
        let size = match ty {
            "float" | "int" | "unsigned_int" | "vtktypeint32" => 4,
            "double" | "long" | "unsigned_long" | "vtktypeint64" | "vtktypeuint64" => 8,
            "short" | "unsigned_short" => 2,
            "char" | "unsigned_char" | "bit" => 1,
            _ => return Err(self.err(format!("unknown data type '{ty}'"))),
        };
        if !self.binary {
            // Each value takes at least two bytes (a digit and a separator): a declared count
            // reserves no more than the rest of the file can hold.
            let mut out = Vec::with_capacity(n.min((self.b.len() - self.at) / 2 + 1));
            // Integer arrays (ids above all) hold whole numbers: a fraction or NaN is refused
            // here, not left for the id lookup to drop the ids over.
            let whole = !matches!(ty, "float" | "double");
            for k in 0..n {
                let tok = self.ascii_token().ok_or_else(|| {
                    self.err_text(self.at, format!("expected {n} values, file ends after {k}"))
                })?;
                let text = std::str::from_utf8(tok).unwrap_or("");
                let start = self.at - tok.len();
                let v = text
                    .parse::<f64>()
                    .map_err(|_| self.err_text(start, format!("'{text}' is not a number")))?;
                if whole && !(v.is_finite() && v.fract() == 0.0) {
                    return Err(self.err_text(start, format!("'{text}' is not an integer ({ty})")));
                }
                out.push(v);
            }
            return Ok(out);
        }
        let need = n.checked_mul(size).ok_or_else(|| self.err("value count overflows"))?;
        if self.b.len() - self.at < need {
            return Err(self.err_byte(format!(
                "{n} {ty} values need {need} bytes, only {} left",
                self.b.len() - self.at
            )));
        }
        let data = &self.b[self.at..self.at + need];
        self.at += need;
        let arr = |c: &[u8]| -> [u8; 8] {
            let mut a = [0u8; 8];
            a[..c.len()].copy_from_slice(c);
            a
        };
        Ok(data
            .chunks_exact(size)
            .map(|c| {
                let a = arr(c);
                match ty {
                    "float" => f32::from_be_bytes([a[0], a[1], a[2], a[3]]) as f64,
                    "double" => f64::from_be_bytes(a),
                    "int" | "vtktypeint32" => i32::from_be_bytes([a[0], a[1], a[2], a[3]]) as f64,
                    "unsigned_int" => u32::from_be_bytes([a[0], a[1], a[2], a[3]]) as f64,
                    "long" | "vtktypeint64" => i64::from_be_bytes(a) as f64,
                    "unsigned_long" | "vtktypeuint64" => u64::from_be_bytes(a) as f64,
                    "short" => i16::from_be_bytes([a[0], a[1]]) as f64,
                    "unsigned_short" => u16::from_be_bytes([a[0], a[1]]) as f64,
                    "char" => a[0] as i8 as f64,
                    _ => a[0] as f64,
                }
            })
            .collect())
    }
}

fn newlines(b: &[u8]) -> usize {
    b.iter().filter(|&&c| c == b'\n').count()
}

/// `a · b` values, or an error where the product overflows.
fn product(c: &Cursor, a: usize, b: usize) -> Result<usize, VtkError> {
    a.checked_mul(b).ok_or_else(|| c.err(format!("{a} × {b} values overflow")))
}

fn number(c: &Cursor, words: &[&str], k: usize) -> Result<usize, VtkError> {
    words
        .get(k)
        .and_then(|w| w.parse().ok())
        .ok_or_else(|| c.err(format!("'{}' needs a count as word {}", words.join(" "), k + 1)))
}

fn word<'w>(c: &Cursor, words: &[&'w str], k: usize) -> Result<&'w str, VtkError> {
    words
        .get(k)
        .copied()
        .ok_or_else(|| c.err(format!("'{}' is missing word {}", words.join(" "), k + 1)))
}

/// Parses the bytes of a legacy VTK file; `name` is used in errors.
pub fn parse_vtk(bytes: &[u8], name: &str) -> Result<ParticleFrame, VtkError> {
    // A UTF-8 byte-order mark (some Windows editors write one) is passed over; byte offsets in
    // errors stay the file's.
    let bom = if bytes.starts_with(b"\xEF\xBB\xBF") { 3 } else { 0 };
    let mut c = Cursor { b: bytes, at: bom, line: 0, name, binary: false, counted: (0, 0) };
    let magic = c.line().unwrap_or_default();
    if !magic.starts_with("# vtk DataFile") {
        return Err(c.err("not a legacy VTK file (no '# vtk DataFile' header)"));
    }
    c.line(); // title
    match c.line().as_deref() {
        Some("BINARY") => c.binary = true,
        Some("ASCII") => {}
        other => return Err(c.err(format!("expected ASCII or BINARY, found {other:?}"))),
    }
    let mut frame = ParticleFrame::default();
    let mut n_points: Option<usize> = None;
    let mut section_points = false;
    let mut section_len = 0usize;
    while let Some(line) = c.line() {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words[0] {
            "DATASET" => {
                let kind = word(&c, &words, 1)?;
                if !matches!(kind, "UNSTRUCTURED_GRID" | "POLYDATA" | "STRUCTURED_GRID") {
                    return Err(c.err(format!("dataset {kind} holds no particles")));
                }
            }
            "POINTS" => {
                if n_points.is_some() {
                    return Err(c.err("a second POINTS section (only one is allowed)"));
                }
                let n = number(&c, &words, 1)?;
                let v = c.values(product(&c, 3, n)?, word(&c, &words, 2)?)?;
                frame.positions = v.chunks_exact(3).map(|a| DVec3::new(a[0], a[1], a[2])).collect();
                n_points = Some(n);
            }
            "CELLS" | "VERTICES" | "LINES" | "POLYGONS" => {
                let (n, size) = (number(&c, &words, 1)?, number(&c, &words, 2)?);
                // Version 5.x: OFFSETS and CONNECTIVITY arrays follow; 4.x: `size` ints.
                // The line count's memo goes back too (kept, it would have passed `c.at`, and
                // every later line would be counted from the start: quadratic time).
                let save = (c.at, c.line, c.counted);
                match c.line() {
                    Some(l) if l.starts_with("OFFSETS") => {
                        let ty = l.split_whitespace().nth(1).unwrap_or("vtktypeint64").to_string();
                        c.values(n, &ty)?;
                        let l2 = c.line().unwrap_or_default();
                        let ty2 =
                            l2.split_whitespace().nth(1).unwrap_or("vtktypeint64").to_string();
                        if !l2.starts_with("CONNECTIVITY") {
                            return Err(c.err("expected CONNECTIVITY after OFFSETS"));
                        }
                        c.values(size, &ty2)?;
                    }
                    _ => {
                        (c.at, c.line, c.counted) = save;
                        c.values(size, "int")?;
                    }
                }
            }
            "CELL_TYPES" => {
                let n = number(&c, &words, 1)?;
                c.values(n, "int")?;
            }
            "POINT_DATA" | "CELL_DATA" => {
                section_points = words[0] == "POINT_DATA";
                section_len = number(&c, &words, 1)?;
                if section_points && Some(section_len) != n_points {
                    return Err(c.err(format!("POINT_DATA {section_len} but {n_points:?} points")));
                }
            }
            "SCALARS" | "VECTORS" | "NORMALS" => {
                let name = word(&c, &words, 1)?.to_string();
                let ty = word(&c, &words, 2)?.to_string();
                if section_points && frame.attributes.contains_key(&name) {
                    return Err(c.err(format!("attribute '{name}' appears twice")));
                }
                let comps = if words[0] == "SCALARS" {
                    words.get(3).and_then(|w| w.parse().ok()).unwrap_or(1)
                } else {
                    3
                };
                if words[0] == "SCALARS" {
                    match c.line() {
                        Some(l) if l.starts_with("LOOKUP_TABLE") => {}
                        other => {
                            return Err(c.err(format!("expected LOOKUP_TABLE, found {other:?}")))
                        }
                    }
                }
                let v = c.values(product(&c, comps, section_len)?, &ty)?;
                if section_points {
                    frame.attributes.insert(name, (comps, v));
                }
            }
            "FIELD" => {
                let arrays = number(&c, &words, 2)?;
                for _ in 0..arrays {
                    let l = c.line().ok_or_else(|| c.err("file ends inside FIELD"))?;
                    let w: Vec<&str> = l.split_whitespace().collect();
                    let (comps, tuples) = (number(&c, &w, 1)?, number(&c, &w, 2)?);
                    if section_points && frame.attributes.contains_key(w[0]) {
                        return Err(c.err(format!("attribute '{}' appears twice", w[0])));
                    }
                    let v = c.values(product(&c, comps, tuples)?, word(&c, &w, 3)?)?;
                    if section_points {
                        if tuples != section_len {
                            return Err(c.err(format!(
                                "array {} has {tuples} tuples, {section_len} points",
                                w[0]
                            )));
                        }
                        frame.attributes.insert(w[0].to_string(), (comps, v));
                    }
                }
            }
            "METADATA" => {
                // Skip to the blank line that ends the block.
                while c.at < bytes.len() {
                    let end = bytes[c.at..]
                        .iter()
                        .position(|&b| b == b'\n')
                        .map_or(bytes.len(), |p| c.at + p);
                    let blank = bytes[c.at..end].iter().all(|b| b.is_ascii_whitespace());
                    c.at = (end + 1).min(bytes.len());
                    if blank {
                        break;
                    }
                }
            }
            "LOOKUP_TABLE" | "COLOR_SCALARS" | "TEXTURE_COORDINATES" | "TENSORS" => {
                return Err(c.err(format!("'{}' is not supported here", words[0])));
            }
            other => return Err(c.err(format!("unknown keyword '{other}'"))),
        }
    }
    if n_points.is_none() {
        return Err(c.err("no POINTS section"));
    }
    super::check_positions(&frame.positions, name)?;
    Ok(frame)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ascii_file_with_point_data() {
        let src = "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 2 float\n0 0 0 1 2 3\n\
                   POINT_DATA 2\nVECTORS velocity double\n1 0 0 0 1 0\nSCALARS id int 1\nLOOKUP_TABLE default\n7 9\n";
        let f = parse_vtk(src.as_bytes(), "a.vtk").expect("parses");
        assert_eq!(f.positions, vec![DVec3::ZERO, DVec3::new(1.0, 2.0, 3.0)]);
        assert_eq!(f.velocities(), Some(vec![DVec3::X, DVec3::Y]));
        assert_eq!(f.ids(), Some(vec![7, 9]));
    }

    #[test]
    fn truncated_binary_names_the_byte() {
        let mut b =
            b"# vtk DataFile Version 4.1\nt\nBINARY\nDATASET UNSTRUCTURED_GRID\nPOINTS 2 float\n"
                .to_vec();
        b.extend_from_slice(&[0u8; 20]);
        let e = parse_vtk(&b, "t.vtk").expect_err("too short").to_string();
        assert!(e.starts_with("t.vtk: byte 77: 6 float values need 24 bytes, only 20 left"), "{e}");
    }

    #[test]
    fn bad_text_names_the_line() {
        let src = "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 1 float\n0 0 x\n";
        let e = parse_vtk(src.as_bytes(), "b.vtk").expect_err("bad").to_string();
        assert!(e.contains("b.vtk: line 6") && e.contains("'x' is not a number"), "{e}");
        let src = "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 1 float\n0 0 0\nWHATEVER 3\n";
        let e = parse_vtk(src.as_bytes(), "c.vtk").expect_err("bad").to_string();
        assert!(e.contains("c.vtk: line 7: unknown keyword 'WHATEVER'"), "{e}");
    }
}
