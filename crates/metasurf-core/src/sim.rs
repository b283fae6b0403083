//! One running scene: the atom source and the surface particles stepped together.
//!
//! How it works: each [`Simulation::step`] advances the atoms by `dt` (SPH substeps or the
//! metaball animation), rebuilds the atom lookup structure over the new atoms (the chapter
//! rebuilds its hash on the CPU every frame) and runs one surface-particle step on that field.

use crate::atoms::{AtomIndex, Atoms};
use crate::field::Field;
use crate::metaballs::Metaballs;
use crate::metrics::{measure, MetricSettings, Metrics};
use crate::scene::{Scene, SceneError};
use crate::sph::SphFluid;
use crate::surface::SurfaceParticles;

/// Where the atoms come from.
#[derive(Debug, Clone)]
pub enum AtomSource {
    Sph(SphFluid),
    Metaballs(Metaballs),
    Frames(FrameSequence),
}

/// Atoms played back from files. Where every frame has the same particles (same count, and the
/// same ids if the files carry an `id` array), positions are interpolated linearly between frames
/// and the velocity is the frame-to-frame difference, so F^q·q̇ and D_env see the motion the
/// surface actually makes; otherwise each frame is held for 1/fps with the file's `velocity`
/// array (or zero). After the last frame the atoms stay, at rest.
#[derive(Debug, Clone)]
pub struct FrameSequence {
    pub frames: Vec<Atoms>,
    pub frame_dt: f64,
    pub interpolate: bool,
    pub time: f64,
    pub atoms: Atoms,
}

impl FrameSequence {
    pub fn read(paths: &[std::path::PathBuf], fps: f64) -> Result<Self, SceneError> {
        let mut frames = Vec::new();
        let mut ids = Vec::new();
        for p in paths {
            let f = crate::formats::read(p)?;
            let vel = f.velocities().unwrap_or_else(|| vec![glam::DVec3::ZERO; f.positions.len()]);
            let mut atoms = Atoms { pos: f.positions.clone(), vel };
            // Sort by id so that particle k is the same particle in every frame.
            if let Some(id) = f.ids() {
                let mut order: Vec<usize> = (0..id.len()).collect();
                order.sort_by_key(|&k| id[k]);
                atoms.pos = order.iter().map(|&k| atoms.pos[k]).collect();
                atoms.vel = order.iter().map(|&k| atoms.vel[k]).collect();
                let mut sorted: Vec<u64> = order.iter().map(|&k| id[k]).collect();
                sorted.dedup();
                ids.push(Some(sorted));
            } else {
                ids.push(None);
            }
            frames.push(atoms);
        }
        let n = frames[0].len();
        let interpolate = frames.iter().all(|f| f.len() == n) && ids.iter().all(|i| *i == ids[0]);
        let mut s =
            Self { frames, frame_dt: 1.0 / fps, interpolate, time: 0.0, atoms: Atoms::default() };
        s.set_time(0.0);
        Ok(s)
    }

    /// Simulated length of the sequence.
    pub fn duration(&self) -> f64 {
        (self.frames.len() - 1) as f64 * self.frame_dt
    }

    pub fn set_time(&mut self, t: f64) {
        self.time = t;
        let last = self.frames.len() - 1;
        let x = (t / self.frame_dt).max(0.0);
        let k = (x.floor() as usize).min(last);
        if k == last {
            self.atoms = self.frames[last].clone();
            self.atoms.vel.iter_mut().for_each(|v| *v = glam::DVec3::ZERO);
        } else if self.interpolate {
            let a = x - k as f64;
            let (p, q) = (&self.frames[k].pos, &self.frames[k + 1].pos);
            self.atoms.pos = p.iter().zip(q).map(|(p, q)| *p + (*q - *p) * a).collect();
            self.atoms.vel = p.iter().zip(q).map(|(p, q)| (*q - *p) / self.frame_dt).collect();
        } else {
            self.atoms = self.frames[k].clone();
        }
    }
}

impl AtomSource {
    pub fn from_scene(scene: &Scene) -> Result<Self, SceneError> {
        if let Some(spec) = &scene.sph {
            let mut atoms = Atoms::default();
            for f in &spec.fill {
                let a = f.atoms(spec.fluid.spacing);
                atoms.pos.extend(a.pos);
                atoms.vel.extend(a.vel);
            }
            if atoms.is_empty() {
                return Err(SceneError::Invalid {
                    origin: scene.name.clone(),
                    message: "the [[sph.fill]] regions hold no lattice point".into(),
                });
            }
            Ok(Self::Sph(SphFluid::new(spec.fluid.clone(), spec.container.clone(), atoms)))
        } else if let Some(m) = &scene.metaballs {
            Ok(Self::Metaballs(Metaballs::new(m.clone(), scene.seed)))
        } else if let Some(f) = &scene.files {
            Ok(Self::Frames(FrameSequence::read(&f.paths, f.fps)?))
        } else {
            Err(SceneError::Invalid {
                origin: scene.name.clone(),
                message: "no atom source".into(),
            })
        }
    }

    pub fn atoms(&self) -> &Atoms {
        match self {
            Self::Sph(s) => &s.atoms,
            Self::Metaballs(m) => &m.atoms,
            Self::Frames(f) => &f.atoms,
        }
    }

    pub fn step(&mut self, dt: f64) {
        match self {
            Self::Sph(s) => s.step(dt),
            Self::Metaballs(m) => m.step(dt),
            Self::Frames(f) => f.set_time(f.time + dt),
        }
    }
}

/// A scene being simulated.
#[derive(Debug, Clone)]
pub struct Simulation {
    pub scene: Scene,
    pub source: AtomSource,
    pub surface: SurfaceParticles,
    pub time: f64,
    pub steps: u64,
    /// Dispersion and rescue moves summed over all steps.
    pub dispersed_total: u64,
    pub rescued_total: u64,
    /// Construction cost of the last atom hash (None for brute force).
    pub last_hash: Option<crate::hash::BuildStats>,
    /// Particles moved by hole filling, summed over all steps.
    pub filled_total: u64,
}

impl Simulation {
    pub fn new(scene: Scene) -> Result<Self, SceneError> {
        let source = AtomSource::from_scene(&scene)?;
        let surface =
            SurfaceParticles::new(scene.surface.clone(), scene.field, source.atoms(), scene.seed);
        Ok(Self {
            scene,
            source,
            surface,
            time: 0.0,
            steps: 0,
            dispersed_total: 0,
            rescued_total: 0,
            last_hash: None,
            filled_total: 0,
        })
    }

    pub fn atoms(&self) -> &Atoms {
        self.source.atoms()
    }

    /// The lookup structure over the current atoms.
    pub fn index(&self) -> AtomIndex {
        AtomIndex::build(self.atoms(), self.scene.field.h_a, self.scene.lookup)
    }

    /// One step from t to t + dt. The surface particles are stepped first, on the field and atom
    /// velocities at t (Eq. 2's F^q·q̇ and D_env predict how the surface moves over dt); then the
    /// atoms advance to t + dt. Stepping the atoms first would leave the particles one step of
    /// surface motion ahead of the field they are measured against.
    pub fn step(&mut self) {
        let dt = self.scene.dt;
        let index = self.index();
        if let AtomIndex::Hash(h) = &index {
            self.last_hash = Some(h.stats);
        }
        let field = Field::new(self.scene.field, &index);
        self.surface.step(&field, dt);
        if self.fill_due() {
            self.filled_total += self.fill_holes(&field) as u64;
        }
        self.dispersed_total += self.surface.last.dispersed as u64;
        self.rescued_total += self.surface.last.rescued as u64;
        self.advance();
    }

    /// Whether a hole-filling pass runs at the end of the current step.
    pub fn fill_due(&self) -> bool {
        let (dt, every) = (self.scene.dt, self.scene.surface.fill_interval);
        every > 0.0 && ((self.time + dt) / every).floor() > (self.time / every).floor()
    }

    /// One hole-filling pass on the current atoms (for surface steppers outside this struct, such
    /// as the GPU solver, which sync `surface` first). Returns how many particles moved.
    pub fn fill_holes_now(&mut self) -> usize {
        let index = self.index();
        let field = Field::new(self.scene.field, &index);
        let moved = self.fill_holes(&field);
        self.filled_total += moved as u64;
        moved
    }

    /// The atom half of a step: the atoms advance by dt and the clock moves on. [`Self::step`]
    /// calls it after the surface step; a GPU surface stepper calls it after its own.
    pub fn advance(&mut self) {
        self.source.step(self.scene.dt);
        self.time += self.scene.dt;
        self.steps += 1;
    }

    /// One hole-filling pass (see [`crate::surface::SurfaceParams::fill_interval`]): reference
    /// points, half as many as particles, and those no particle covers.
    fn fill_holes(&mut self, field: &Field) -> usize {
        let h_a = self.scene.field.h_a;
        let seed = self.scene.seed ^ 0x6f11 ^ self.steps as u32;
        let n = (self.surface.len() / 2).max(64);
        let refs = crate::isosurface::reference_samples(field, self.atoms(), 0.25 * h_a, n, seed);
        let radius = self.scene.surface.splat_radius();
        let uncovered = crate::metrics::uncovered(&refs.points, &self.surface.pos, radius);
        self.surface.fill_holes(&uncovered, h_a)
    }

    pub fn metric_settings(&self) -> MetricSettings {
        MetricSettings {
            splat_radius: self.scene.surface.splat_radius(),
            mesh_cell: 0.25,
            reference_points: 20_000,
            off_surface_distance: self.scene.surface.rescue_distance,
            seed: self.scene.seed ^ (self.steps as u32).wrapping_mul(2_654_435_761),
        }
    }

    pub fn metrics(&self) -> Metrics {
        let index = self.index();
        let field = Field::new(self.scene.field, &index);
        measure(&field, self.atoms(), &self.surface.pos, &self.metric_settings())
    }
}
