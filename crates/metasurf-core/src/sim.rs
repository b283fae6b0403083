//! One running scene: the atom source and a surface stepper advanced together.
//!
//! How it works: a [`Simulation`] owns the scene, its [`AtomSource`] and a [`SurfaceStepper`]:
//! the CPU reference ([`CpuStepper`], the default) or the GPU solver
//! (`metasurf_gpu::sim::GpuStepper`). Each step hands the stepper the atoms at t, lets it move
//! its particles (the stepper owns their state), runs hole filling when due, then advances the
//! atoms to t + dt. The CPU stepper rebuilds the atom lookup each step, as the chapter rebuilds its
//! hash on the CPU every frame.

use crate::atoms::hash::BuildStats;
use crate::atoms::{AtomIndex, AtomStructure, Atoms};
use crate::field::{Field, FieldParams};
use crate::quality::metrics::{measure, uncovered, MetricSettings, Metrics};
use crate::scene::{Scene, SceneError};
use crate::source::AtomSource;
use crate::surface::{CountMode, FateClock, FateStats, StepConstants, SurfaceParticles};
use glam::DVec3;
use serde::Serialize;

/// Dispersion and rescue moves summed over a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct StepTotals {
    pub dispersed: u64,
    pub rescued: u64,
}

/// What moves the surface particles over one step's field. It owns the particle state; the
/// [`Simulation`] that drives it owns the atoms.
pub trait SurfaceStepper {
    /// What a step can fail with; it holds a scene error (a frame file that cannot be
    /// decoded when playback reaches it).
    type Error: std::error::Error + Send + Sync + From<SceneError> + 'static;

    /// One surface step of `dt` over the field of `atoms`, the atoms at the simulation's time.
    fn step(&mut self, atoms: &Atoms, dt: f64) -> Result<(), Self::Error>;

    /// One tracking substep of `dt` over the field of `atoms` ([`SurfaceParticles::track`]:
    /// the constraint and the integration alone).
    fn track(&mut self, atoms: &Atoms, dt: f64) -> Result<(), Self::Error>;

    /// The `k` substeps of `sub` seconds of a scene step over atoms that move on linearly: in
    /// substep j the field is that of `atoms` moved on by their velocities for j·sub seconds,
    /// a whole step ([`Self::step`]) first and then, where `tracking`, tracking substeps. A
    /// stepper that can do them at once does (the GPU stepper: one upload and one submission)
    /// and returns true; the default does nothing and returns false, and the caller steps one
    /// substep at a time, as the CPU reference does.
    fn moving_substeps(
        &mut self,
        _atoms: &Atoms,
        _k: u32,
        _sub: f64,
        _tracking: bool,
    ) -> Result<bool, Self::Error> {
        Ok(false)
    }

    /// After [`Self::moving_substeps`] did the substeps: its atoms moved on for all `k · sub`
    /// seconds are the step's atoms at t + dt (up to their velocities), which the fate pass
    /// that follows may take from there instead of from its argument's positions (the GPU
    /// stepper moves them on itself rather than upload them again).
    fn moved_to_end(&mut self) {}

    /// The atoms moved on since the last call to [`Self::step`] (the next step's atoms are new).
    fn atoms_changed(&mut self) {}

    /// The current particle state (the GPU stepper reads it back first).
    fn particles(&mut self) -> Result<&SurfaceParticles, Self::Error>;

    /// Applies `edit` to the particle state (the GPU stepper: to a read-back copy, then uploads
    /// it again) and returns what `edit` returns.
    fn edit_particles<R>(
        &mut self,
        edit: impl FnOnce(&mut SurfaceParticles) -> R,
    ) -> Result<R, Self::Error>;

    /// The fate pass ([`crate::surface::fate`]) over the field of `atoms`, for a scene step of
    /// `dt`, keeping at most the surface parameters' capacity.
    fn fate(&mut self, atoms: &Atoms, dt: f64) -> Result<(), Self::Error>;

    /// The fate pass's births and deaths over all steps, and the current count.
    fn fate_totals(&mut self) -> Result<FateStats, Self::Error>;

    /// Dispersion and rescue moves over all steps so far.
    fn totals(&mut self) -> Result<StepTotals, Self::Error>;

    /// Construction cost of the last atom hash built on the CPU (None for the other structures).
    fn last_hash(&self) -> Option<BuildStats>;

    /// Per-pass device time in ms summed over all steps, where the stepper measures it (the GPU
    /// stepper with timing on); empty otherwise.
    fn pass_times(&self) -> Vec<(&'static str, f64)> {
        Vec::new()
    }

    /// Starts the pass times afresh (after [`Simulation::settle`], so they cover scene steps only).
    fn reset_pass_times(&mut self) {}
}

/// The CPU reference stepper: builds the scene's atom lookup over each step's atoms and runs
/// [`SurfaceParticles::step`] on that field.
#[derive(Debug, Clone)]
pub struct CpuStepper {
    pub particles: SurfaceParticles,
    pub field: FieldParams,
    pub lookup: AtomStructure,
    pub totals: StepTotals,
    pub fate_totals: FateStats,
    pub last_hash: Option<BuildStats>,
}

impl CpuStepper {
    pub fn new(particles: SurfaceParticles, field: FieldParams, lookup: AtomStructure) -> Self {
        let (totals, fate_totals) = Default::default();
        Self { particles, field, lookup, totals, fate_totals, last_hash: None }
    }
}

impl SurfaceStepper for CpuStepper {
    /// The CPU stepper itself cannot fail; its steps fail only on the scene's files.
    type Error = SceneError;

    fn step(&mut self, atoms: &Atoms, dt: f64) -> Result<(), SceneError> {
        let index = AtomIndex::build(atoms, self.field.h_a, self.lookup);
        if let AtomIndex::Hash(h) = &index {
            self.last_hash = Some(h.stats);
        }
        self.particles.step(&Field::new(self.field, &index), dt, atoms.max_speed() * dt);
        self.totals.dispersed += self.particles.last.dispersed as u64;
        self.totals.rescued += self.particles.last.rescued as u64;
        Ok(())
    }

    fn track(&mut self, atoms: &Atoms, dt: f64) -> Result<(), SceneError> {
        let index = AtomIndex::build(atoms, self.field.h_a, self.lookup);
        self.particles.track(&Field::new(self.field, &index), dt, atoms.max_speed() * dt);
        Ok(())
    }

    fn fate(&mut self, atoms: &Atoms, dt: f64) -> Result<(), SceneError> {
        let index = AtomIndex::build(atoms, self.field.h_a, self.lookup);
        let p = &mut self.particles;
        let k = StepConstants::new(&p.params, &self.field);
        let capacity = p.params.capacity();
        let f = p.fate(&Field::new(self.field, &index), atoms, &k, dt, capacity);
        let t = &mut self.fate_totals;
        t.split += f.split;
        t.seeded += f.seeded;
        t.died_dense += f.died_dense;
        t.died_trapped += f.died_trapped;
        t.dropped += f.dropped;
        t.crowded += f.crowded;
        t.spared += f.spared;
        Ok(())
    }

    fn fate_totals(&mut self) -> Result<FateStats, SceneError> {
        Ok(FateStats { count: self.particles.len(), ..self.fate_totals })
    }

    fn particles(&mut self) -> Result<&SurfaceParticles, SceneError> {
        Ok(&self.particles)
    }

    fn edit_particles<R>(
        &mut self,
        edit: impl FnOnce(&mut SurfaceParticles) -> R,
    ) -> Result<R, SceneError> {
        Ok(edit(&mut self.particles))
    }

    fn totals(&mut self) -> Result<StepTotals, SceneError> {
        Ok(self.totals)
    }

    fn last_hash(&self) -> Option<BuildStats> {
        self.last_hash
    }
}

/// A scene being simulated by the surface stepper `S`.
#[derive(Debug, Clone)]
pub struct Simulation<S = CpuStepper> {
    pub scene: Scene,
    pub source: AtomSource,
    pub stepper: S,
    pub time: f64,
    pub steps: u64,
    /// Particles moved by hole filling, summed over all steps.
    pub filled_total: u64,
    /// Surface substeps of the last step (see [`crate::surface::SurfaceParams::atom_travel`]).
    pub last_substeps: u32,
    /// Wall seconds spent in hole filling (the particles read back, covered on the CPU,
    /// written again), summed over all steps: where a frame loop's time goes.
    pub fill_seconds: f64,
    /// Wall seconds spent advancing the atom source (a file sequence's interpolation and the
    /// wait for frames still being decoded), summed over all steps.
    pub source_seconds: f64,
    /// The time since the last fate pass ([`crate::surface::SurfaceParams::fate_interval`]).
    pub fate_clock: FateClock,
}

impl Simulation<CpuStepper> {
    /// The scene on the CPU reference stepper, settled ([`Self::settle`]).
    pub fn new(scene: Scene) -> Result<Self, SceneError> {
        let mut sim = Self::with_stepper(scene, |scene, atoms| {
            let p = SurfaceParticles::new(scene.surface.clone(), scene.field, atoms, scene.seed);
            Ok::<_, SceneError>(CpuStepper::new(p, scene.field, scene.lookup))
        })?;
        sim.settle()?;
        Ok(sim)
    }

    /// One step from t to t + dt (see [`Self::try_step`]); it fails only on a frame file that
    /// cannot be decoded.
    pub fn step(&mut self) -> Result<(), SceneError> {
        self.try_step()
    }

    /// The surface particles.
    pub fn surface(&self) -> &SurfaceParticles {
        &self.stepper.particles
    }

    /// The quality metrics of the current particles (see [`Self::try_metrics`]).
    pub fn metrics(&self) -> Metrics {
        self.measure(&self.stepper.particles)
    }
}

impl<S> Simulation<S> {
    pub fn atoms(&self) -> &Atoms {
        self.source.atoms()
    }

    /// The scene's lookup structure over the current atoms.
    pub fn index(&self) -> AtomIndex {
        AtomIndex::build(self.atoms(), self.scene.field.h_a, self.scene.lookup)
    }

    /// Whether a hole-filling pass runs at the end of the current step (never in the `area`
    /// count mode).
    pub fn fill_due(&self) -> bool {
        let (dt, every) = (self.scene.dt, self.scene.surface.fill_interval);
        // The area mode's seeds do its work there.
        self.scene.surface.count_mode == CountMode::Fixed
            && every > 0.0
            && ((self.time + dt) / every).floor() > (self.time / every).floor()
    }

    pub fn metric_settings(&self) -> MetricSettings {
        MetricSettings::for_scene(&self.scene, self.steps)
    }
}

impl<S: SurfaceStepper> Simulation<S> {
    /// The scene's atoms at t = 0 and the stepper `make` builds over them.
    pub fn with_stepper<E>(
        scene: Scene,
        make: impl FnOnce(&Scene, &Atoms) -> Result<S, E>,
    ) -> Result<Self, E>
    where
        E: From<SceneError>,
    {
        let source = AtomSource::from_scene(&scene)?;
        check_memory(&scene, source.atoms().len(), available_memory())?;
        let stepper = make(&scene, source.atoms())?;
        Ok(Self {
            scene,
            source,
            stepper,
            time: 0.0,
            steps: 0,
            filled_total: 0,
            last_substeps: 1,
            fill_seconds: 0.0,
            source_seconds: 0.0,
            fate_clock: FateClock::default(),
        })
    }

    /// The scene's `surface.settle` seconds of surface steps over the atoms of t = 0 held still
    /// (their velocities zero, so Eq. 2 does not move the surface), with the fate pass in the
    /// area mode; the scene's time and step count stay at 0. [`Self::new`] and the GPU's
    /// `gpu_simulation` run it once, before the first step.
    pub fn settle(&mut self) -> Result<(), S::Error> {
        let dt = self.scene.dt;
        let steps = (self.scene.surface.settle / dt).round() as usize;
        if steps == 0 {
            return Ok(());
        }
        self.hold_still(steps, dt, false)?;
        self.stepper.reset_pass_times();
        Ok(())
    }

    /// `steps` surface steps of `dt` over the current atoms held still (velocities zero), each
    /// with a fate pass in the area mode, before the step (`seed_first`) or after it.
    fn hold_still(&mut self, steps: usize, dt: f64, seed_first: bool) -> Result<(), S::Error> {
        if steps == 0 {
            return Ok(());
        }
        let still = at_rest(self.atoms());
        let area = self.scene.surface.count_mode == CountMode::Area;
        self.stepper.atoms_changed();
        for _ in 0..steps {
            if area && seed_first {
                self.stepper.fate(&still, dt)?;
            }
            self.stepper.step(&still, dt)?;
            if area && !seed_first {
                self.stepper.fate(&still, dt)?;
            }
        }
        // The next step sees the scene's own atoms (with their velocities) again.
        self.stepper.atoms_changed();
        Ok(())
    }

    /// Jumps a frame sequence to `t` (clamped to the sequence, rounded to a whole step) and
    /// settles the surface there ([`Self::settle`]: the particles follow the atoms of the new
    /// time, held still, for the scene's `settle` seconds). Returns false, and does nothing,
    /// for other sources: a simulated fluid has no time to jump to. The viewer's timeline.
    pub fn seek(&mut self, t: f64) -> Result<bool, S::Error> {
        let dt = self.scene.dt;
        let AtomSource::Frames(frames) = &mut self.source else {
            return Ok(false);
        };
        let steps = (t.clamp(0.0, frames.duration()) / dt).round();
        frames.set_time(steps * dt)?;
        self.time = steps * dt;
        self.steps = steps as u64;
        self.settle()?;
        Ok(true)
    }

    /// One step from t to t + dt. The surface particles are stepped on the field at t and the
    /// atoms' velocities over the step (Eq. 2's F^q·q̇ and D_env predict how the surface moves
    /// over dt), the atoms then standing at t + dt. Stepping the atoms first would leave the particles one step of
    /// surface motion ahead of the field they are measured against.
    ///
    /// The atoms advance first, by the whole step as always (so the source's own physics does not
    /// depend on the substeps), and the step takes [`Self::substeps`] of their motion from t to
    /// t + dt: k substeps (one where the atoms are slow) over atoms interpolated linearly from t
    /// to t + dt, with the velocity of that motion (with one, the atoms at t with it), so that
    /// Eq. 2 carries the particles onto the surface of t + dt; with
    /// [`crate::surface::SurfaceParams::tracking_substeps`] (off by default) all but the first are tracking
    /// substeps. Hole filling, when due, runs after
    /// the surface step.
    ///
    /// In the `area` count mode each step ends with the fate pass over the atoms at t + dt, so
    /// what a frame shows has been judged against the field it is measured in.
    pub fn try_step(&mut self) -> Result<(), S::Error> {
        let dt = self.scene.dt;
        let start = self.source.atoms().clone();
        let (continuous, set) = (self.source.continuous(), self.source.particle_set());
        let tracking = self.scene.surface.tracking_substeps;
        // Where the step ends on a frame of other particles, where the current ones go.
        let ahead = self.source.current_set_at(self.time + dt);
        let t = std::time::Instant::now();
        self.source.step(dt)?;
        self.source_seconds += t.elapsed().as_secs_f64();
        // The atoms at t + dt are other particles than those at t (emitted, deleted; the count
        // may be the same): their positions do not correspond atom by atom.
        let changed = self.source.particle_set() != set;
        let k = self.substeps(&start, changed);
        // A held frame stands still until it jumps: Eq. 2 sees its atoms at rest, so the
        // particles do not drift off it (the files' velocities only set the substeps, for the
        // jump). With the velocities the particles drifted: adherence RMS 0.064 h_a at the end
        // of a hold on the r0.02 dam break, 5e-5 at rest (GPU path, lavapipe, 2026-12-18).
        if k == 1 && !continuous {
            // Not the atoms with velocities that the last fate pass may have uploaded.
            self.stepper.atoms_changed();
            self.stepper.step(&at_rest(&start), dt)?;
            self.stepper.atoms_changed();
        } else if changed && !continuous {
            // A held frame jumps to one of other particles (no ids to match them by): the
            // substeps run over the new atoms as they are at t + dt, at rest, so the particles
            // catch up with the jump within the step.
            let end = at_rest(self.source.atoms());
            self.stepper.atoms_changed();
            for j in 0..k {
                substep(&mut self.stepper, tracking, &end, j, dt / k as f64)?;
            }
            self.stepper.atoms_changed();
        } else if changed {
            // Frames of other particles matched by id: the particles in both move on
            // continuously, only the new ones appear (and the vanished go) at t + dt. The
            // substeps run over the atoms of t moved on towards where their curves end at
            // t + dt (`AtomSource::current_set_at`: the new frame's positions for those in
            // it); the new set is the next step's. Over the new atoms held
            // at t + dt instead, the particles moved on at the atoms' velocities over a field
            // that stood still: on an emitter jet, adherence RMS 0.011–0.017 h_a at the frames,
            // against 0.0051–0.0066 so (2026-12-18).
            // They move as far as their curves take them by t + dt, not on at their velocity
            // at t (the same on a straight path; see the last branch).
            let sub = dt / k as f64;
            let mut start = start;
            if let Some(end) = ahead.filter(|e| e.len() == start.len()) {
                start.vel = start.pos.iter().zip(&end).map(|(a, b)| (*b - *a) / dt).collect();
            }
            let mut atoms = start.clone();
            self.stepper.atoms_changed();
            let batched = self.stepper.moving_substeps(&start, k, sub, tracking)?;
            for j in (0..k).filter(|_| !batched) {
                let s = j as f64 * sub;
                for ((p, a), v) in atoms.pos.iter_mut().zip(&start.pos).zip(&start.vel) {
                    *p = *a + *v * s;
                }
                substep(&mut self.stepper, tracking, &atoms, j, sub)?;
                self.stepper.atoms_changed();
            }
        } else {
            let sub = dt / k as f64;
            let end = self.source.atoms();
            let vel = start.pos.iter().zip(&end.pos).map(|(a, b)| (*b - *a) / dt).collect();
            let mut atoms = Atoms { pos: start.pos.clone(), vel };
            // The first substep's atoms are those at t, but with the velocity of the motion to
            // t + dt, not the source's at t (which a GPU stepper may hold already). One substep
            // too: Eq. 2 then carries the particles onto the surface of t + dt, where they are
            // measured and drawn. Over the source's velocities at t (a sequence's Hermite
            // tangents, which follow the files' velocities) the r0.02 dam break's slow first
            // 0.1 s had adherence RMS up to 0.0153 h_a, against 0.0001–0.0005 so (GPU path,
            // lavapipe, 2026-12-24).
            self.stepper.atoms_changed();
            // Substep j's atoms, start + (end − start)·j/k, are those at t moved on at that
            // velocity for j·sub seconds: a stepper that batches the substeps does so.
            let batched = self.stepper.moving_substeps(&atoms, k, sub, tracking)?;
            if batched {
                // start + (end − start) = end: the fate pass may take the atoms from there.
                self.stepper.moved_to_end();
            }
            for j in (0..k).filter(|_| !batched) {
                let s = j as f64 / k as f64;
                for ((p, a), b) in atoms.pos.iter_mut().zip(&start.pos).zip(&end.pos) {
                    *p = *a + (*b - *a) * s;
                }
                substep(&mut self.stepper, tracking, &atoms, j, sub)?;
                self.stepper.atoms_changed();
            }
        }
        if changed {
            // The set of atoms changed at t + dt: their new surface has no particles yet.
            self.hold_still(self.scene.surface.catch_up as usize, dt / k as f64, true)?;
        }
        if self.fill_due() {
            let t = std::time::Instant::now();
            self.filled_total += self.fill_holes()? as u64;
            self.fill_seconds += t.elapsed().as_secs_f64();
        }
        if self.scene.surface.count_mode == CountMode::Area {
            if let Some(since) = self.fate_clock.tick(dt, self.scene.surface.fate_interval) {
                self.stepper.fate(self.source.atoms(), since)?;
            }
        }
        self.time += dt;
        self.steps += 1;
        self.last_substeps = k;
        Ok(())
    }

    /// Surface substeps of the step from the atoms `start` (at t) to the current ones (at
    /// t + dt): enough that the fastest atom moves at most `surface.atom_travel · h_a` in one
    /// (1 for slow atoms), by its speed at t and by its displacement over the step. The second
    /// matters where an atom starts at rest and then moves fast, as a frame sequence's atoms do
    /// where the files jump: its speed at t alone would give one substep, and the particles
    /// would be left behind.
    ///
    /// Where the particle set `changed` over the step, by the speeds at t and at t + dt.
    fn substeps(&self, start: &Atoms, changed: bool) -> u32 {
        let dt = self.scene.dt;
        let end = self.source.atoms();
        let v_max = if !changed {
            let moved = (start.pos.iter().zip(&end.pos))
                .map(|(a, b)| (*b - *a).length())
                .fold(0.0, f64::max);
            start.max_speed().max(moved / dt)
        } else {
            start.max_speed().max(end.max_speed())
        };
        self.scene.surface.substeps(v_max, dt, self.scene.field.h_a)
    }

    /// One hole-filling pass on the current atoms (see
    /// [`crate::surface::SurfaceParams::fill_interval`]): reference points, half as many as
    /// particles, and those no particle covers receive the densest particles. Returns how many
    /// particles moved.
    pub fn fill_holes(&mut self) -> Result<usize, S::Error> {
        let h_a = self.scene.field.h_a;
        let seed = self.scene.seed ^ 0x6f11 ^ self.steps as u32;
        let n = (self.scene.surface.count / 2).max(64);
        let refs = {
            let index = self.index();
            let field = Field::new(self.scene.field, &index);
            crate::quality::isosurface::reference_samples(&field, self.atoms(), 0.25 * h_a, n, seed)
        };
        let k = StepConstants::new(&self.scene.surface, &self.scene.field);
        self.stepper.edit_particles(|p| {
            let bare = uncovered(&refs.points, &p.pos, k.splat_radius);
            p.fill_holes(&bare, &k)
        })
    }

    /// The quality metrics of the stepper's current particles.
    pub fn try_metrics(&mut self) -> Result<Metrics, S::Error> {
        let settings = self.metric_settings();
        let atoms = self.source.atoms();
        let index = AtomIndex::build(atoms, self.scene.field.h_a, self.scene.lookup);
        let field = Field::new(self.scene.field, &index);
        let particles = self.stepper.particles()?;
        Ok(measure(&field, atoms, &particles.pos, &settings))
    }

    fn measure(&self, particles: &SurfaceParticles) -> Metrics {
        let index = self.index();
        let field = Field::new(self.scene.field, &index);
        measure(&field, self.atoms(), &particles.pos, &self.metric_settings())
    }
}

/// Bytes of host memory per surface particle that a run may hold at most: the CPU reference's
/// state, its particle grid and the metrics' copies (about 435 B measured, at 65k and 262k
/// particles, `/usr/bin/time` on `simulate --steps 1`), and on the GPU path the staging and
/// readback copies (about 565 B measured the same way on lavapipe), with room to spare.
pub const BYTES_PER_PARTICLE: u64 = 1024;
/// Bytes of host memory per atom (positions, velocities, density, the lookup structures):
/// not measured, an upper bound. The check runs after the atoms are built, so they count twice:
/// it errs on the side of refusing.
pub const BYTES_PER_ATOM: u64 = 1024;

/// `atoms` at rest: their positions, velocities zero (for Eq. 2, atoms that do not move).
fn at_rest(atoms: &Atoms) -> Atoms {
    Atoms { pos: atoms.pos.clone(), vel: vec![DVec3::ZERO; atoms.len()] }
}

/// Surface substep `j` of a step, of `sub` seconds over `atoms`: a whole step, or with
/// `tracking` ([`crate::surface::SurfaceParams::tracking_substeps`]) a tracking one but for
/// the first.
fn substep<S: SurfaceStepper>(
    stepper: &mut S,
    tracking: bool,
    atoms: &Atoms,
    j: u32,
    sub: f64,
) -> Result<(), S::Error> {
    if j == 0 || !tracking {
        stepper.step(atoms, sub)
    } else {
        stepper.track(atoms, sub)
    }
}

/// Bytes in GiB, for messages.
pub fn gib(bytes: u64) -> f64 {
    bytes as f64 / (1u64 << 30) as f64
}

/// The host memory the system says it can still give (`MemAvailable` of `/proc/meminfo`), where
/// there is such a file.
pub fn available_memory() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib.saturating_mul(1024))
}

/// Refuses a scene whose surface particles (its capacity: the count, or the area mode's budget)
/// and atoms would need more host memory than `available` (bytes; `None`: not known, no check),
/// before anything that large is allocated.
pub fn check_memory(scene: &Scene, atoms: usize, available: Option<u64>) -> Result<(), SceneError> {
    let Some(available) = available else { return Ok(()) };
    let particles = scene.surface.capacity() as u64;
    let need = (particles.saturating_mul(BYTES_PER_PARTICLE))
        .saturating_add((atoms as u64).saturating_mul(BYTES_PER_ATOM));
    if need > available {
        return Err(SceneError::Invalid {
            origin: scene.name.clone(),
            message: format!(
                "{particles} surface particles and {atoms} atoms need about {:.1} GiB of memory, \
                 but {:.1} GiB are available: give fewer particles (--particles, surface.count, \
                 --budget) or atoms",
                gib(need),
                gib(available)
            ),
        });
    }
    Ok(())
}
