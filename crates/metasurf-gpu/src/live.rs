//! A scene whose atoms never leave the GPU: the GPU fluid ([`crate::fluid`]) moves them, and
//! the surface particles and the renderers read the fluid's buffers in place. For `[sph]` scenes
//! with `solver = "pbf"`; the CPU path ([`metasurf_core::sim::Simulation`] over
//! `source::pbf::PbfFluid`) remains their reference.
//!
//! One step of the scene's `dt`, in the order of the CPU `Simulation::try_step` (surface over the
//! atoms at t, then the atoms advance, then the fate pass over the atoms at t + dt), with the
//! surface substepped at the fluid's pace:
//! 1. per fluid substep: the substep, then the surface steps over the atoms at the substep's
//!    start moving with the velocity of their motion over it (`GpuFluid::start`, `motion`, as
//!    the CPU `Simulation` gives its substeps; the fluid's own velocities, smoothed by XSPH
//!    and a substep behind, left the surface 2–4× farther from it on a dam break); its first
//!    pass builds the atom grid over them;
//! 2. the atoms at t + dt become the surface's (`GpuFluid::encode_settle_start`): the atom grid
//!    over them, and the fate pass in the `area` count mode, so that what is rendered after the
//!    step has the field of t + dt.
//!
//! Within a fluid substep the surface takes as many steps as the CPU `Simulation` would
//! (`SurfaceParams::substeps`: no atom moves more than `atom_travel · h_a` in one), over the
//! atoms moved on along their motion between them (`GpuFluid::encode_advance_start`). With
//! `SurfaceParams::tracking_substeps` (off by default) only the scene step's first surface step
//! is a whole one; all the others, over every fluid substep, are tracking substeps
//! (`GpuSurfaceParticles::track`: the constraint and the integration alone). The
//! atoms' largest speed comes from the fluid's update pass and is read back without waiting
//! (`GpuFluid::request_top_speed`, `top_speed`), so a step uses the speed of a step or more
//! before, with a margin ([`LiveScene::step_with`]). By default it is the largest speed of the
//! atoms at least half as dense as at rest ([`crate::fluid::TopSpeed::dense`]), so that an atom
//! thrown off alone, which has no isosurface of its own, does not set a whole frame's surface
//! substeps ([`SubstepSpeed`]; on the scenes at scale the two speeds were the same, H100 and
//! H200, 2026-12-23). Nothing else is read back unless something measures.

use crate::device::context::GpuContext;
use crate::error::{FluidError, GpuError};
use crate::fluid::{GpuFluid, TopSpeed};
use crate::surface::{GpuOptions, GpuSurfaceParticles, Pass};
use glam::DVec3;
use metasurf_core::atoms::{AtomIndex, Atoms};
use metasurf_core::field::Field;
use metasurf_core::quality::metrics::{measure, MetricSettings, Metrics};
use metasurf_core::scene::Scene;
use metasurf_core::source::AtomSource;
use metasurf_core::surface::{CountMode, FateClock, SurfaceParticles};

/// The phases of a live step, in order ([`LiveScene::step_with`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LivePhase {
    /// One fluid substep.
    Fluid,
    /// The surface step over that substep's motion.
    Surface,
    /// The atoms at t + dt taken as the surface's, their grid built.
    AtomGrid,
    /// The fate pass (area count mode).
    Fate,
}

impl LivePhase {
    pub const ALL: [LivePhase; 4] = [Self::Fluid, Self::Surface, Self::AtomGrid, Self::Fate];

    pub fn name(self) -> &'static str {
        match self {
            Self::Fluid => "fluid",
            Self::Surface => "surface",
            Self::AtomGrid => "atom grid",
            Self::Fate => "fate",
        }
    }
}

/// Which atoms' speed sets a live step's surface substeps ([`LiveScene::substep_speed`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum SubstepSpeed {
    /// Every atom's, as the CPU `Simulation` takes it (`Atoms::max_speed`).
    All,
    /// The atoms' at least half as dense as at rest ([`crate::fluid::TopSpeed::dense`]).
    #[default]
    Dense,
}

/// A GPU-resident scene: fluid, surface particles, and (through [`Self::surface`]) the renderer.
#[derive(Debug)]
pub struct LiveScene {
    pub scene: Scene,
    pub fluid: GpuFluid,
    pub surface: GpuSurfaceParticles,
    pub time: f64,
    pub steps: u64,
    /// The atoms' bounding box at t = 0 (for a camera that frames them).
    pub start_bounds: Option<(DVec3, DVec3)>,
    /// The atoms' largest speeds last read back, a step or more late (m/s; at first all three
    /// the CPU fill's largest): `velocity` sets the fluid's substeps by the CFL number
    /// ([`Self::substeps`]), `dense` or `all` ([`Self::substep_speed`]) the surface substeps
    /// ([`Self::surface_substeps`]).
    pub speeds: TopSpeed,
    /// Which atoms' speed sets the surface substeps.
    pub substep_speed: SubstepSpeed,
    /// Fluid substeps in the last step.
    pub last_fluid_substeps: u32,
    /// |gravity| (m/s²), the margin by which the speed may have grown since.
    gravity: f64,
    /// Surface steps per fluid substep in the last step, and the world distance an atom was
    /// assumed to move in each (the step bound).
    pub last_surface_substeps: u32,
    pub last_atom_travel: f64,
    /// The time since the last fate pass (`surface.fate_interval`).
    pub fate_clock: FateClock,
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
        let start_bounds = cpu.atoms.bounds();
        let fill = cpu.atoms.max_speed();
        let gravity = DVec3::from_array(cpu.params.gravity).length();
        let mut live = Self {
            scene,
            fluid,
            surface,
            time: 0.0,
            steps: 0,
            start_bounds,
            speeds: TopSpeed { all: fill, dense: fill, velocity: fill, depth: cpu.depth() },
            substep_speed: SubstepSpeed::default(),
            last_fluid_substeps: 0,
            gravity,
            last_surface_substeps: 1,
            last_atom_travel: 0.0,
            fate_clock: FateClock::default(),
        };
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

    /// The surface steps per fluid substep of length `sub` for atoms up to `speed` fast: as
    /// the CPU `Simulation` substeps (`SurfaceParams::substeps`), enough that no atom moves more
    /// than `surface.atom_travel · h_a` in one. At the scenes' full size an atom at 3 m/s
    /// moves 1.6 h_a in a fluid substep of 1/120 s, and one surface step per substep left
    /// the particles behind (dam-break-large, H200: a third of its surface bare at 0.3 s).
    pub fn surface_substeps(&self, speed: f64, sub: f64) -> u32 {
        self.scene.surface.substeps(speed, sub, self.scene.field.h_a)
    }

    /// The speed a step assumes from one read back (a step or more old): grown by 10 % and by
    /// gravity over a step.
    fn assumed(&self, speed: f64) -> f64 {
        1.1 * speed + self.gravity * self.scene.dt
    }

    /// The fluid substeps of the next scene step: enough that no atom moves more than `cfl · h`
    /// in one at the assumed speed of every atom (`GpuFluid::substeps_for`; the CPU
    /// `PbfFluid::substeps_of` takes its atoms' exact speed).
    pub fn substeps(&self) -> u32 {
        self.fluid.substeps_for(self.scene.dt, self.assumed(self.speeds.velocity))
    }

    /// One step of the scene's `dt` (see the module docs): per fluid substep, the substep and
    /// [`Self::surface_substeps`] surface steps over its motion; then the fate pass.
    pub fn step(&mut self) -> Result<(), GpuError> {
        if self.surface.timed() {
            return self.step_with(|_, _| Ok(()));
        }
        // The fluid substeps and the surface steps over them in one submission: one
        // submission a phase cost the 1M-atom frame ~15 ms of CPU beyond its GPU work.
        let (k, sub, ks) = self.plan();
        let (device, queue) = (self.surface.device().clone(), self.surface.queue().clone());
        let mut quiet = crate::device::timing::PassTimer::new(&device, &queue, false, 0);
        let mut enc = device.create_command_encoder(&Default::default());
        let mut batch = self.surface.begin_steps(k * ks);
        let mut whole = true;
        for i in 0..k {
            self.fluid.encode_step(&queue, &mut enc, &mut quiet, sub);
            if i == 0 {
                self.fluid.encode_depth(&mut enc, &mut quiet);
            }
            quiet.end_pass();
            for j in 0..ks {
                if j > 0 {
                    self.fluid.encode_advance_start(&mut enc, &mut quiet);
                    quiet.end_pass();
                }
                let w = whole || !self.scene.surface.tracking_substeps;
                self.surface.record_step(&mut enc, &mut batch, sub / ks as f64, w, 0.0, &[])?;
                whole = false;
            }
        }
        self.surface.end_steps(batch);
        self.finish_step(enc, |_, _| Ok(()))
    }

    /// The next step's fluid substeps, their length and the surface steps per fluid
    /// substep, from the speeds read back last; sets the surface's step bound and the fluid's
    /// advance to match.
    fn plan(&mut self) -> (u32, f64, u32) {
        let device = self.surface.device().clone();
        // A reading may be a step late, not more: where the GPU runs behind the CPU by more
        // (a loop that reads nothing back each step, as `simulate` between its frames), this
        // waits for it. Planned from speeds several steps old, a dam break that speeds up
        // took too few substeps and tore: `dam-break-1m` at full size, 6.8 % holes at 0.2 s
        // against 0.005 % with this wait, as with `--timing`, which waits for every phase (H200,
        // 2026-12-24).
        let wait = self.fluid.speed_lagging();
        if let Some(v) = self.fluid.top_speed(&device, wait) {
            self.speeds = v;
            // The substeps follow the fluid's depth as it plays, as `PbfFluid::step` does.
            self.fluid.follow_depth(v.depth);
        }
        let k = self.substeps();
        self.last_fluid_substeps = k;
        let sub = self.scene.dt / k as f64;
        let speed = self.assumed(match self.substep_speed {
            SubstepSpeed::All => self.speeds.all,
            SubstepSpeed::Dense => self.speeds.dense,
        });
        let ks = self.surface_substeps(speed, sub);
        let travel = speed * sub / ks as f64;
        self.surface.set_atom_travel(travel);
        (self.last_surface_substeps, self.last_atom_travel) = (ks, travel);
        if ks > 1 {
            let queue = self.surface.queue().clone();
            self.fluid.set_advance(&queue, 1.0 / ks as f64);
        }
        (k, sub, ks)
    }

    /// The end of a step, after its substeps recorded into `enc`: the atoms settled at the
    /// step's end, the speed requested (`enc` submitted with it), the atom grid, the fate
    /// pass (area mode); `after` as in [`Self::step_with`].
    fn finish_step(
        &mut self,
        mut enc: wgpu::CommandEncoder,
        mut after: impl FnMut(&Self, LivePhase) -> Result<(), GpuError>,
    ) -> Result<(), GpuError> {
        let dt = self.scene.dt;
        let (device, queue) = (self.surface.device().clone(), self.surface.queue().clone());
        self.fluid.encode_settle_start(&mut enc);
        self.fluid.request_top_speed(&device, &queue, enc);
        self.surface.run(&[Pass::AtomGrid], dt)?;
        after(self, LivePhase::AtomGrid)?;
        if self.scene.surface.count_mode == CountMode::Area {
            if let Some(since) = self.fate_clock.tick(dt, self.scene.surface.fate_interval) {
                self.surface.fate(since)?;
                after(self, LivePhase::Fate)?;
            }
        }
        self.time += dt;
        self.steps += 1;
        Ok(())
    }

    /// [`Self::step`], calling `after` once each phase is queued, with the phase's name:
    /// `fluid` and `surface` per substep, then `atom grid` and (area mode) `fate`. A benchmark
    /// waits there to time the phases one by one.
    pub fn step_with(
        &mut self,
        mut after: impl FnMut(&Self, LivePhase) -> Result<(), GpuError>,
    ) -> Result<(), GpuError> {
        let (k, sub, ks) = self.plan();
        let (device, queue) = (self.surface.device().clone(), self.surface.queue().clone());
        let mut quiet = crate::device::timing::PassTimer::new(&device, &queue, false, 0);
        // The step's first surface step is a whole one; with tracking substeps, the others
        // track (as `Simulation::try_step`).
        let mut whole = true;
        for i in 0..k {
            self.fluid.step(&device, &queue, sub);
            if i == 0 {
                let mut enc = device.create_command_encoder(&Default::default());
                self.fluid.encode_depth(&mut enc, &mut quiet);
                quiet.end_pass();
                queue.submit([enc.finish()]);
            }
            after(self, LivePhase::Fluid)?;
            for j in 0..ks {
                if j > 0 {
                    let mut enc = device.create_command_encoder(&Default::default());
                    self.fluid.encode_advance_start(&mut enc, &mut quiet);
                    quiet.end_pass();
                    queue.submit([enc.finish()]);
                }
                if whole || !self.scene.surface.tracking_substeps {
                    self.surface.step(sub / ks as f64)?;
                } else {
                    self.surface.track(sub / ks as f64, true)?;
                }
                whole = false;
            }
            after(self, LivePhase::Surface)?;
        }
        let enc = device.create_command_encoder(&Default::default());
        self.finish_step(enc, after)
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
