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
use crate::source::pbf::PbfParams;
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

/// The built-in scenes at scale (position-based fluids with 210k–1.3M atoms, for the GPU path
/// on a real GPU): loadable by name like [`BUILTIN`], but not among the scenes that the tests
/// run in full ([`Scene::builtin_names`]); [`Scene::large_names`] lists them.
pub const LARGE: [(&str, &str); 4] = [
    ("dam-break-large", include_str!("../scenes/dam-break-large.toml")),
    ("drop-pool", include_str!("../scenes/drop-pool.toml")),
    ("double-dam-break", include_str!("../scenes/double-dam-break.toml")),
    ("dam-break-1m", include_str!("../scenes/dam-break-1m.toml")),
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
    BUILTIN.iter().chain(&LARGE).map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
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

    /// The region's bounding box.
    pub fn bounds(&self) -> (DVec3, DVec3) {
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
    /// Which solver moves the atoms: `muller` (the default; Müller et al. 2003, CPU only) or
    /// `pbf` (position-based fluids, on the CPU and on the GPU; see `source::pbf`).
    #[serde(default)]
    pub solver: Solver,
    pub fluid: SphParams,
    /// The `pbf` solver's own parameters.
    #[serde(default)]
    pub pbf: PbfParams,
    pub container: Container,
    pub fill: Vec<Fill>,
}

/// The fluid solver of an `[sph]` scene.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Solver {
    #[default]
    Muller,
    Pbf,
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
    /// How the files' coordinates map to the scene's ([`Units::for_frame`] chooses it).
    #[serde(default)]
    pub units: Units,
}

/// How a sequence's coordinates map to the scene's: `x = (x_file − origin) · scale`, velocities
/// `v = v_file · scale`. The identity for data within 2¹² atom spacings of the origin whose
/// spacing is between 2⁻¹² and 2⁵ (all the repository's sequences); otherwise the first frame's
/// bounding-box centre is taken as the origin and `scale` is the power of two that brings the
/// spacing near 1/32, so that the GPU path's f32 positions and kernel constants hold the data as
/// they hold those sequences. Before this map (2026-12-24, lavapipe) a 20 × 20 × 20 block at
/// spacing 2·10⁻⁸ or 2·10⁴ lost every particle on the GPU path, 0.4 m of fluid 10⁶ m from the
/// origin was 99.96 % bare, and the CPU reference lost 98 % of its particles at spacing 2·10⁻¹⁷.
/// A power of two scales exactly: the metrics, which are in units of h_a or relative, do not
/// move. What the run reports or writes (h_a, the area, exported points) is in the files' units;
/// `--eye`/`--target` are read in them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Units {
    pub origin: [f64; 3],
    pub scale: f64,
}

impl Default for Units {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Units {
    pub const IDENTITY: Self = Self { origin: [0.0; 3], scale: 1.0 };

    /// The map for a sequence whose first frame holds `pos` with atom spacing `spacing` (in the
    /// files' units; see the type's docs).
    pub fn for_frame(pos: &[DVec3], spacing: f64) -> Self {
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for p in pos {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        let centre = 0.5 * (lo + hi);
        let origin = if centre.is_finite() && centre.abs().max_element() > 4096.0 * spacing {
            centre.to_array()
        } else {
            [0.0; 3]
        };
        let scale = if (2f64.powi(-12)..=32.0).contains(&spacing) || !(spacing > 0.0) {
            1.0
        } else {
            2f64.powi(-(spacing.log2().round() as i32) - 5)
        };
        Self { origin, scale }
    }

    pub fn is_identity(&self) -> bool {
        *self == Self::IDENTITY
    }

    /// A point of the files in the scene's coordinates.
    pub fn point(&self, x: DVec3) -> DVec3 {
        (x - DVec3::from_array(self.origin)) * self.scale
    }

    /// A velocity (or any difference of points) of the files in the scene's units.
    pub fn vector(&self, v: DVec3) -> DVec3 {
        v * self.scale
    }

    /// Points and velocities of the files, in place, in the scene's coordinates (nothing to do
    /// for the identity).
    pub fn to_scene(&self, points: &mut [DVec3], velocities: &mut [DVec3]) {
        if !self.is_identity() {
            points.iter_mut().for_each(|p| *p = self.point(*p));
            velocities.iter_mut().for_each(|v| *v = self.vector(*v));
        }
    }

    /// A velocity (or any difference of points) of the scene in the files' units.
    pub fn file_vector(&self, v: DVec3) -> DVec3 {
        v / self.scale
    }

    /// A point of the scene in the files' coordinates.
    pub fn file_point(&self, x: DVec3) -> DVec3 {
        x / self.scale + DVec3::from_array(self.origin)
    }

    /// A quantity of the scene with the dimension length^`power`, in the files' units.
    pub fn file_measure(&self, q: f64, power: i32) -> f64 {
        q / self.scale.powi(power)
    }
}

fn default_dt() -> f64 {
    0.01
}

/// The atoms of the bulk, for [`atom_spacing`]: those whose SPH number density is at least
/// [`BULK_DENSITY_FRACTION`] × its [`BULK_DENSITY_QUANTILE`] quantile (atoms near the surface are
/// short of neighbours); the bulk's density is their median. In an SPH fluid the bulk's density
/// varies by 1–2 % and the median is within 1 % of the quantile; where it is noisy (a lattice
/// with each point moved at random), the quantile alone was 15 % high.
pub const BULK_DENSITY_QUANTILE: f64 = 0.9;
/// See [`BULK_DENSITY_QUANTILE`].
pub const BULK_DENSITY_FRACTION: f64 = 0.8;

/// The atom spacing d_a of a set of particles (the first frame of a sequence): the larger of
/// their median nearest-neighbour distance d_nn and n^(−1/3), with n the bulk's number density
/// ([`BULK_DENSITY_QUANTILE`]) of the atoms' Σ_j W(x_i − x_j) (Poly6 of radius 2 d, the atom
/// itself included, with d = d_nn and then d = the first estimate: a kernel of 2 d_nn holds too
/// few atoms where d_nn is far below the spacing). Zero where the points coincide (d_nn = 0).
///
/// Both agree on a lattice, as SPlisHSPlasH's first frame is (there n^(−1/3) is 0.3 % short of
/// the lattice spacing, the kernel sum's discretisation, and d_nn is exact). In a disordered
/// fluid, any later frame or splashsurf's samples, d_nn is only 0.86–0.88 of n^(−1/3): with
/// s_a = d_nn³ the bulk's F was 0.63–0.68 instead of 1 (frames 26–51 of the r0.01 dam break,
/// splashsurf's dam break 0.61, its double dam break 0.53), barely above iso 0.5, and a start
/// there gave a ragged surface with persistent thin holes (frames 40–51: mean holes 0.16 %,
/// where the sequence played from its lattice frame had 0.04 % at the same instants).
pub fn atom_spacing(pos: &[DVec3]) -> f64 {
    use rayon::prelude::*;
    if pos.len() < 2 {
        return 0.0;
    }
    let d_nn = median_nearest_distance(pos);
    if !(d_nn > 0.0 && d_nn.is_finite()) {
        return d_nn;
    }
    // The density's kernel radius is 2 spacings; d_nn can be far below the spacing, so the
    // estimate is taken twice, the second time with the radius the first gave.
    let mut d = d_nn;
    for _ in 0..2 {
        let h = 2.0 * d;
        let kernel = crate::kernels::Poly6::new(h);
        let grid = crate::grid::PointGrid::build(pos, h);
        let mut n: Vec<f64> = pos
            .par_iter()
            .map(|&x| {
                let mut sum = 0.0;
                grid.for_each_within(x, h, |_, _, d2| sum += kernel.value_r2(d2));
                sum
            })
            .collect();
        n.sort_by(f64::total_cmp);
        let high = n[((n.len() - 1) as f64 * BULK_DENSITY_QUANTILE) as usize];
        let first = n.partition_point(|&x| x < BULK_DENSITY_FRACTION * high);
        let bulk = n[first + (n.len() - first) / 2];
        d = d_nn.max(bulk.powf(-1.0 / 3.0));
    }
    d
}

/// The median over the points (at least two) of the distance to their nearest other point.
fn median_nearest_distance(pos: &[DVec3]) -> f64 {
    use rayon::prelude::*;
    let grid = crate::grid::PointGrid::build(pos, 1e-3);
    let mut nn: Vec<f64> = (0..pos.len())
        .into_par_iter()
        .filter_map(|i| grid.nearest(pos[i], Some(i)).map(|(_, d)| d))
        .collect();
    nn.sort_by(f64::total_cmp);
    nn[nn.len() / 2]
}

impl Scene {
    /// An `[sph]` scene made coarser to hold about `atoms` atoms (never finer): every length of
    /// the fluid's lattice, the field (h_a; s_a as its cube) and the surface spacing × f, the
    /// surface count ÷ f², so that the picture and the relations between the scales stay; the
    /// container, the fills and the camera stay. Returns the scene and f (1 for other scenes).
    pub fn coarsened(mut self, atoms: f64) -> (Self, f64) {
        let Some(sph) = self.sph.as_mut() else { return (self, 1.0) };
        let d = sph.fluid.spacing;
        let volume: f64 = sph
            .fill
            .iter()
            .map(|f| {
                let (lo, hi) = f.bounds();
                (hi - lo).element_product()
            })
            .sum();
        let f = (volume / d.powi(3) / atoms.max(1.0)).cbrt().max(1.0);
        sph.fluid.spacing *= f;
        self.field.h_a *= f;
        self.field.s_a *= f.powi(3);
        self.surface.spacing *= f;
        self.surface.count = ((self.surface.count as f64 / (f * f)) as usize).max(256);
        (self, f)
    }

    /// A built-in scene by name, or a scene file by path.
    pub fn load(name_or_path: &str) -> Result<Self, SceneError> {
        if let Some((_, src)) = BUILTIN.iter().chain(&LARGE).find(|(n, _)| *n == name_or_path) {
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

    /// How the files' coordinates map to this scene's (the identity for a scene without files).
    pub fn units(&self) -> Units {
        self.files.as_ref().map_or(Units::IDENTITY, |f| f.units)
    }

    /// A scene over particle files with settings derived from the data: the atom spacing d_a of
    /// the first frame ([`atom_spacing`]: its median nearest-neighbour distance, or the spacing
    /// of its bulk's number density where that is larger, as in any frame but a lattice);
    /// h_a = `smoothing` · d_a, s_a = d_a³ (so F ≈ 1 inside the fluid) and iso = 0.5. The
    /// `count` surface particles get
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
        let d_file = atom_spacing(&frame.positions);
        if !(d_file > 0.0) {
            return Err(invalid("particles coincide: the median neighbour distance is 0".into()));
        }
        let units = Units::for_frame(&frame.positions, d_file);
        let d_a = d_file * units.scale;
        let field = FieldParams { h_a: smoothing * d_a, s_a: d_a.powi(3), iso: 0.5 };
        let samples = paths.len().min(8);
        let mut area: f64 = 0.0;
        let mut first_positions = Some(frame.positions);
        for k in 0..samples {
            let path = &paths[k * (paths.len() - 1) / (samples - 1).max(1)];
            let mut pos = match first_positions.take() {
                Some(p) => p,
                None => crate::formats::read(path)?.positions,
            };
            units.to_scene(&mut pos, &mut []);
            let atoms = Atoms { vel: vec![DVec3::ZERO; pos.len()], pos };
            let cell = 0.25 * field.h_a;
            let nodes = crate::quality::isosurface::grid_nodes(&atoms, field, cell);
            if !(nodes <= crate::quality::isosurface::MAX_GRID_NODES) {
                return Err(spread_error(path, &atoms.pos, d_a, nodes, units));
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
            files: Some(FilesSpec { paths, fps, units }),
        };
        // h_a, s_a, iso and the spacing come from the data, in its units: no absolute range.
        scene.validate_except(DERIVED).map_err(invalid)?;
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
        self.validate_except(&[])
    }

    /// [`Self::validate`] with the numbers at the paths in `exempt` only required to be finite
    /// (and positive where the field needs them so).
    fn validate_except(&self, exempt: &[&str]) -> Result<(), String> {
        // Every number finite (a NaN viscosity, gravity or box would poison every step).
        // Then every number within its range (RANGES), and every number has one.
        if let Ok(value) = toml::Value::try_from(self) {
            if let Some((key, v)) = non_finite(&value, String::new()) {
                return Err(format!("{key} must be a finite number, got {v}"));
            }
            out_of_range(&value, String::new(), String::new(), exempt)?;
        }
        let ordered = |lo: f64, hi: f64, what: &str| {
            if lo < hi {
                Ok(())
            } else {
                Err(format!("{what} must be above the lower bound {lo}, got {hi}"))
            }
        };
        if let Some(g) = &self.glass {
            ordered(g.bottom, g.top, "glass.top")?;
        }
        if let Some(c) = &self.camera {
            let (eye, target) = (DVec3::from(c.eye), DVec3::from(c.target));
            if !((eye - target).length() > 1e-9) {
                return Err(format!("camera.target must differ from camera.eye, got {target}"));
            }
        }
        if let Some(m) = &self.metaballs {
            // A flat box (min = max on an axis) and equal periods are fine.
            for k in 0..3 {
                if m.min[k] > m.max[k] {
                    return Err(format!(
                        "metaballs.max[{k}] must be at least metaballs.min[{k}] = {}, got {}",
                        m.min[k], m.max[k]
                    ));
                }
            }
            if m.period_min > m.period_max {
                return Err(format!(
                    "metaballs.period_max must be at least period_min = {}, got {}",
                    m.period_min, m.period_max
                ));
            }
        }
        if let Some(sph) = &self.sph {
            match sph.container {
                Container::Box { min, max } => {
                    for k in 0..3 {
                        ordered(min[k], max[k], &format!("sph.container.max[{k}]"))?;
                    }
                }
                Container::Cylinder { bottom, top: Some(top), .. } => {
                    ordered(bottom, top, "sph.container.top")?
                }
                _ => {}
            }
            for (i, f) in sph.fill.iter().enumerate() {
                match *f {
                    Fill::Box { min, max, .. } => {
                        for k in 0..3 {
                            ordered(min[k], max[k], &format!("sph.fill[{i}].max[{k}]"))?;
                        }
                    }
                    Fill::Cylinder { bottom, top, .. } => {
                        ordered(bottom, top, &format!("sph.fill[{i}].top"))?
                    }
                    Fill::Sphere { .. } => {}
                }
            }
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
        if let Some(f) = &self.files {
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
                if s.fill.is_empty() {
                    return Err("[sph] needs at least one [[sph.fill]] region".into());
                }
                if s.solver == Solver::Muller && !(s.fluid.stiffness > 0.0) {
                    return Err("sph.fluid.stiffness must be above 0 for the muller solver (the default; solver = \"pbf\" needs none)".into());
                }
                Ok(())
            }
            (None, Some(_)) => Ok(()),
            (Some(_), Some(_)) => Err("give either [sph] or [metaballs], not both".into()),
            (None, None) => Err("give an atom source: [sph], [metaballs] or [files]".into()),
        }
    }

    /// Built-in scene names.
    pub fn builtin_names() -> Vec<&'static str> {
        BUILTIN.iter().map(|(n, _)| *n).collect()
    }

    /// The built-in scenes at scale ([`LARGE`]).
    pub fn large_names() -> Vec<&'static str> {
        LARGE.iter().map(|(n, _)| *n).collect()
    }
}

/// The error for a frame whose particles spread too far to sample: it names the point farthest
/// from the median position (usually a corrupted coordinate, or a particle that flew off).
/// `pos` and `spacing` in the scene's coordinates; the message gives the distance in the
/// files' (`units`).
pub(crate) fn spread_error(
    path: &Path,
    pos: &[DVec3],
    spacing: f64,
    nodes: f64,
    units: Units,
) -> SceneError {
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
             {:.0e}): point {k} lies {:.4e} from the median position, {:.1e} particle spacings",
            crate::quality::isosurface::MAX_GRID_NODES,
            units.file_measure(far, 1),
            far / spacing
        ),
    }
}

/// The most surface particles a scene may ask for (about 4 GiB of CPU state).
pub const MAX_PARTICLES: usize = 1 << 24;
/// The most atoms a scene may make.
pub const MAX_ATOMS: usize = 1 << 24;

/// What `Scene::from_files` derives from the data, in the data's units (any: the readers take
/// coordinates up to ±1e9): these need only be positive and finite there.
const DERIVED: &[&str] = &["field.h_a", "field.s_a", "field.iso", "surface.spacing"];

/// A coordinate a scene may give, in metres (`MAX_COORDINATE` of the readers is wider: files
/// come in any unit, scenes are written for this program).
const COORD: f64 = 1e6;
/// A speed or an acceleration a scene may give (m/s, m/s², rad/s).
const SPEED: f64 = 1e4;

/// The range of every number a scene may set, by its path in the scene (`[]`: any index).
/// `validate` refuses a value outside its range, and a number that has no entry, with the
/// file and the line; a test checks that every number of every built-in scene is listed and
/// that a value just outside each range is refused at the line that sets it.
const RANGES: &[(&str, f64, f64)] = &[
    ("dt", 1e-6, 1.0),
    ("seed", 0.0, u32::MAX as f64),
    ("field.h_a", 1e-9, 1e9),
    ("field.s_a", 1e-30, 1e30),
    ("field.iso", 1e-12, 1e12),
    ("surface.count", 1.0, MAX_PARTICLES as f64),
    ("surface.budget", 0.0, MAX_PARTICLES as f64),
    ("surface.spacing", 1e-10, 1e9),
    ("surface.h_p_factor", 0.1, 100.0),
    ("surface.repulsion", 0.0, 1e6),
    ("surface.damping", 0.0, 1e6),
    ("surface.feedback", 0.0, 1e6),
    ("surface.dispersion_interval", 1e-6, 1e6),
    ("surface.threshold_scale", 0.0, 1e3),
    ("surface.splat_factor", 1e-3, 100.0),
    ("surface.max_step", 1e-6, 100.0),
    ("surface.rescue_distance", 0.0, 1e3),
    ("surface.atom_travel", 1e-3, 100.0),
    ("surface.fill_interval", 0.0, 1e6),
    ("surface.settle", 0.0, 10.0),
    ("surface.catch_up", 0.0, 64.0),
    ("surface.fate_interval", 0.0, 10.0),
    ("camera.eye[]", -COORD, COORD),
    ("camera.target[]", -COORD, COORD),
    ("camera.fov_y_degrees", 1.0, 179.0),
    ("glass.centre[]", -COORD, COORD),
    ("glass.radius", 1e-6, COORD),
    ("glass.bottom", -COORD, COORD),
    ("glass.top", -COORD, COORD),
    ("glass.thickness", 1e-6, COORD),
    ("sph.fluid.spacing", 1e-9, 1e9),
    ("sph.fluid.smoothing", 0.5, 10.0),
    ("sph.fluid.rest_density", 1e-3, 1e6),
    ("sph.fluid.stiffness", 0.0, 1e8),
    ("sph.fluid.viscosity", 0.0, 1e6),
    ("sph.fluid.artificial_viscosity", 0.0, 1e3),
    ("sph.fluid.negative_pressure", 0.0, 1.0),
    ("sph.fluid.gravity[]", -SPEED, SPEED),
    ("sph.fluid.restitution", 0.0, 1.0),
    ("sph.fluid.attractors[].centre[]", -COORD, COORD),
    ("sph.fluid.attractors[].strength", 0.0, 1e6),
    ("sph.fluid.attractors[].axis[]", -COORD, COORD),
    ("sph.fluid.attractors[].amplitude", 0.0, COORD),
    ("sph.fluid.attractors[].period", 1e-6, 1e6),
    ("sph.pbf.iterations", 1.0, 100.0),
    ("sph.pbf.substep", 1e-6, 1.0),
    ("sph.pbf.cfl", 0.01, 10.0),
    ("sph.pbf.depth_cfl", 0.0, 10.0),
    ("sph.pbf.relaxation", 1e-9, 1e3),
    ("sph.pbf.xsph", 0.0, 1.0),
    ("sph.pbf.tensile_k", 0.0, 10.0),
    ("sph.pbf.tensile_dq", 0.01, 0.99),
    ("sph.pbf.tensile_n", 1.0, 16.0),
    ("sph.container.min[]", -COORD, COORD),
    ("sph.container.max[]", -COORD, COORD),
    ("sph.container.centre[]", -COORD, COORD),
    ("sph.container.radius", 1e-6, COORD),
    ("sph.container.bottom", -COORD, COORD),
    ("sph.container.top", -COORD, COORD),
    ("sph.fill[].min[]", -COORD, COORD),
    ("sph.fill[].max[]", -COORD, COORD),
    ("sph.fill[].centre[]", -COORD, COORD),
    ("sph.fill[].radius", 1e-6, COORD),
    ("sph.fill[].bottom", -COORD, COORD),
    ("sph.fill[].top", -COORD, COORD),
    ("sph.fill[].velocity[]", -SPEED, SPEED),
    ("sph.fill[].spin[]", -SPEED, SPEED),
    ("metaballs.count", 1.0, MAX_ATOMS as f64),
    ("metaballs.min[]", -COORD, COORD),
    ("metaballs.max[]", -COORD, COORD),
    ("metaballs.period_min", 1e-3, 1e6),
    ("metaballs.period_max", 1e-3, 1e6),
    ("files.fps", 1e-3, 1e6),
    // `Units`: an origin where the readers take coordinates (±1e9), a scale for spacings from
    // far below to far above any data's.
    ("files.units.origin[]", -1e9, 1e9),
    ("files.units.scale", 1e-40, 1e40),
];

/// The first number in `v` (at `key`; `generic` is the same path with `[]` for indices) that is
/// outside its range in [`RANGES`] or has none, as the message `validate` gives.
fn out_of_range(
    v: &toml::Value,
    key: String,
    generic: String,
    exempt: &[&str],
) -> Result<(), String> {
    let join = |a: &str, b: &str| if a.is_empty() { b.to_string() } else { format!("{a}.{b}") };
    let number = match v {
        toml::Value::Float(f) => *f,
        toml::Value::Integer(i) => *i as f64,
        toml::Value::Table(t) => {
            return t
                .iter()
                .try_for_each(|(k, v)| out_of_range(v, join(&key, k), join(&generic, k), exempt))
        }
        toml::Value::Array(a) => {
            return (a.iter().enumerate()).try_for_each(|(i, v)| {
                out_of_range(v, format!("{key}[{i}]"), format!("{generic}[]"), exempt)
            })
        }
        _ => return Ok(()),
    };
    if exempt.contains(&generic.as_str()) {
        return if number > 0.0 && number.is_finite() {
            Ok(())
        } else {
            Err(format!("{key} must be a positive number, got {number}"))
        };
    }
    match RANGES.iter().find(|(path, _, _)| *path == generic) {
        Some(&(_, lo, hi)) if (lo..=hi).contains(&number) => Ok(()),
        Some(&(_, lo, hi)) => Err(format!("{key} must be within {lo:e}..{hi:e}, got {number}")),
        None => Err(format!("{key} is not a setting this program knows a range for")),
    }
}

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

/// The line of `src` that sets the key a validation message starts with (`table.key`,
/// `table.array[2].key`, `key[1]`, or `key` at the top), found by scanning the table headers
/// (`[[array]]` headers counted) and `key =` lines. A path that no line sets is shortened from
/// its end (`a.b[0].c` → `a.b[0]` → `a.b`), which finds the line of an inline array or table.
fn key_line(src: &str, message: &str) -> Option<usize> {
    let mut path = message.split_whitespace().next()?.trim_end_matches(':').to_string();
    loop {
        if let Some(line) = line_setting(src, &path) {
            return Some(line);
        }
        let cut = path.rfind(['.', '['])?;
        path.truncate(cut);
    }
}

/// The line of `src` whose key, under its table header, is `path` exactly.
fn line_setting(src: &str, path: &str) -> Option<usize> {
    let mut current = String::new();
    let mut arrays: std::collections::HashMap<String, usize> = Default::default();
    for (k, line) in src.lines().enumerate() {
        let t = line.split('#').next().unwrap_or("").trim();
        if let Some(h) = t.strip_prefix("[[") {
            let name = h.trim_end_matches(']').trim().to_string();
            let n = arrays.entry(name.clone()).or_insert(0);
            current = format!("{name}[{n}]");
            *n += 1;
            continue;
        }
        if let Some(h) = t.strip_prefix('[') {
            current = h.trim_end_matches(']').trim().to_string();
            continue;
        }
        let Some((name, _)) = t.split_once('=') else { continue };
        let name = name.trim().trim_matches('"');
        let full = if current.is_empty() { name.to_string() } else { format!("{current}.{name}") };
        if full == path {
            return Some(k + 1);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scene with the settings no built-in scene has: a glass, a box container, box and
    /// cylinder fills, every surface setting.
    const EVERY_SETTING: &str = r#"
name = "every"
description = "every setting"
dt = 0.01
seed = 3
[field]
h_a = 0.05
s_a = 1.5625e-5
iso = 0.5
[surface]
count = 2000
budget = 8000
spacing = 0.01
h_p_factor = 2.0
repulsion = 40.0
damping = 20.0
feedback = 40.0
dispersion_interval = 0.1
threshold_scale = 1.0
splat_factor = 1.0
max_step = 0.25
rescue_distance = 0.5
atom_travel = 0.25
fill_interval = 0.5
settle = 0.1
fate_interval = 0.02
[camera]
eye = [1.0, 1.0, 1.0]
target = [0.0, 0.0, 0.0]
fov_y_degrees = 40.0
[glass]
centre = [0.0, 0.0]
radius = 0.3
bottom = 0.0
top = 0.4
thickness = 0.005
[sph.fluid]
spacing = 0.025
smoothing = 2.0
rest_density = 1000.0
stiffness = 30.0
viscosity = 0.5
artificial_viscosity = 0.5
negative_pressure = 0.1
gravity = [0.0, -9.81, 0.0]
restitution = 0.3
[[sph.fluid.attractors]]
centre = [0.0, 0.0, 0.0]
strength = 1.0
axis = [1.0, 0.0, 0.0]
amplitude = 0.1
period = 2.0
[sph.container]
kind = "box"
min = [-0.5, 0.0, -0.5]
max = [0.5, 1.0, 0.5]
[[sph.fill]]
shape = "box"
min = [-0.2, 0.0, -0.2]
max = [0.0, 0.2, 0.0]
velocity = [0.1, 0.0, 0.0]
[[sph.fill]]
shape = "cylinder"
centre = [0.2, 0.2]
radius = 0.1
bottom = 0.0
top = 0.2
[[sph.fill]]
shape = "sphere"
centre = [0.0, 0.5, 0.0]
radius = 0.1
spin = [0.0, 1.0, 0.0]
"#;

    /// The numbers of `v` with their paths (indices as `[i]`) and generic paths (`[]`).
    fn numbers(v: &toml::Value, key: String, generic: String, out: &mut Vec<(String, String)>) {
        let join = |a: &str, b: &str| if a.is_empty() { b.to_string() } else { format!("{a}.{b}") };
        match v {
            toml::Value::Float(_) | toml::Value::Integer(_) => out.push((key, generic)),
            toml::Value::Table(t) => {
                t.iter().for_each(|(k, v)| numbers(v, join(&key, k), join(&generic, k), out))
            }
            toml::Value::Array(a) => a
                .iter()
                .enumerate()
                .for_each(|(i, v)| numbers(v, format!("{key}[{i}]"), format!("{generic}[]"), out)),
            _ => {}
        }
    }

    /// The steps of a path `a.b[2].c`: each key, with its index where it has one.
    fn parts(key: &str) -> impl Iterator<Item = (&str, Option<usize>)> {
        key.split('.').map(|part| match part.split_once('[') {
            Some((n, i)) => (n, Some(i.trim_end_matches(']').parse::<usize>().expect("index"))),
            None => (part, None),
        })
    }

    fn set(v: &mut toml::Value, key: &str, to: toml::Value) {
        let mut at = v;
        for (name, index) in parts(key) {
            at = at.get_mut(name).expect("a key of the scene");
            if let Some(i) = index {
                at = at.get_mut(i).expect("an index of the array");
            }
        }
        *at = to;
    }

    /// Every number of every built-in scene and of [`EVERY_SETTING`] has a range, every range
    /// is used, and a value just outside each end of it is refused with the line that sets it.
    #[test]
    fn every_number_is_range_checked_at_its_line() {
        let mut sources: Vec<(String, String)> =
            BUILTIN.iter().chain(&LARGE).map(|(n, src)| (n.to_string(), src.to_string())).collect();
        sources.push(("every".into(), EVERY_SETTING.into()));
        let files =
            "name = \"f\"\ndescription = \"d\"\ndt = 0.01\n[field]\nh_a = 0.1\ns_a = 0.001\n\
                     iso = 0.5\n[surface]\ncount = 100\nspacing = 0.01\n[files]\n\
                     paths = [\"a.vtk\"]\nfps = 25.0\n";
        sources.push(("files".into(), files.into()));
        let mut used = std::collections::BTreeSet::new();
        let mut cases = 0;
        for (name, src) in &sources {
            let scene = Scene::parse(src, name).unwrap_or_else(|e| panic!("{e}"));
            // One key per line, arrays inline: the line that sets a key is easy to tell.
            let value = toml::Value::try_from(&scene).expect("a scene serialises");
            let mut all = Vec::new();
            numbers(&value, String::new(), String::new(), &mut all);
            for (key, generic) in all {
                let &(_, lo, hi) = (RANGES.iter().find(|(p, _, _)| *p == generic))
                    .unwrap_or_else(|| panic!("{name}: {key} has no range"));
                used.insert(generic.clone());
                let integer = matches!(value_at(&value, &key), toml::Value::Integer(_));
                for bad in
                    [if lo > 0.0 { lo * 0.5 } else { lo - 1.0 - lo.abs() }, hi + 1.0 + hi.abs()]
                {
                    let mut edited = value.clone();
                    let to = if integer {
                        toml::Value::Integer(bad.clamp(-9e18, 9e18) as i64)
                    } else {
                        toml::Value::Float(bad)
                    };
                    set(&mut edited, &key, to);
                    let text = toml::to_string(&edited).expect("serialise");
                    let e =
                        Scene::parse(&text, "s.toml").expect_err(&format!("{name}: {key} = {bad}"));
                    let e = e.to_string();
                    let leaf =
                        key.rsplit('.').next().unwrap_or(&key).split('[').next().unwrap_or("");
                    let line = text.lines().enumerate().position(|(_, l)| {
                        l.trim_start().starts_with(&format!("{leaf} ="))
                            || l.trim_start().starts_with(&format!("{leaf}="))
                    });
                    assert!(line.is_some(), "{name}: no line sets {key}");
                    // The line named sets the key: the number's own leaf name is on it.
                    let named = e
                        .split("line ")
                        .nth(1)
                        .and_then(|r| r.split([':', ',']).next())
                        .and_then(|n| n.trim().parse::<usize>().ok())
                        .unwrap_or_else(|| panic!("{name}: {key} = {bad}: no line in {e:?}"));
                    let that = text.lines().nth(named - 1).unwrap_or("");
                    assert!(
                        that.contains(leaf),
                        "{name}: {key} = {bad}: line {named} is {that:?}: {e}"
                    );
                    cases += 1;
                }
            }
        }
        let unused: Vec<_> = RANGES.iter().filter(|(p, _, _)| !used.contains(*p)).collect();
        assert!(unused.is_empty(), "ranges no scene exercises: {unused:?}");
        assert!(cases > 200, "{cases}");
    }

    fn value_at<'a>(v: &'a toml::Value, key: &str) -> &'a toml::Value {
        let mut at = v;
        for (name, index) in parts(key) {
            at = &at[name];
            if let Some(i) = index {
                at = &at[i];
            }
        }
        at
    }

    /// A lattice's spacing is its nearest-neighbour distance; a disordered set of the same number
    /// density (the lattice with each point moved up to 0.3 spacings along each axis, whose
    /// nearest neighbours are far closer) gets the same spacing from its density, within 2 %.
    #[test]
    fn the_atom_spacing_follows_the_number_density_not_the_nearest_neighbour() {
        let d = 0.02;
        let lattice: Vec<DVec3> = (0..24 * 24 * 24)
            .map(|k| DVec3::new((k % 24) as f64, ((k / 24) % 24) as f64, (k / 576) as f64) * d)
            .collect();
        assert!((atom_spacing(&lattice) / d - 1.0).abs() < 1e-9, "{}", atom_spacing(&lattice));
        let seed = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(1, |t| t.subsec_nanos());
        let jitter =
            |k: usize, axis: u32| 0.6 * d * (crate::rng::uniform(seed, axis, k as u32) - 0.5);
        let disordered: Vec<DVec3> = lattice
            .iter()
            .enumerate()
            .map(|(k, &p)| p + DVec3::new(jitter(k, 0), jitter(k, 1), jitter(k, 2)))
            .collect();
        let d_nn = median_nearest_distance(&disordered);
        assert!(d_nn < 0.9 * d, "seed {seed}: the median nearest neighbour {d_nn}");
        let s = atom_spacing(&disordered);
        assert!((s / d - 1.0).abs() < 0.02, "seed {seed}: spacing {s} for a lattice of {d}");
        assert_eq!(atom_spacing(&lattice[..1]), 0.0);
        assert_eq!(atom_spacing(&[DVec3::ONE; 4]), 0.0);
    }

    #[test]
    fn every_builtin_scene_parses() {
        for name in Scene::builtin_names().into_iter().chain(Scene::large_names()) {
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

    /// `Units::for_frame`: the identity for data like the repository's (spacings 0.04–0.06 m,
    /// within a few metres of the origin) and for millimetre-scale spacings; otherwise an exact
    /// power of two that brings the spacing to within a factor √2 of 1/32, and the box's centre
    /// as the origin once the data lies more than 4,096 spacings out; points and vectors go
    /// there and back.
    #[test]
    fn units_are_the_identity_for_ordinary_data_and_powers_of_two_otherwise() {
        let cube = |spacing: f64, at: DVec3| -> Vec<DVec3> {
            (0..512)
                .map(|k| {
                    at + DVec3::new((k % 8) as f64, (k / 8 % 8) as f64, (k / 64) as f64) * spacing
                })
                .collect()
        };
        for (spacing, at) in [
            (0.04, DVec3::new(-1.5, 0.05, 0.0)),
            (0.06, DVec3::ZERO),
            (0.001, DVec3::ONE),
            (30.0, DVec3::ZERO),
        ] {
            let u = Units::for_frame(&cube(spacing, at), spacing);
            assert!(u.is_identity(), "spacing {spacing}: {u:?}");
        }
        for spacing in [2e-8, 1e-30, 2e4, 1e8] {
            let u = Units::for_frame(&cube(spacing, DVec3::ZERO), spacing);
            assert_eq!(u.origin, [0.0; 3], "spacing {spacing}");
            let (m, e) = (u.scale.log2().fract(), spacing * u.scale);
            assert!(m == 0.0 && (e / (1.0 / 32.0)).log2().abs() <= 0.5, "spacing {spacing}: {u:?}");
        }
        let far = cube(0.02, DVec3::new(1e4, -3.0, 5.0));
        let u = Units::for_frame(&far, 0.02);
        assert_eq!(u.scale, 1.0);
        assert!(
            (DVec3::from_array(u.origin) - DVec3::new(1e4 + 0.07, -2.93, 5.07)).length() < 1e-9,
            "{u:?}"
        );
        let u = Units { origin: [1e4, -3.0, 5.0], scale: 0.25 };
        let x = DVec3::new(1e4 + 1.0, 1.0, 2.0);
        assert_eq!(u.point(x), DVec3::new(0.25, 1.0, -0.75));
        assert_eq!(u.file_point(u.point(x)), x);
        assert_eq!(u.vector(DVec3::X), DVec3::new(0.25, 0.0, 0.0));
        assert_eq!(u.file_vector(u.vector(DVec3::X)), DVec3::X);
        let (mut p, mut v) = (vec![x], vec![DVec3::X]);
        u.to_scene(&mut p, &mut v);
        assert_eq!((p[0], v[0]), (u.point(x), u.vector(DVec3::X)));
        assert_eq!(u.file_measure(1.0, 2), 16.0);
    }
}
