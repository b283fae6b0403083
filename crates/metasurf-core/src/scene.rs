//! Scenes: a small TOML file says where the atoms come from and how the surface is sampled.
//!
//! How it works: [`Scene`] deserialises with `deny_unknown_fields`, so a misspelt key is an error
//! that names the file, line and column. The built-in scenes are TOML files in `scenes/`, embedded
//! with `include_str!`; [`Scene::load`] takes a built-in name or a path. A scene has exactly one
//! atom source: `[sph]` (a fluid filled into a container), `[metaballs]` (animated, no physics) or
//! `[files]` (frames of particle files, e.g. SPlisHSPlasH output; [`Scene::from_files`] derives
//! the field settings from the data).

use crate::atoms::{AtomStructure, Atoms};
use crate::field::FieldParams;
use crate::source::metaballs::MetaballParams;
use crate::source::sph::{Container, SphParams};
use crate::surface::SurfaceParams;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The built-in scenes: (name, TOML source).
pub const BUILTIN: [(&str, &str); 6] = [
    ("glass", include_str!("../scenes/glass.toml")),
    ("blob", include_str!("../scenes/blob.toml")),
    ("cylinder", include_str!("../scenes/cylinder.toml")),
    ("dam-break", include_str!("../scenes/dam-break.toml")),
    ("droplets", include_str!("../scenes/droplets.toml")),
    ("lava", include_str!("../scenes/lava.toml")),
];

/// The default scene.
pub const DEFAULT_SCENE: &str = "glass";

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SceneError {
    #[error("unknown scene '{name}': not a built-in scene ({}) and no such file", builtin_names())]
    Unknown { name: String },
    #[error("cannot read scene file {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("invalid scene {origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("invalid scene {origin}: {message}")]
    Invalid { origin: String, message: String },
    #[error(transparent)]
    File(#[from] crate::formats::FormatError),
}

fn builtin_names() -> String {
    BUILTIN.map(|(n, _)| n).join(", ")
}

/// A region filled with atoms on a cubic lattice of the fluid's spacing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Fill {
    Box {
        min: [f64; 3],
        max: [f64; 3],
        #[serde(default)]
        velocity: [f64; 3],
    },
    Sphere {
        centre: [f64; 3],
        radius: f64,
        #[serde(default)]
        velocity: [f64; 3],
        /// Angular velocity of a rigid spin about the centre.
        #[serde(default)]
        spin: [f64; 3],
    },
    /// A vertical cylinder.
    Cylinder {
        centre: [f64; 2],
        radius: f64,
        bottom: f64,
        top: f64,
        #[serde(default)]
        velocity: [f64; 3],
    },
}

impl Fill {
    fn contains(&self, p: DVec3) -> bool {
        match self {
            Fill::Box { min, max, .. } => {
                p.cmpge(DVec3::from(*min)).all() && p.cmple(DVec3::from(*max)).all()
            }
            Fill::Sphere { centre, radius, .. } => (p - DVec3::from(*centre)).length() <= *radius,
            Fill::Cylinder { centre, radius, bottom, top, .. } => {
                let d = glam::DVec2::new(p.x - centre[0], p.z - centre[1]);
                d.length() <= *radius && p.y >= *bottom && p.y <= *top
            }
        }
    }

    fn bounds(&self) -> (DVec3, DVec3) {
        match self {
            Fill::Box { min, max, .. } => (DVec3::from(*min), DVec3::from(*max)),
            Fill::Sphere { centre, radius, .. } => {
                (DVec3::from(*centre) - *radius, DVec3::from(*centre) + *radius)
            }
            Fill::Cylinder { centre, radius, bottom, top, .. } => (
                DVec3::new(centre[0] - radius, *bottom, centre[1] - radius),
                DVec3::new(centre[0] + radius, *top, centre[1] + radius),
            ),
        }
    }

    fn velocity(&self, p: DVec3) -> DVec3 {
        match self {
            Fill::Box { velocity, .. } | Fill::Cylinder { velocity, .. } => DVec3::from(*velocity),
            Fill::Sphere { centre, velocity, spin, .. } => {
                DVec3::from(*velocity) + DVec3::from(*spin).cross(p - DVec3::from(*centre))
            }
        }
    }

    /// Lattice points of spacing `dx` inside the shape, offset by dx/2 from its lower corner.
    pub fn atoms(&self, dx: f64) -> Atoms {
        let (lo, hi) = self.bounds();
        let n = ((hi - lo) / dx).floor();
        let mut atoms = Atoms::default();
        for k in 0..n.z as usize {
            for j in 0..n.y as usize {
                for i in 0..n.x as usize {
                    let p = lo + (DVec3::new(i as f64, j as f64, k as f64) + 0.5) * dx;
                    if self.contains(p) {
                        atoms.pos.push(p);
                        atoms.vel.push(self.velocity(p));
                    }
                }
            }
        }
        atoms
    }
}

/// An SPH atom source.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphSpec {
    pub fluid: SphParams,
    pub container: Container,
    pub fill: Vec<Fill>,
}

/// Camera of the scene, for renderers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    pub eye: [f64; 3],
    pub target: [f64; 3],
    #[serde(default = "default_fov")]
    pub fov_y_degrees: f64,
}

fn default_fov() -> f64 {
    40.0
}

/// A glass drawn around the fluid by the renderers (an open vertical cylinder with thin walls);
/// it is scenery only and does not touch the simulation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GlassSpec {
    /// Axis position (x, z).
    pub centre: [f64; 2],
    /// Outer radius.
    pub radius: f64,
    pub bottom: f64,
    pub top: f64,
    pub thickness: f64,
}

/// A scene file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Time step of the surface-particle loop, seconds.
    #[serde(default = "default_dt")]
    pub dt: f64,
    #[serde(default)]
    pub seed: u32,
    pub field: FieldParams,
    pub surface: SurfaceParams,
    #[serde(default)]
    pub lookup: AtomStructure,
    pub camera: Option<CameraSpec>,
    pub glass: Option<GlassSpec>,
    pub sph: Option<SphSpec>,
    pub metaballs: Option<MetaballParams>,
    pub files: Option<FilesSpec>,
}

/// Atoms read from a sequence of particle files (legacy VTK), one file per frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilesSpec {
    /// The frames in order (relative paths are relative to the scene file).
    pub paths: Vec<PathBuf>,
    /// Frames per second of the sequence.
    pub fps: f64,
}

fn default_dt() -> f64 {
    0.01
}

impl Scene {
    /// A built-in scene by name, or a scene file by path.
    pub fn load(name_or_path: &str) -> Result<Self, SceneError> {
        if let Some((_, src)) = BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
            return Self::parse(src, &format!("built-in '{name_or_path}'"));
        }
        let path = Path::new(name_or_path);
        if !path.exists() {
            return Err(SceneError::Unknown { name: name_or_path.to_string() });
        }
        let src = std::fs::read_to_string(path)
            .map_err(|source| SceneError::Io { path: path.to_path_buf(), source })?;
        let mut scene = Self::parse(&src, &path.display().to_string())?;
        if let (Some(files), Some(dir)) = (&mut scene.files, path.parent()) {
            for p in &mut files.paths {
                if p.is_relative() {
                    *p = dir.join(&*p);
                }
            }
        }
        Ok(scene)
    }

    /// A scene over particle files with settings derived from the data: the atom spacing d_a is
    /// the median nearest-neighbour distance of the first frame; h_a = `smoothing` · d_a,
    /// s_a = d_a³ (so F ≈ 1 inside the fluid) and iso = 0.5. The `count` surface particles get
    /// the spacing that covers the largest isosurface area among up to 8 evenly chosen frames, so
    /// the splats still cover the surface when it grows (a dam break more than doubles it); the
    /// count then follows the area (the `area` count mode), and in the `fixed` mode hole filling
    /// runs every 0.1 s. Feedback and repulsion are stronger than the scenes' defaults (80 and
    /// 160, see below), particles off the surface are rescued from 0.1 h_a, and the particles
    /// settle for 0.2 s on the first frame before it plays (`surface.settle`).
    pub fn from_files(
        paths: Vec<PathBuf>,
        fps: f64,
        count: usize,
        smoothing: f64,
    ) -> Result<Self, SceneError> {
        let origin = paths.first().map(|p| p.display().to_string()).unwrap_or_default();
        let invalid = |message: String| SceneError::Invalid { origin: origin.clone(), message };
        let first = paths.first().ok_or_else(|| invalid("no input files".into()))?;
        let frame = crate::formats::read(first)?;
        if frame.positions.len() < 2 {
            return Err(invalid("the first frame has fewer than two particles".into()));
        }
        let grid = crate::grid::PointGrid::build(&frame.positions, 1e-3);
        let mut nn: Vec<f64> = (0..frame.positions.len())
            .filter_map(|i| grid.nearest(frame.positions[i], Some(i)).map(|(_, d)| d))
            .collect();
        nn.sort_by(f64::total_cmp);
        let d_a = nn[nn.len() / 2];
        if !(d_a > 0.0) {
            return Err(invalid("particles coincide: the median neighbour distance is 0".into()));
        }
        let field = FieldParams { h_a: smoothing * d_a, s_a: d_a.powi(3), iso: 0.5 };
        let samples = paths.len().min(8);
        let mut area: f64 = 0.0;
        let mut first_positions = Some(frame.positions);
        for k in 0..samples {
            let path = &paths[k * (paths.len() - 1) / (samples - 1).max(1)];
            let pos = match first_positions.take() {
                Some(p) => p,
                None => crate::formats::read(path)?.positions,
            };
            let atoms = Atoms { vel: vec![DVec3::ZERO; pos.len()], pos };
            let cell = 0.25 * field.h_a;
            let nodes = crate::quality::isosurface::grid_nodes(&atoms, field, cell);
            if !(nodes <= crate::quality::isosurface::MAX_GRID_NODES) {
                return Err(spread_error(path, &atoms.pos, d_a, nodes));
            }
            area = area.max(crate::quality::isosurface::area(&atoms, field, cell));
        }
        if !(area > 0.0) {
            return Err(invalid("the frames have no isosurface at iso 0.5".into()));
        }
        // The count follows the area: real data splits off droplets that dispersion cannot
        // reach, and its area grows and shrinks. Hole filling serves the fixed count instead.
        // Real fluid moves and stretches its surface faster than the built-in scenes, so the
        // feedback and the repulsion are stronger than their defaults (40 and 40): measured on
        // the dam break r = 0.02 over its first 0.52 s, every 0.04 s (CPU, 2026-12-15), feedback
        // 80 took the worst adherence RMS from 0.0127 to 0.0040 h_a (the lag as the dam starts
        // to fall), and repulsion 160 then the worst holes at the neighbour distance from 1.34 %
        // to 0.64 % (fission's children spread sooner); repulsion 320 raised the adherence again
        // (0.0066 h_a) and put particles off the surface.
        let surface: SurfaceParams = toml::from_str(&format!(
            "count = {count}\nspacing = {}\nfill_interval = 0.1\ncount_mode = \"area\"\nrescue_distance = 0.1\nrepulsion = 160\nfeedback = 80\nsettle = 0.2",
            (area / count as f64).sqrt()
        ))
        .map_err(|e| invalid(e.to_string()))?;
        let scene = Scene {
            name: first.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(),
            description: format!("{} particle files from {}", paths.len(), first.display()),
            dt: 0.01,
            seed: 0,
            field,
            surface,
            lookup: AtomStructure::InvertedHash,
            camera: None,
            glass: None,
            sph: None,
            metaballs: None,
            files: Some(FilesSpec { paths, fps }),
        };
        scene.validate().map_err(invalid)?;
        Ok(scene)
    }

    /// Parses and validates TOML; `origin` names the source in errors.
    pub fn parse(src: &str, origin: &str) -> Result<Self, SceneError> {
        let scene: Scene = toml::from_str(src).map_err(|e| SceneError::Parse {
            origin: origin.to_string(),
            message: e.to_string(),
        })?;
        scene.validate().map_err(|message| {
            // Name the line of the key that the message starts with, where the file has it.
            let origin = match key_line(src, &message) {
                Some(line) => format!("{origin}: line {line}"),
                None => origin.to_string(),
            };
            SceneError::Invalid { origin, message }
        })?;
        Ok(scene)
    }

    fn validate(&self) -> Result<(), String> {
        // Every number finite (a NaN viscosity, gravity or box would poison every step).
        if let Ok(value) = toml::Value::try_from(self) {
            if let Some((key, v)) = non_finite(&value, String::new()) {
                return Err(format!("{key} must be a finite number, got {v}"));
            }
        }
        let within = |v: f64, lo: f64, hi: f64, what: &str| {
            if (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(format!("{what} must be within {lo:e}..{hi:e}, got {v}"))
            }
        };
        within(self.dt, 1e-6, 1.0, "dt")?;
        let s = &self.surface;
        for (v, what) in [(s.count, "surface.count"), (s.budget, "surface.budget")] {
            if v > MAX_PARTICLES {
                return Err(format!("{what} must be at most {MAX_PARTICLES}, got {v}"));
            }
        }
        within(s.splat_factor, 1e-3, 100.0, "surface.splat_factor")?;
        within(s.h_p_factor, 0.1, 100.0, "surface.h_p_factor")?;
        for (v, what) in [
            (s.repulsion, "surface.repulsion"),
            (s.damping, "surface.damping"),
            (s.feedback, "surface.feedback"),
        ] {
            within(v, 0.0, 1e6, what)?;
        }
        within(s.max_step, 1e-6, 100.0, "surface.max_step")?;
        if let Some(sph) = &self.sph {
            within(sph.fluid.stiffness, 0.0, 1e8, "sph.fluid.stiffness")?;
            within(sph.fluid.viscosity, 0.0, 1e6, "sph.fluid.viscosity")?;
            let spacing = sph.fluid.spacing;
            // The lattice sites that the fills visit (their bounding boxes).
            let cells: f64 = (sph.fill.iter())
                .map(|f| {
                    let (lo, hi) = f.bounds();
                    ((hi - lo).max(DVec3::ZERO) / spacing + DVec3::ONE).element_product()
                })
                .sum();
            if !(cells <= MAX_ATOMS as f64) {
                return Err(format!(
                    "sph.fill: the regions hold about {cells:.3e} atoms at sph.fluid.spacing {spacing}, more than {MAX_ATOMS}"
                ));
            }
        }
        if let Some(m) = &self.metaballs {
            if m.count > MAX_ATOMS {
                return Err(format!(
                    "metaballs.count must be at most {MAX_ATOMS}, got {}",
                    m.count
                ));
            }
        }
        let positive = |v: f64, what: &str| {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(format!("{what} must be a positive number, got {v}"))
            }
        };
        positive(self.dt, "dt")?;
        positive(self.field.h_a, "field.h_a")?;
        positive(self.field.s_a, "field.s_a")?;
        positive(self.field.iso, "field.iso")?;
        positive(self.surface.spacing, "surface.spacing")?;
        positive(self.surface.h_p_factor, "surface.h_p_factor")?;
        positive(self.surface.dispersion_interval, "surface.dispersion_interval")?;
        positive(self.surface.atom_travel, "surface.atom_travel")?;
        let settle = self.surface.settle;
        if !(0.0..=10.0).contains(&settle) {
            return Err(format!("surface.settle must be within 0–10 s, got {settle}"));
        }
        if self.surface.count == 0 {
            return Err("surface.count must be at least 1".into());
        }
        if let Some(f) = &self.files {
            positive(f.fps, "files.fps")?;
            if f.paths.is_empty() {
                return Err("files.paths is empty".into());
            }
            if self.sph.is_some() || self.metaballs.is_some() {
                return Err("give one atom source: [sph], [metaballs] or [files]".into());
            }
            return Ok(());
        }
        match (&self.sph, &self.metaballs) {
            (Some(s), None) => {
                positive(s.fluid.spacing, "sph.fluid.spacing")?;
                positive(s.fluid.stiffness, "sph.fluid.stiffness")?;
                if s.fill.is_empty() {
                    return Err("[sph] needs at least one [[sph.fill]] region".into());
                }
                Ok(())
            }
            (None, Some(m)) => {
                if m.count == 0 {
                    return Err("metaballs.count must be at least 1".into());
                }
                positive(m.period_min, "metaballs.period_min")?;
                positive(m.period_max, "metaballs.period_max")
            }
            (Some(_), Some(_)) => Err("give either [sph] or [metaballs], not both".into()),
            (None, None) => Err("give an atom source: [sph], [metaballs] or [files]".into()),
        }
    }

    /// Built-in scene names.
    pub fn builtin_names() -> Vec<&'static str> {
        BUILTIN.iter().map(|(n, _)| *n).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_scene_parses() {
        for name in Scene::builtin_names() {
            let s = Scene::load(name).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(s.name, name);
        }
    }

    #[test]
    fn unknown_key_names_the_place() {
        let src = BUILTIN[0].1.replace("iso =", "isolevel =");
        let e = Scene::parse(&src, "test.toml").expect_err("must fail").to_string();
        assert!(e.contains("test.toml") && e.contains("line") && e.contains("isolevel"), "{e}");
        // The line named is the one that holds the unknown key.
        let line = src.lines().position(|l| l.contains("isolevel")).expect("the edited line") + 1;
        assert!(e.contains(&format!("line {line}")), "{e} (expected line {line})");
    }

    #[test]
    fn unknown_scene_is_a_clear_error() {
        let e = Scene::load("no-such-scene").expect_err("must fail").to_string();
        assert!(e.contains("no-such-scene") && e.contains("glass"), "{e}");
    }
}

/// The error for a frame whose particles spread too far to sample: it names the point farthest
/// from the median position (usually a corrupted coordinate, or a particle that flew off).
fn spread_error(path: &Path, pos: &[DVec3], spacing: f64, nodes: f64) -> SceneError {
    let median = |axis: usize| {
        let mut v: Vec<f64> = pos.iter().map(|p| p[axis]).collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let m = DVec3::new(median(0), median(1), median(2));
    let (k, far) = pos
        .iter()
        .enumerate()
        .map(|(k, p)| (k, (*p - m).length()))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((0, 0.0));
    SceneError::Invalid {
        origin: path.display().to_string(),
        message: format!(
            "the particles spread over {nodes:.3e} cells of a quarter smoothing length (at most \
             {:.0e}): point {k} lies {far:.4e} from the median position, {:.1e} particle spacings",
            crate::quality::isosurface::MAX_GRID_NODES,
            far / spacing
        ),
    }
}

/// The most surface particles a scene may ask for (about 4 GiB of CPU state).
pub const MAX_PARTICLES: usize = 1 << 24;
/// The most atoms a scene may make.
pub const MAX_ATOMS: usize = 1 << 24;

/// The first number in `v` (a table, walked in key order) that is not finite, with its key.
fn non_finite(v: &toml::Value, key: String) -> Option<(String, f64)> {
    match v {
        toml::Value::Float(f) if !f.is_finite() => Some((key, *f)),
        toml::Value::Table(t) => t.iter().find_map(|(k, v)| {
            non_finite(v, if key.is_empty() { k.clone() } else { format!("{key}.{k}") })
        }),
        toml::Value::Array(a) => {
            a.iter().enumerate().find_map(|(i, v)| non_finite(v, format!("{key}[{i}]")))
        }
        _ => None,
    }
}

/// The line of `src` that sets the key a validation message starts with (`table.key`, or
/// `key` at the top), found by scanning the table headers and `key =` lines.
fn key_line(src: &str, message: &str) -> Option<usize> {
    let path = message.split_whitespace().next()?.split('[').next()?;
    let (table, key) = path.rsplit_once('.').unwrap_or(("", path));
    let mut current = String::new();
    for (k, line) in src.lines().enumerate() {
        let t = line.trim();
        if let Some(h) = t.strip_prefix('[') {
            current = h.trim_start_matches('[').trim_end_matches(']').trim().to_string();
            continue;
        }
        let name = t.split('=').next().unwrap_or("").trim();
        let full = if current.is_empty() { name.to_string() } else { format!("{current}.{name}") };
        if t.contains('=') && (full == path || (current == table && name == key)) {
            return Some(k + 1);
        }
    }
    None
}
