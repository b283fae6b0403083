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
pub fn read_ply(bytes: &[u8]) -> Result<(Vec<String>, Vec<Vec<f64>>), String> {
    let end = b"end_header\n";
    let at = bytes.windows(end.len()).position(|w| w == end).ok_or("no end_header")?;
    let header = std::str::from_utf8(&bytes[..at]).map_err(|e| e.to_string())?;
    let mut count = None;
    let mut names = Vec::new();
    for line in header.lines() {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["element", "vertex", n] => {
                count = Some(n.parse::<usize>().map_err(|e| e.to_string())?)
            }
            ["property", "double", n] => names.push(n.to_string()),
            ["property", ..] => return Err(format!("unsupported property line '{line}'")),
            _ => {}
        }
    }
    let count = count.ok_or("no vertex element")?;
    let body = &bytes[at + end.len()..];
    let width = names.len() * 8;
    if body.len() != count * width {
        return Err(format!("body has {} bytes, expected {}", body.len(), count * width));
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
