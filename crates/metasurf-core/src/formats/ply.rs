//! PLY output of particles: `binary_little_endian 1.0` with `double` properties, so positions are
//! written exactly and the field can be recomputed from the files alone.
//!
//! How it works: a header naming one `vertex` element and its properties, then one record of
//! little-endian f64 values per vertex. Written by hand because it is twenty lines; no crate is
//! needed for writing (the `ply-rs` family is for reading).

use glam::DVec3;
use std::io::{self, Write};

/// Writes `rows.len()` vertices with the named `double` properties; each row must have
/// `names.len()` values.
pub fn write_ply(mut w: impl Write, names: &[&str], rows: &[Vec<f64>]) -> io::Result<()> {
    writeln!(w, "ply\nformat binary_little_endian 1.0\ncomment written by metasurf")?;
    writeln!(w, "element vertex {}", rows.len())?;
    for n in names {
        writeln!(w, "property double {n}")?;
    }
    writeln!(w, "end_header")?;
    let mut buf = Vec::with_capacity(rows.len() * names.len() * 8);
    for r in rows {
        assert_eq!(r.len(), names.len(), "PLY row width");
        for v in r {
            buf.extend_from_slice(&v.to_le_bytes());
        }
    }
    w.write_all(&buf)?;
    w.flush()
}

/// Rows of `[x y z a b c]` from two vector lists, plus optional scalars.
pub fn rows_vec2(a: &[DVec3], b: &[DVec3], extra: Option<&[f64]>) -> Vec<Vec<f64>> {
    a.iter()
        .zip(b)
        .enumerate()
        .map(|(i, (p, q))| {
            let mut r = vec![p.x, p.y, p.z, q.x, q.y, q.z];
            if let Some(e) = extra {
                r.push(e[i]);
            }
            r
        })
        .collect()
}

/// Reads back a file written by [`write_ply`] (for tests and tools): property names and rows.
/// Anything else is refused with what differs: no `ply` magic, a format other than
/// `binary_little_endian 1.0`, another element than the one `vertex`, properties other than
/// `double` ones, or a body whose size is not the count times the width (a count whose product
/// overflows included).
pub fn read_ply(bytes: &[u8]) -> Result<(Vec<String>, Vec<Vec<f64>>), String> {
    if !bytes.starts_with(b"ply\n") {
        return Err("no 'ply' magic line".into());
    }
    let end = b"end_header\n";
    let at = bytes.windows(end.len()).position(|w| w == end).ok_or("no end_header")?;
    let header = std::str::from_utf8(&bytes[..at]).map_err(|e| e.to_string())?;
    let mut count = None;
    let mut names = Vec::new();
    let mut format = None;
    for line in header.lines().skip(1) {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["format", f, v] => format = Some(format!("{f} {v}")),
            ["element", "vertex", n] if count.is_none() => {
                count = Some(n.parse::<usize>().map_err(|e| e.to_string())?)
            }
            ["element", ..] => return Err(format!("unsupported element line '{line}'")),
            ["property", "double", n] if count.is_some() => names.push(n.to_string()),
            ["property", ..] => return Err(format!("unsupported property line '{line}'")),
            ["comment", ..] | [] => {}
            _ => return Err(format!("unknown header line '{line}'")),
        }
    }
    match format.as_deref() {
        Some("binary_little_endian 1.0") => {}
        Some(f) => return Err(format!("format '{f}' is not binary_little_endian 1.0")),
        None => return Err("no format line".into()),
    }
    let count = count.ok_or("no vertex element")?;
    let body = &bytes[at + end.len()..];
    let width = names.len() * 8;
    let need = count.checked_mul(width).ok_or("the vertex count times the width overflows")?;
    if body.len() != need {
        return Err(format!("body has {} bytes, expected {need}", body.len()));
    }
    let rows = body
        .chunks_exact(width.max(1))
        .take(count)
        .map(|rec| {
            rec.chunks_exact(8)
                .map(|b| f64::from_le_bytes(b.try_into().unwrap_or([0; 8])))
                .collect()
        })
        .collect();
    Ok((names, rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_written_ply_reads_back_and_other_plys_are_refused() {
        let rows = vec![vec![1.0, -2.5], vec![3.0, 4.0]];
        let mut bytes = Vec::new();
        write_ply(&mut bytes, &["x", "y"], &rows).expect("write");
        assert_eq!(read_ply(&bytes), Ok((vec!["x".to_string(), "y".to_string()], rows)));
        let header = |h: &str| format!("{h}end_header\n").into_bytes();
        let refused = [
            ("no magic", header("format binary_little_endian 1.0\nelement vertex 0\n")),
            ("big endian", header("ply\nformat binary_big_endian 1.0\nelement vertex 0\n")),
            ("ascii", header("ply\nformat ascii 1.0\nelement vertex 0\n")),
            (
                "overflow",
                header(
                    "ply\nformat binary_little_endian 1.0\nelement vertex 2305843009213693952\n\
                     property double x\n",
                ),
            ),
            (
                "two elements",
                header(
                    "ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty double x\n\
                     element face 0\nproperty double y\n",
                ),
            ),
            (
                "a float",
                header(
                    "ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\n",
                ),
            ),
        ];
        for (what, b) in refused {
            assert!(read_ply(&b).is_err(), "{what}: {:?}", read_ply(&b));
        }
    }
}
