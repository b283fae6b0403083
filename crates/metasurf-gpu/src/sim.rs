//! A whole scene on the GPU: metasurf_core's [`Simulation`] supplies the atoms (SPH, metaballs or
//! files) and the metrics; [`GpuSurfaceParticles`] steps the surface particles.
//!
//! How it works: each [`GpuSimulation::step`] uploads the atoms at t, runs one GPU step over them,
//! and advances the atoms to t + dt (the same order as the CPU path). The CPU copy of the particles
//! in `sim.surface` is refreshed only when asked ([`GpuSimulation::sync`]), for metrics, export and
//! hole filling, which run on the CPU (hole filling reads the state back, moves particles there
//! and uploads it again).

use crate::device::context::GpuContext;
use crate::error::GpuError;
use crate::surface::{GpuOptions, GpuSurfaceParticles};
use metasurf_core::quality::metrics::Metrics;
use metasurf_core::scene::{Scene, SceneError};
use metasurf_core::sim::Simulation;

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GpuSimError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error(transparent)]
    Gpu(#[from] GpuError),
}

#[derive(Debug)]
pub struct GpuSimulation {
    pub sim: Simulation,
    pub gpu: GpuSurfaceParticles,
    synced: bool,
}

impl GpuSimulation {
    pub fn new(scene: Scene, ctx: &GpuContext, options: GpuOptions) -> Result<Self, GpuSimError> {
        let sim = Simulation::new(scene)?;
        let gpu = GpuSurfaceParticles::new(
            ctx,
            &sim.scene.surface,
            &sim.scene.field,
            &sim.surface.pos,
            sim.atoms(),
            sim.scene.seed,
            options,
        )?;
        Ok(Self { sim, gpu, synced: true })
    }

    pub fn step(&mut self) -> Result<(), GpuError> {
        self.gpu.upload_atoms(self.sim.atoms())?;
        if let Some(b) = self.gpu.atoms.last_build {
            self.sim.last_hash = Some(b);
        }
        self.gpu.step(self.sim.scene.dt)?;
        self.synced = false;
        if self.sim.fill_due() {
            self.sync()?;
            self.sim.fill_holes_now();
            self.gpu.write_state(&self.sim.surface)?;
        }
        self.sim.advance();
        Ok(())
    }

    /// Reads the particles and counters back into `sim`.
    pub fn sync(&mut self) -> Result<(), GpuError> {
        if self.synced {
            return Ok(());
        }
        self.gpu.read_state(&mut self.sim.surface)?;
        let (_, total) = self.gpu.counters()?;
        self.sim.dispersed_total = total.dispersed as u64;
        self.sim.rescued_total = total.rescued as u64;
        self.synced = true;
        Ok(())
    }

    /// Uploads the current atoms and builds their GPU grid, so that a render sees the field at
    /// the particles' time (a step leaves the grid one step behind the advanced atoms).
    pub fn prepare_render(&mut self) -> Result<(), GpuError> {
        self.gpu.upload_atoms(self.sim.atoms())?;
        self.gpu.run(&[crate::surface::Pass::AtomGrid], self.sim.scene.dt)
    }

    pub fn metrics(&mut self) -> Result<Metrics, GpuError> {
        self.sync()?;
        Ok(self.sim.metrics())
    }
}
