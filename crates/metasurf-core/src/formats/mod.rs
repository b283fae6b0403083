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
    /// The first three-component array among [`VELOCITY_NAMES`] (any case), if present.
    pub fn velocities(&self) -> Option<Vec<DVec3>> {
        let (_, v) = self.named(&VELOCITY_NAMES, 3)?;
        Some(v.chunks_exact(3).map(|a| DVec3::new(a[0], a[1], a[2])).collect())
    }

    /// The first one-component array among [`ID_NAMES`] (any case) whose values are all
    /// whole numbers from 0 to 2⁵³, as integers: none otherwise (a solver's other `id`-like
    /// array, a float field, is not taken for ids).
    pub fn ids(&self) -> Option<Vec<u64>> {
        let (_, v) = self.named(&ID_NAMES, 1)?;
        let whole = |x: f64| x >= 0.0 && x <= 9.007_199_254_740_992e15 && x.fract() == 0.0;
        v.iter().all(|&x| whole(x)).then(|| v.iter().map(|&x| x as u64).collect())
    }

    /// The array of `components` whose name is the first of `names` present, ignoring case.
    fn named(&self, names: &[&str], components: usize) -> Option<(&str, &Vec<f64>)> {
        names.iter().find_map(|want| {
            self.attributes
                .iter()
                .find(|(name, (c, _))| *c == components && name.eq_ignore_ascii_case(want))
                .map(|(name, (_, v))| (name.as_str(), v))
        })
    }
}

/// The names a particle velocity array goes by, in the order they are tried (any case):
/// SPlisHSPlasH and partio `velocity`, Houdini `v`, DualSPHysics `Vel`.
pub const VELOCITY_NAMES: [&str; 4] = ["velocity", "velocities", "vel", "v"];

/// The names a particle id array goes by, in order (any case): SPlisHSPlasH, partio and Houdini
/// `id`, DualSPHysics `Idp`.
pub const ID_NAMES: [&str; 5] = ["id", "ids", "idp", "particle_id", "particleid"];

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

/// The bytes of the particle file at `path`, which must be a regular file (after symlinks): a
/// device (`/dev/zero` would be read until memory runs out), a FIFO (the read would wait for a
/// writer forever), a socket or a directory is refused with the kind named.
pub(crate) fn read_file(path: &Path) -> Result<Vec<u8>, FormatError> {
    let meta = std::fs::metadata(path).map_err(|e| FormatError::io(path, e))?;
    if !meta.is_file() {
        let t = meta.file_type();
        let kind = if t.is_dir() {
            "a directory"
        } else {
            #[cfg(unix)]
            {
                use std::os::unix::fs::FileTypeExt as _;
                if t.is_fifo() {
                    "a FIFO (named pipe)"
                } else if t.is_char_device() || t.is_block_device() {
                    "a device"
                } else if t.is_socket() {
                    "a socket"
                } else {
                    "a special file"
                }
            }
            #[cfg(not(unix))]
            {
                "a special file"
            }
        };
        return Err(FormatError {
            path: path.display().to_string(),
            place: "open".into(),
            message: format!(
                "the path is {kind}, not a regular file (particle files are read whole)"
            ),
        });
    }
    std::fs::read(path).map_err(|e| FormatError::io(path, e))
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

#[cfg(test)]
mod tests {
    use super::vtk::parse_vtk;

    /// Two points with a `comps`-component array named `vel` and a 1-component array `id`.
    fn frame(vel: &str, comps: usize, id: &str, ids: &str) -> super::ParticleFrame {
        let values: Vec<String> = (1..=2 * comps).map(|k| k.to_string()).collect();
        let values = values.join(" ");
        let src = format!(
            "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 2 float\n0 0 0 1 0 0\n\
             POINT_DATA 2\nFIELD f 2\n{vel} {comps} 2 float\n{values}\n{id} 1 2 float\n{ids}\n"
        );
        parse_vtk(src.as_bytes(), "f.vtk").expect("reads")
    }

    /// Other solvers' names (DualSPHysics `Vel` and `Idp`, Houdini `v`, any case) give velocities
    /// and ids as SPlisHSPlasH's do; an id array of fractions is no ids, nor a velocity of 2
    /// components a velocity.
    #[test]
    fn other_solvers_names_for_velocity_and_id_are_read() {
        for (vel, id) in [("Vel", "Idp"), ("v", "ID"), ("VELOCITY", "particle_id")] {
            let f = frame(vel, 3, id, "7 3");
            let v = f.velocities().unwrap_or_else(|| panic!("{vel}"));
            assert_eq!((v[0].x, v[1].z), (1.0, 6.0), "{vel}");
            assert_eq!(f.ids(), Some(vec![7, 3]), "{id}");
        }
        assert_eq!(frame("velocity", 3, "id", "0.5 1").ids(), None, "fractions are no ids");
        let f = frame("velocity", 2, "id", "1 2");
        assert!(f.velocities().is_none(), "two components are no velocity");
    }
}
