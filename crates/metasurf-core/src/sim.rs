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
        }
    }

    pub fn step(&mut self, dt: f64) {
        match self {
            Self::Sph(s) => s.step(dt),
            Self::Metaballs(m) => m.step(dt),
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
        let field = Field::new(self.scene.field, &index);
        self.surface.step(&field, dt);
        self.source.step(dt);
        self.dispersed_total += self.surface.last.dispersed as u64;
        self.rescued_total += self.surface.last.rescued as u64;
        self.time += dt;
        self.steps += 1;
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
