//! Particle file formats: one module per format, dispatched by file extension.
//!
//! How it works: every reader returns a [`ParticleFrame`] (positions plus named point arrays) or a
//! [`FormatError`] naming the file and the place (line or byte) of the problem. [`read`] picks the
//! reader from the extension: `.vtk` (legacy VTK), `.vtu` (VTK XML unstructured grid), `.bgeo` /
//! `.bgeo.gz` (Houdini BGEO as partio and SPlisHSPlasH write it).

pub mod bgeo;
pub mod ply;
pub mod vtk;
pub mod vtu;

use glam::DVec3;
use std::collections::BTreeMap;
use std::path::Path;

/// One frame of particles.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ParticleFrame {
    pub positions: Vec<DVec3>,
    /// Point arrays by name: (components, values row by row).
    pub attributes: BTreeMap<String, (usize, Vec<f64>)>,
}

impl ParticleFrame {
    /// A three-component array called `velocity`, `vel` or `v`, if present.
    pub fn velocities(&self) -> Option<Vec<DVec3>> {
        ["velocity", "vel", "v"].iter().find_map(|n| self.vectors(n))
    }

    /// The one-component array `id`, if present, as integers.
    pub fn ids(&self) -> Option<Vec<u64>> {
        let (c, v) = self.attributes.get("id")?;
        (*c == 1).then(|| v.iter().map(|&x| x as u64).collect())
    }

    fn vectors(&self, name: &str) -> Option<Vec<DVec3>> {
        let (c, v) = self.attributes.get(name)?;
        (*c == 3).then(|| v.chunks_exact(3).map(|a| DVec3::new(a[0], a[1], a[2])).collect())
    }
}

/// A reading error: the file, where in it, and what is wrong.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {place}: {message}")]
pub struct FormatError {
    pub path: String,
    /// "line N" for text, "byte N" for binary data, "open" for I/O.
    pub place: String,
    pub message: String,
}

impl FormatError {
    pub(crate) fn io(path: &Path, e: std::io::Error) -> Self {
        Self { path: path.display().to_string(), place: "open".into(), message: e.to_string() }
    }
}

/// The largest coordinate magnitude a particle file may hold (its own units): beyond it the
/// squared distances of the GPU's f32 arithmetic and the grids' cell counts lose all meaning,
/// and such a value is a corrupted file (a flipped exponent bit), not a fluid.
pub const MAX_COORDINATE: f64 = 1e9;

/// Refuses a position that is not finite or beyond [`MAX_COORDINATE`], naming the point.
pub(crate) fn check_positions(positions: &[DVec3], name: &str) -> Result<(), FormatError> {
    match positions.iter().position(|p| !(p.is_finite() && p.abs().max_element() <= MAX_COORDINATE))
    {
        None => Ok(()),
        Some(k) => Err(FormatError {
            path: name.into(),
            place: format!("point {k}"),
            message: format!(
                "position {} is not finite or beyond ±{MAX_COORDINATE:e}",
                positions[k]
            ),
        }),
    }
}

/// Reads a particle file, choosing the reader by extension.
pub fn read(path: &Path) -> Result<ParticleFrame, FormatError> {
    let name = path.file_name().map(|n| n.to_string_lossy().to_lowercase()).unwrap_or_default();
    if name.ends_with(".vtk") {
        vtk::read_vtk(path)
    } else if name.ends_with(".vtu") {
        vtu::read_vtu(path)
    } else if name.ends_with(".bgeo") || name.ends_with(".bgeo.gz") || name.ends_with(".geo") {
        bgeo::read_bgeo(path)
    } else if name.ends_with(".bgeo.sc") || name.ends_with(".bgeo.lzma") {
        // Houdini's own compressed geometry: JSON inside (see `bgeo`), not the classic layout.
        Err(FormatError {
            path: path.display().to_string(),
            place: "name".into(),
            message: "Houdini's compressed geometry (.bgeo.sc, .bgeo.lzma: JSON geometry, the \
                      format Houdini writes since version 12) is not read: write the particles \
                      as VTK or classic BGEO (partio)"
                .into(),
        })
    } else {
        Err(FormatError {
            path: path.display().to_string(),
            place: "name".into(),
            message: "unknown particle format (expected .vtk, .vtu, .bgeo or .bgeo.gz)".into(),
        })
    }
}
