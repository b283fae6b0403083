//! One running scene: the atom source and the surface particles stepped together.
//!
//! How it works: each [`Simulation::step`] advances the atoms by `dt` (SPH substeps or the
//! metaball animation), rebuilds the atom lookup structure over the new atoms (the chapter
//! rebuilds its hash on the CPU every frame) and runs one surface-particle step on that field.

use crate::atoms::{AtomIndex, Atoms};
use crate::field::Field;
use crate::quality::metrics::{measure, MetricSettings, Metrics};
use crate::scene::{Scene, SceneError};
use crate::source::AtomSource;
use crate::surface::{StepConstants, SurfaceParticles};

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
    pub last_hash: Option<crate::atoms::hash::BuildStats>,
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
        let refs =
            crate::quality::isosurface::reference_samples(field, self.atoms(), 0.25 * h_a, n, seed);
        let k = StepConstants::new(&self.scene.surface, &self.scene.field);
        let uncovered =
            crate::quality::metrics::uncovered(&refs.points, &self.surface.pos, k.splat_radius);
        self.surface.fill_holes(&uncovered, &k)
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
