//! A whole scene on the GPU: metasurf_core's [`Simulation`] with the GPU solver as its surface
//! stepper ([`GpuStepper`]); the atoms (SPH, metaballs or files) still come from the CPU.
//!
//! How it works: the stepper owns a [`GpuSurfaceParticles`] and a CPU mirror of its particles.
//! A step uploads the atoms only when they changed since the last upload (the simulation says so
//! after it advances them), so a frame that is rendered ([`GpuSimulationExt::prepare_render`]
//! uploads and grid-builds the new atoms) and then stepped uploads them once. The mirror is read
//! back, in one round trip, only when the particles are asked for (metrics, export, hole
//! filling); hole filling edits the mirror and uploads it again. [`GpuScene`] is a scene on the
//! GPU either way: this, or a [`LiveScene`] whose fluid runs on the GPU too.

use crate::device::context::GpuContext;
use crate::error::GpuError;
use crate::live::LiveScene;
use crate::render::Camera;
use crate::surface::{GpuOptions, GpuSurfaceParticles, Pass};
use metasurf_core::atoms::hash::BuildStats;
use metasurf_core::atoms::Atoms;
use metasurf_core::scene::{Scene, Solver};
use metasurf_core::sim::{Simulation, StepTotals, SurfaceStepper};
use metasurf_core::source::AtomSource;
use metasurf_core::surface::{FateStats, SurfaceParams, SurfaceParticles};

/// A scene whose surface particles step on the GPU.
pub type GpuSimulation = Simulation<GpuStepper>;

/// The GPU surface stepper.
#[derive(Debug)]
pub struct GpuStepper {
    pub gpu: GpuSurfaceParticles,
    /// The particles as last read back (or written).
    mirror: SurfaceParticles,
    /// The mirror holds the GPU's current state.
    synced: bool,
    /// The GPU holds the simulation's current atoms (uploaded, and grid-built for the Grid
    /// structure).
    atoms_current: bool,
    /// The CPU hash build of the last step's atoms (hash structures only).
    last_hash: Option<BuildStats>,
    /// Per-pass GPU ms summed over all runs (timing on).
    times: Vec<(&'static str, f64)>,
    /// A scene step's substeps over moving atoms go in one submission
    /// ([`SurfaceStepper::moving_substeps`]; on by default, off to compare with one per substep).
    pub batch_substeps: bool,
    /// The seconds for which the last batch's atoms, moved on, are the step's atoms at t + dt
    /// ([`SurfaceStepper::moved_to_end`]), until the fate pass takes them or new atoms come.
    end_by_move: Option<f64>,
    /// The seconds that the last batch's substeps spanned.
    batch_seconds: f64,
    /// The GPU holds the positions of the simulation's current atoms, gridded, moved there by
    /// the fate pass ([`GpuSurfaceParticles::fate_over_moved`]), with the velocities of the
    /// step's motion: enough for a render, not for a step.
    positions_current: bool,
}

impl GpuStepper {
    /// The chapter's initial placement over `atoms`, on the GPU.
    pub fn new(
        ctx: &GpuContext,
        scene: &Scene,
        atoms: &Atoms,
        options: GpuOptions,
    ) -> Result<Self, GpuError> {
        let mirror = SurfaceParticles::new(scene.surface.clone(), scene.field, atoms, scene.seed);
        let gpu = GpuSurfaceParticles::new(
            ctx,
            &scene.surface,
            &scene.field,
            &mirror.pos,
            atoms,
            scene.seed,
            options,
        )?;
        // The constructor uploaded the atoms but built no grid over them yet.
        Ok(Self {
            gpu,
            mirror,
            synced: true,
            atoms_current: false,
            last_hash: None,
            times: Vec::new(),
            batch_substeps: true,
            end_by_move: None,
            batch_seconds: 0.0,
            positions_current: false,
        })
    }

    /// Makes the GPU hold `atoms` (the simulation's current ones), grid built, uploading them only
    /// if they changed since the last upload. Returns whether it uploaded.
    fn ensure_atoms(&mut self, atoms: &Atoms, dt: f64) -> Result<bool, GpuError> {
        let uploaded = self.upload_changed(atoms)?;
        if uploaded {
            self.gpu.run(&[Pass::AtomGrid], dt)?;
            self.add_times();
        }
        Ok(uploaded)
    }

    /// Uploads `atoms` if they changed since the last upload; the caller builds their grid.
    /// Returns whether it uploaded.
    fn upload_changed(&mut self, atoms: &Atoms) -> Result<bool, GpuError> {
        if self.atoms_current {
            return Ok(false);
        }
        self.end_by_move = None;
        self.positions_current = false;
        self.gpu.upload_atoms(atoms)?;
        self.atoms_current = true;
        Ok(true)
    }

    /// What a step or a tracking substep over `atoms` does first: uploads them if they are new
    /// (their grid is then built in the step's own submission, one per surface substep of a
    /// file sequence, not two) and sets the step bound. Returns whether it uploaded.
    fn before_step(&mut self, atoms: &Atoms, dt: f64) -> Result<bool, GpuError> {
        let fresh = self.upload_changed(atoms)?;
        self.last_hash = self.gpu.atoms.last_build;
        self.gpu.set_atom_travel(atoms.max_speed() * dt);
        self.synced = false;
        Ok(fresh)
    }

    /// Adds the last run's pass times (timing on) to the totals.
    fn add_times(&mut self) {
        for &(name, ms) in &self.gpu.last_times {
            match self.times.iter_mut().find(|(n, _)| *n == name) {
                Some(e) => e.1 += ms,
                None => self.times.push((name, ms)),
            }
        }
    }
}

impl SurfaceStepper for GpuStepper {
    type Error = GpuError;

    fn step(&mut self, atoms: &Atoms, dt: f64) -> Result<(), GpuError> {
        let fresh = self.before_step(atoms, dt)?;
        if fresh {
            self.gpu.step(dt)?;
        } else {
            self.gpu.step_without_atoms(dt)?;
        }
        self.add_times();
        Ok(())
    }

    fn moving_substeps(
        &mut self,
        atoms: &Atoms,
        k: u32,
        sub: f64,
        tracking: bool,
    ) -> Result<bool, GpuError> {
        if !self.batch_substeps {
            return Ok(false);
        }
        self.end_by_move = None;
        self.positions_current = false;
        self.gpu.set_atom_travel(atoms.max_speed() * sub);
        if !self.gpu.moving_steps(atoms, k, sub, tracking)? {
            return Ok(false);
        }
        self.batch_seconds = f64::from(k) * sub;
        // The GPU holds the last substep's atoms, not the source's: the next use uploads.
        self.atoms_current = false;
        self.last_hash = None;
        self.synced = false;
        self.add_times();
        Ok(true)
    }

    fn moved_to_end(&mut self) {
        self.end_by_move = Some(self.batch_seconds);
    }

    fn track(&mut self, atoms: &Atoms, dt: f64) -> Result<(), GpuError> {
        let fresh = self.before_step(atoms, dt)?;
        self.gpu.track(dt, fresh)?;
        self.add_times();
        Ok(())
    }

    fn fate(&mut self, atoms: &Atoms, dt: f64) -> Result<(), GpuError> {
        // After a batch whose atoms end at t + dt, the GPU moves them there itself (nothing is
        // uploaded, and the atoms stay marked as not the source's: their velocities are the
        // step's motion). Otherwise new atoms are gridded in the fate pass's own submission.
        match self.end_by_move.take() {
            Some(t)
                if !self.atoms_current && atoms.len() == self.gpu.atoms.positions().1 as usize =>
            {
                self.gpu.fate_over_moved(dt, t)?;
                self.positions_current = true;
            }
            _ => {
                let fresh = self.upload_changed(atoms)?;
                self.gpu.fate_over(dt, fresh)?;
            }
        }
        self.add_times();
        self.synced = false;
        Ok(())
    }

    fn fate_totals(&mut self) -> Result<FateStats, GpuError> {
        self.gpu.fate_totals()
    }

    fn atoms_changed(&mut self) {
        self.atoms_current = false;
        self.positions_current = false;
    }

    fn particles(&mut self) -> Result<&SurfaceParticles, GpuError> {
        if !self.synced {
            self.gpu.read_state(&mut self.mirror)?;
            self.synced = true;
        }
        Ok(&self.mirror)
    }

    fn edit_particles<R>(
        &mut self,
        edit: impl FnOnce(&mut SurfaceParticles) -> R,
    ) -> Result<R, GpuError> {
        self.particles()?;
        let r = edit(&mut self.mirror);
        self.gpu.write_state(&self.mirror)?;
        Ok(r)
    }

    fn totals(&mut self) -> Result<StepTotals, GpuError> {
        let (_, total) = self.gpu.counters()?;
        Ok(StepTotals { dispersed: total.dispersed as u64, rescued: total.rescued as u64 })
    }

    fn last_hash(&self) -> Option<BuildStats> {
        self.last_hash
    }

    fn pass_times(&self) -> Vec<(&'static str, f64)> {
        self.times.clone()
    }

    fn reset_pass_times(&mut self) {
        self.times.clear();
    }
}

/// The scene on the GPU solver, settled (`Simulation::settle`).
pub fn gpu_simulation(
    scene: Scene,
    ctx: &GpuContext,
    options: GpuOptions,
) -> Result<GpuSimulation, GpuError> {
    let mut sim = Simulation::with_stepper(scene, |scene, atoms| {
        GpuStepper::new(ctx, scene, atoms, options)
    })?;
    sim.settle()?;
    Ok(sim)
}

/// What only a GPU simulation does.
pub trait GpuSimulationExt {
    /// Makes the GPU hold the current atoms and their grid, so that a render sees the field at
    /// the particles' time; the next step reuses them.
    fn prepare_render(&mut self) -> Result<(), GpuError>;

    /// The GPU particle system, for the renderers.
    fn gpu(&self) -> &GpuSurfaceParticles;
}

impl GpuSimulationExt for GpuSimulation {
    fn prepare_render(&mut self) -> Result<(), GpuError> {
        // The fate pass moved the atoms to t + dt and gridded them: a render needs no more.
        if self.stepper.positions_current {
            return Ok(());
        }
        self.stepper.ensure_atoms(self.source.atoms(), self.scene.dt).map(|_| ())
    }

    fn gpu(&self) -> &GpuSurfaceParticles {
        &self.stepper.gpu
    }
}

/// A scene on the GPU, either way: surface particles over atoms that the CPU advances and
/// uploads ([`GpuSimulation`]), or, for `[sph]` scenes with `solver = "pbf"`, everything on the
/// GPU ([`LiveScene`]: the GPU fluid, the surface over its buffers in place).
#[derive(Debug)]
pub enum GpuScene {
    Uploaded(Box<GpuSimulation>),
    Live(Box<LiveScene>),
}

impl GpuScene {
    /// The scene on the GPU: live where its fluid can run there.
    pub fn new(ctx: &GpuContext, scene: Scene, options: GpuOptions) -> Result<Self, GpuError> {
        let live = scene.sph.as_ref().is_some_and(|s| s.solver == Solver::Pbf);
        Ok(if live {
            Self::Live(Box::new(LiveScene::new(ctx, scene, options)?))
        } else {
            Self::Uploaded(Box::new(gpu_simulation(scene, ctx, options)?))
        })
    }

    /// Changes the surface's parameters from the next step on, where they can change live
    /// ([`GpuSurfaceParticles::set_params`]); the scene's copy follows, so that its substeps
    /// use them too.
    pub fn set_surface_params(&mut self, p: &SurfaceParams) -> Result<(), GpuError> {
        match self {
            Self::Uploaded(s) => {
                s.stepper.gpu.set_params(p)?;
                s.scene.surface = p.clone();
            }
            Self::Live(l) => {
                l.surface.set_params(p)?;
                l.scene.surface = p.clone();
            }
        }
        Ok(())
    }

    /// The scene's time (s).
    pub fn time(&self) -> f64 {
        match self {
            Self::Uploaded(s) => s.time,
            Self::Live(l) => l.time,
        }
    }

    /// A frame sequence's length in seconds (None for other sources).
    pub fn duration(&self) -> Option<f64> {
        match self {
            Self::Uploaded(s) => match &s.source {
                AtomSource::Frames(f) => Some(f.duration()),
                _ => None,
            },
            Self::Live(_) => None,
        }
    }

    /// Jumps a frame sequence to `t` and settles the surface there ([`Simulation::seek`]);
    /// false for other sources.
    pub fn seek(&mut self, t: f64) -> Result<bool, GpuError> {
        match self {
            Self::Uploaded(s) => s.seek(t),
            Self::Live(_) => Ok(false),
        }
    }

    /// The quality metrics of the current particles (read back).
    pub fn metrics(&mut self) -> Result<metasurf_core::quality::metrics::Metrics, GpuError> {
        match self {
            Self::Uploaded(s) => s.try_metrics(),
            Self::Live(l) => l.metrics(),
        }
    }

    pub fn scene(&self) -> &Scene {
        match self {
            Self::Uploaded(s) => &s.scene,
            Self::Live(l) => &l.scene,
        }
    }

    /// One scene step.
    pub fn step(&mut self) -> Result<(), GpuError> {
        match self {
            Self::Uploaded(s) => s.try_step(),
            Self::Live(l) => l.step(),
        }
    }

    /// Makes the GPU hold the atom grid of the particles' time, and returns the surface.
    pub fn prepare_render(&mut self) -> Result<&GpuSurfaceParticles, GpuError> {
        Ok(match self {
            Self::Uploaded(s) => {
                s.prepare_render()?;
                s.gpu()
            }
            // The live step ends with the atom grid over the atoms at its end.
            Self::Live(l) => &l.surface,
        })
    }

    /// Wall seconds spent so far advancing the atom source on the CPU (uploaded scenes: a file
    /// sequence's interpolation; live ones have none).
    pub fn source_seconds(&self) -> f64 {
        match self {
            Self::Uploaded(s) => s.source_seconds,
            Self::Live(_) => 0.0,
        }
    }

    /// The CPU's time spent so far recording and submitting the surface's steps and uploading
    /// atoms ([`crate::surface::CpuSpent`]; a live scene's surface, its fluid not included).
    pub fn cpu_spent(&self) -> crate::surface::CpuSpent {
        self.surface().cpu
    }

    /// Wall seconds spent so far in CPU hole filling (uploaded scenes; live ones have none).
    pub fn fill_seconds(&self) -> f64 {
        match self {
            Self::Uploaded(s) => s.fill_seconds,
            Self::Live(_) => 0.0,
        }
    }

    pub fn surface(&self) -> &GpuSurfaceParticles {
        match self {
            Self::Uploaded(s) => s.gpu(),
            Self::Live(l) => &l.surface,
        }
    }

    /// The camera as [`scene_camera`] chooses it (a live scene frames its atoms at t = 0
    /// unless the scene has a camera: its atoms are on the GPU).
    pub fn camera(&self, size: (u32, u32)) -> Camera {
        match self {
            Self::Uploaded(s) => scene_camera(s, size),
            Self::Live(l) => match &l.scene.camera {
                Some(c) => Camera {
                    eye: glam::DVec3::from_array(c.eye),
                    target: glam::DVec3::from_array(c.target),
                    fov_y_deg: c.fov_y_degrees,
                },
                None => {
                    let (lo, hi) = l.start_bounds.unwrap_or((glam::DVec3::ZERO, glam::DVec3::ONE));
                    Camera::framing(lo, hi)
                }
            },
        }
    }
}

/// The scene file's `[camera]`; for particle files a view that fits the fluid of the whole
/// sequence (the central 98 % of the atoms along each axis over every frame) to a `size` image,
/// the same for every frame; else a view framing the current atoms' bounds (render, compare).
pub fn scene_camera<S>(sim: &Simulation<S>, size: (u32, u32)) -> Camera {
    if let (None, AtomSource::Frames(f)) = (&sim.scene.camera, &sim.source) {
        if let Some((lo, hi)) = f.view_bounds() {
            return Camera::fitting(lo, hi, size.0, size.1);
        }
    }
    match &sim.scene.camera {
        Some(c) => Camera {
            eye: glam::DVec3::from_array(c.eye),
            target: glam::DVec3::from_array(c.target),
            fov_y_deg: c.fov_y_degrees,
        },
        None => {
            let (lo, hi) = sim.atoms().bounds().unwrap_or((glam::DVec3::ZERO, glam::DVec3::ONE));
            Camera::framing(lo, hi)
        }
    }
}
