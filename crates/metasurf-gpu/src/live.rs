//! A scene whose atoms never leave the GPU: the GPU fluid ([`crate::fluid`]) moves them, and
//! the surface particles and the renderers read the fluid's buffers in place. For `[sph]` scenes
//! with `solver = "pbf"`; the CPU path ([`metasurf_core::sim::Simulation`] over
//! `source::pbf::PbfFluid`) remains their reference.
//!
//! One step of the scene's `dt`, in the order of the CPU `Simulation::try_step` (surface over the
//! atoms at t, then the atoms advance, then the fate pass over the atoms at t + dt), with the
//! surface substepped at the fluid's pace:
//! 1. per fluid substep: the substep, then the surface step over the atoms at the substep's
//!    start moving with the velocity of their motion over it (`GpuFluid::start`, `motion`, as
//!    the CPU `Simulation` gives its substeps; the fluid's own velocities, smoothed by XSPH
//!    and a substep behind, left the surface 2–4× farther from it on a dam break); its first
//!    pass builds the atom grid over them;
//! 2. the atoms at t + dt become the surface's (`GpuFluid::encode_settle_start`): the atom grid
//!    over them, and the fate pass in the `area` count mode, so that what is rendered after the
//!    step has the field of t + dt.
//!
//! Nothing is read back unless something asks: the atoms' speed is not known on the CPU, so
//! the surface's step bound assumes the fluid's own stability bound instead, that no atom moves
//! more than h/2 of the fluid in one substep ([`LiveScene::atom_travel`]).

use crate::device::context::GpuContext;
use crate::error::{FluidError, GpuError};
use crate::fluid::GpuFluid;
use crate::surface::{GpuOptions, GpuSurfaceParticles, Pass};
use glam::DVec3;
use metasurf_core::atoms::{AtomIndex, Atoms};
use metasurf_core::field::Field;
use metasurf_core::quality::metrics::{measure, MetricSettings, Metrics};
use metasurf_core::scene::Scene;
use metasurf_core::source::AtomSource;
use metasurf_core::surface::{CountMode, SurfaceParticles};

/// A GPU-resident scene: fluid, surface particles, and (through [`Self::surface`]) the renderer.
#[derive(Debug)]
pub struct LiveScene {
    pub scene: Scene,
    pub fluid: GpuFluid,
    pub surface: GpuSurfaceParticles,
    pub time: f64,
    pub steps: u64,
    /// The fluid's h (its kernel radius).
    fluid_h: f64,
    /// The atoms' bounding box at t = 0 (for a camera that frames them).
    pub start_bounds: Option<(DVec3, DVec3)>,
}

impl LiveScene {
    /// The scene's fluid and the chapter's initial placement over its atoms, on the GPU.
    pub fn new(ctx: &GpuContext, scene: Scene, options: GpuOptions) -> Result<Self, GpuError> {
        let source = AtomSource::from_scene(&scene)?;
        let AtomSource::Pbf(cpu) = &source else {
            return Err(FluidError::NotPbf(scene.name.clone()).into());
        };
        metasurf_core::sim::check_memory(
            &scene,
            cpu.atoms.len(),
            metasurf_core::sim::available_memory(),
        )?;
        let fluid = GpuFluid::new(&ctx.device, cpu)?;
        let placement =
            SurfaceParticles::new(scene.surface.clone(), scene.field, &cpu.atoms, scene.seed);
        let mut surface = GpuSurfaceParticles::new(
            ctx,
            &scene.surface,
            &scene.field,
            &placement.pos,
            &cpu.atoms,
            scene.seed,
            options,
        )?;
        surface.use_atom_buffers(&fluid.start, &fluid.motion, fluid.m)?;
        let (fluid_h, start_bounds) = (cpu.constants.h, cpu.atoms.bounds());
        let mut live = Self { scene, fluid, surface, time: 0.0, steps: 0, fluid_h, start_bounds };
        live.settle()?;
        Ok(live)
    }

    /// The scene's `surface.settle` seconds of surface steps (and fate passes in the area mode)
    /// over the atoms of t = 0, which do not advance (as `Simulation::settle`, except that the
    /// atoms keep their velocities: they stay on the GPU).
    fn settle(&mut self) -> Result<(), GpuError> {
        let dt = self.scene.dt;
        let steps = (self.scene.surface.settle / dt).round() as usize;
        for _ in 0..steps {
            self.surface.set_atom_travel(0.0);
            self.surface.step(dt)?;
            if self.scene.surface.count_mode == CountMode::Area {
                self.surface.fate(dt)?;
            }
        }
        Ok(())
    }

    /// How far an atom may move in one fluid substep: h/2 of the fluid.
    pub fn atom_travel(&self) -> f64 {
        0.5 * self.fluid_h
    }

    /// The substeps of one scene step: the fluid's (`GpuFluid::substeps_of`).
    pub fn substeps(&self) -> u32 {
        self.fluid.substeps_of(self.scene.dt)
    }

    /// One step of the scene's `dt` (see the module docs): per fluid substep, the substep and a
    /// surface step over its motion; then the fate pass.
    pub fn step(&mut self) -> Result<(), GpuError> {
        let dt = self.scene.dt;
        let k = self.substeps();
        let sub = dt / k as f64;
        let (device, queue) = (self.surface.device().clone(), self.surface.queue().clone());
        self.surface.set_atom_travel(self.atom_travel());
        for _ in 0..k {
            self.fluid.step(&device, &queue, sub);
            self.surface.step(sub)?;
        }
        let mut enc = device.create_command_encoder(&Default::default());
        self.fluid.encode_settle_start(&mut enc);
        queue.submit([enc.finish()]);
        self.surface.run(&[Pass::AtomGrid], dt)?;
        if self.scene.surface.count_mode == CountMode::Area {
            self.surface.fate(dt)?;
        }
        self.time += dt;
        self.steps += 1;
        Ok(())
    }

    /// The atoms as they are now (read back: positions and the fluid's own velocities).
    pub fn atoms(&self) -> Result<Atoms, GpuError> {
        Ok(self.fluid.read(self.surface.device(), self.surface.queue())?.0)
    }

    /// The quality metrics of the current particles against the current atoms (both read back).
    pub fn metrics(&mut self) -> Result<Metrics, GpuError> {
        let atoms = self.atoms()?;
        let pos = self.surface.read_positions()?;
        let index = AtomIndex::build(&atoms, self.scene.field.h_a, self.scene.lookup);
        let field = Field::new(self.scene.field, &index);
        let settings = MetricSettings::for_scene(&self.scene, self.steps);
        Ok(measure(&field, &atoms, &pos, &settings))
    }
}
