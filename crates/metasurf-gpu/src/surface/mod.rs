//! The GPU surface-particle system: create it from atoms and parameters, upload new atoms each
//! frame, `step(dt)`, read the particles back.
//!
//! How it works: one step records, top to bottom as Fig. 7-2 of the chapter,
//! 1. `atoms.grid`: the atom grid build (Grid variant; the hash variants were uploaded already);
//! 2. `particles.grid`: the particle grid build (cells ≥ h_p; its bounds also frame the raster view);
//! 3. `repulsion` (exact grid) or `raster.points` + `raster.splats` + `raster.gather` (§7.3.3);
//! 4. `constrain`; 5. `disperse`; 6. `integrate`.
//!
//! Each is a compute or render pass with its own timestamp pair, in one submission. The particle
//! state lives in struct-of-arrays buffers of vec4<f32> (see [`GpuSurfaceParticles::read_state`] for the
//! field of each). The CPU reference of every pass is metasurf_core::surface, and
//! [`GpuSurfaceParticles::write_state`] / [`GpuSurfaceParticles::read_state`] move a whole
//! [`SurfaceParticles`] in and out, so tests can run one pass on both and compare.

pub mod constrain;
pub mod disperse;
pub mod fate;
pub mod integrate;
pub mod raster_neighbours;
pub mod repulsion;

use crate::atoms::atoms_layout;
use crate::atoms::GpuAtoms;
use crate::device::context::GpuContext;
use crate::device::timing::PassTimer;
use crate::device::ComputePass;
use crate::device::{
    cast_vec, check_binding, dvec3s, read_buffer, read_ranges, storage, uniform, vec4s, vec4s_with,
    write,
};
use crate::error::{GpuError, SurfaceError};
use crate::gpu_data::SimParams;
use crate::grid::GridBuild;
use crate::surface::raster_neighbours::RasterNeighbours;
use glam::DVec3;
use metasurf_core::atoms::AtomStructure;
use metasurf_core::atoms::Atoms;
use metasurf_core::field::FieldParams;
use metasurf_core::surface::{
    initial_timers, CountMode, FateStats, StepConstants, SurfaceParams, SurfaceParticles,
};
use serde::Serialize;
use std::time::Instant;

/// The buffers the surface passes bind, borrowed from a [`GpuSurfaceParticles`] while it builds
/// its passes: the step's uniform, the particle state (named as in
/// `metasurf_core::surface::SurfaceParticles`; `force_sigma` packs force xyz and σ, `normal`
/// the normal and the curvature, `target` a dispersed particle's new position with w = moved),
/// the counters and the particle grid.
#[derive(Debug, Clone, Copy)]
pub struct SurfaceBuffers<'a> {
    pub params: &'a wgpu::Buffer,
    pub pos: &'a wgpu::Buffer,
    pub force_sigma: &'a wgpu::Buffer,
    pub d_rep: &'a wgpu::Buffer,
    pub vel: &'a wgpu::Buffer,
    pub normal: &'a wgpu::Buffer,
    pub distance: &'a wgpu::Buffer,
    pub timer: &'a wgpu::Buffer,
    pub target: &'a wgpu::Buffer,
    pub stats: &'a wgpu::Buffer,
    /// The particle grid (cells ≥ h_p): repulsion's neighbours, and in `sorted` the thread order
    /// of constrain (a permutation of 0..n).
    pub grid: &'a GridBuild,
    /// The particle capacity: the threads of the per-particle passes (the live count is `P.n`).
    pub n: u32,
}

/// The atom lookup a field pass binds as group 1: its layout and the structure to splice.
pub type AtomsGroup<'a> = (&'a wgpu::BindGroupLayout, AtomStructure);

/// How σ and the repulsion force find their neighbours.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum NeighbourSearch {
    /// Exact: a uniform grid of cells ≥ h_p, counting sort, 27-cell query (the default).
    Grid,
    /// The chapter's two-pass raster method on a `size`² viewport; loses hidden particles.
    Raster { size: u32 },
}

impl NeighbourSearch {
    pub fn name(&self) -> String {
        match self {
            Self::Grid => "grid".into(),
            Self::Raster { size } => format!("raster-{size}"),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct GpuOptions {
    pub atoms: AtomStructure,
    pub neighbours: NeighbourSearch,
    /// Read per-pass GPU times after each step (needs TIMESTAMP_QUERY; costs a sync per step).
    pub timing: bool,
}

impl Default for GpuOptions {
    fn default() -> Self {
        Self { atoms: AtomStructure::Grid, neighbours: NeighbourSearch::Grid, timing: false }
    }
}

/// One pass of a step, for running passes alone (tests) or all in order ([`GpuSurfaceParticles::step`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pass {
    AtomGrid,
    ParticleGrid,
    Repulsion,
    Constrain,
    Disperse,
    Integrate,
    /// The fate pass (area count mode only; it needs the particle grid over the current
    /// positions, so [`GpuSurfaceParticles::fate`] builds it first).
    Fate,
    /// `move_atoms` over the atoms of the last [`GpuSurfaceParticles::moving_steps`], for the
    /// uniform's `atom_time` (each substep of those, and [`GpuSurfaceParticles::fate_over_moved`]).
    MoveAtoms,
}

impl Pass {
    pub const STEP: [Pass; 6] = [
        Pass::AtomGrid,
        Pass::ParticleGrid,
        Pass::Repulsion,
        Pass::Constrain,
        Pass::Disperse,
        Pass::Integrate,
    ];

    /// A tracking substep (`SurfaceParticles::track`): the constraint and the integration over
    /// the atoms' new grid.
    pub const TRACK: [Pass; 3] = [Pass::AtomGrid, Pass::Constrain, Pass::Integrate];
}

/// Counters of the disperse pass (and the raster search's losses).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct GpuCounters {
    pub dispersed: u32,
    pub rescued: u32,
    pub unprojected: u32,
    /// Particles the raster search lost (hidden in another particle's pixel).
    pub lost: u32,
}

#[derive(Debug)]
pub struct GpuSurfaceParticles {
    device: wgpu::Device,
    queue: wgpu::Queue,
    pub options: GpuOptions,
    pub params: SurfaceParams,
    pub field: FieldParams,
    pub seed: u32,
    /// The particle count as the CPU last knew it (see [`Self::count`]); the GPU's own is in
    /// `count`, which the fate pass writes and every step copies into the uniforms.
    pub n: u32,
    count_known: bool,
    /// Room for this many particles in every per-particle buffer.
    pub capacity: u32,
    /// [0]: the live particle count.
    pub count: wgpu::Buffer,
    pub step_index: u32,
    /// Fate passes run so far (which atoms probe).
    pub fate_index: u32,
    /// The step's constants (core), from which `sim` was filled.
    constants: StepConstants,
    sim: SimParams,
    params_buf: wgpu::Buffer,
    pub pos: wgpu::Buffer,
    pub vel: wgpu::Buffer,
    pub d_rep: wgpu::Buffer,
    pub force_sigma: wgpu::Buffer,
    pub normal: wgpu::Buffer,
    pub distance: wgpu::Buffer,
    pub timer: wgpu::Buffer,
    pub target: wgpu::Buffer,
    pub stats: wgpu::Buffer,
    atoms_layout: wgpu::BindGroupLayout,
    pub atoms: GpuAtoms,
    pub particle_grid: GridBuild,
    repulsion: ComputePass,
    raster: Option<RasterNeighbours>,
    constrain: ComputePass,
    disperse: ComputePass,
    integrate: ComputePass,
    /// `move_atoms` over the buffers it was built for ([`Self::moving_steps`]), built on first
    /// use and again when the atoms' buffers change.
    move_atoms: Option<(ComputePass, [wgpu::Buffer; 3])>,
    /// The uniforms of a scene step's substeps, copied into `params_buf` before each
    /// ([`Self::moving_steps`]).
    params_seq: wgpu::Buffer,
    /// The fate pass, built on first use (area count mode) and again when a frame has more atoms.
    fate: Option<fate::FatePass>,
    /// Births and deaths of the fate pass over all steps.
    fate_stats: wgpu::Buffer,
    pass_timer: PassTimer,
    /// (pass, ms) of the last step, when timing is on.
    pub last_times: Vec<(&'static str, f64)>,
    /// The CPU's time spent on the steps so far (recording, submitting, uploading atoms).
    pub cpu: CpuSpent,
}

/// Timestamp pairs of one submission when timing is on: a scene step's batch of at most
/// `MAX_SUBSTEPS` surface substeps, each of `move_atoms`, the two grids and up to seven more
/// passes (the raster search's three for `repulsion`).
pub const TIMED_PASSES: u32 = 16 + 10 * metasurf_core::surface::MAX_SUBSTEPS;

/// Wall seconds that the CPU spent on a [`GpuSurfaceParticles`]' steps and fate passes: recording
/// their commands (from the encoder's creation to its end), submitting them, and uploading atoms
/// (converting them to f32 and handing them to the queue); and the submissions.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct CpuSpent {
    pub record: f64,
    pub submit: f64,
    pub upload: f64,
    pub submissions: u64,
}

impl GpuSurfaceParticles {
    /// Places `positions` (e.g. metasurf_core::surface::initial_placement) over `atoms`.
    pub fn new(
        ctx: &GpuContext,
        params: &SurfaceParams,
        field: &FieldParams,
        positions: &[DVec3],
        atoms: &Atoms,
        seed: u32,
        options: GpuOptions,
    ) -> Result<Self, GpuError> {
        let device = ctx.device.clone();
        let queue = ctx.queue.clone();
        let n = positions.len() as u32;
        if n == 0 {
            return Err(SurfaceError::NoParticles.into());
        }
        let capacity = (params.capacity().min(u32::MAX as usize) as u32).max(n);
        // The largest buffers (vec4 per particle, the particle grid's cells) must fit the adapter's
        // binding limit: say so rather than let wgpu panic on an oversized binding.
        let per = std::env::var("METASURF_PARTICLE_CELLS")
            .ok()
            .and_then(|v| v.parse::<u32>().ok())
            .unwrap_or(4)
            .clamp(1, 64);
        let cap = (per as u64 * capacity as u64).clamp(4096, 1 << 27) as u32;
        let need = (16 * capacity as u64).max(4 * (cap as u64 + 1)).max(16 * atoms.len() as u64);
        let what = || format!("{n} particles (room for {capacity}) and {} atoms", atoms.len());
        check_binding(&device, what, need)?;
        let sim = sim_params(params, field, n, atoms.len() as u32, seed, 0, 0.0, &options);
        let params_buf = uniform(&device, "metasurf.params", &sim);
        let v4 = |label: &str| storage(&device, label, capacity as u64 * 16);
        let pos = v4("metasurf.particles.pos");
        write(&queue, &pos, &vec4s(positions));
        let count = crate::device::storage_init(&device, "metasurf.particles.count", &[n]);
        let fate_stats = storage(&device, "metasurf.fate.stats", 32);
        let vel = v4("metasurf.particles.vel");
        let d_rep = v4("metasurf.particles.d_rep");
        let force_sigma = v4("metasurf.particles.force_sigma");
        let normal = v4("metasurf.particles.normal");
        let target = v4("metasurf.particles.target");
        let distance = storage(&device, "metasurf.particles.distance", capacity as u64 * 4);
        let timers: Vec<f32> =
            initial_timers(params, seed, n as usize).iter().map(|&t| t as f32).collect();
        let timer = storage(&device, "metasurf.particles.timer", capacity as u64 * 4);
        write(&queue, &timer, &timers);
        let stats = storage(&device, "metasurf.stats", 32);
        write(&queue, &distance, &vec![f32::INFINITY; n as usize]);
        let atoms_layout = atoms_layout(&device);
        let gatoms =
            GpuAtoms::new(&device, &queue, &atoms_layout, options.atoms, field.h_a, atoms)?;
        // `cap`: grid cells per particle (the grid's cell grows past h_p when the bounding box
        // needs more), 4 by default (the fastest of 2, 4, 8 and 16 for 1M particles on an H200,
        // 2026-12-13); METASURF_PARTICLE_CELLS overrides it (a tuning knob for `bench`).
        let particle_grid = GridBuild::with_capacity(
            &device,
            "particles.grid",
            &pos,
            None,
            (n, capacity),
            cap,
            params.h_p() as f32,
        )?;
        // Constrain runs in the particle grid's cell order. The grid starts as the identity and the
        // raster search never sorts it (it builds only the bounds), so there it stays the identity.
        let b = SurfaceBuffers {
            params: &params_buf,
            pos: &pos,
            force_sigma: &force_sigma,
            d_rep: &d_rep,
            vel: &vel,
            normal: &normal,
            distance: &distance,
            timer: &timer,
            target: &target,
            stats: &stats,
            grid: &particle_grid,
            n: capacity,
        };
        let repulsion = repulsion::repulsion(&device, &b)?;
        let raster = match options.neighbours {
            NeighbourSearch::Grid => None,
            NeighbourSearch::Raster { size } => {
                Some(RasterNeighbours::new(&device, ctx.float32_blend, &b, size)?)
            }
        };
        let atoms = (&atoms_layout, options.atoms);
        let constrain = constrain::constrain(&device, &b, atoms)?;
        let disperse = disperse::disperse(&device, &b, atoms)?;
        let integrate = integrate::integrate(&device, &b)?;
        let pass_timer =
            PassTimer::new(&device, &queue, ctx.timestamps && options.timing, TIMED_PASSES);
        let params_seq = storage(&device, "metasurf.params_seq", 16);
        Ok(Self {
            device,
            queue,
            options,
            params: params.clone(),
            field: *field,
            seed,
            n,
            count_known: true,
            capacity,
            count,
            step_index: 0,
            fate_index: 0,
            constants: StepConstants::new(params, field),
            sim,
            params_buf,
            pos,
            vel,
            d_rep,
            force_sigma,
            normal,
            distance,
            timer,
            target,
            stats,
            atoms_layout,
            atoms: gatoms,
            particle_grid,
            repulsion,
            raster,
            constrain,
            disperse,
            integrate,
            move_atoms: None,
            params_seq,
            fate: None,
            fate_stats,
            pass_timer,
            last_times: Vec::new(),
            cpu: CpuSpent::default(),
        })
    }

    /// Uploads this frame's atoms (for the hash variants, builds the hash on the CPU first).
    pub fn upload_atoms(&mut self, atoms: &Atoms) -> Result<(), GpuError> {
        let t = Instant::now();
        self.sim.m = atoms.len() as u32;
        let r = self.atoms.upload(&self.device, &self.queue, &self.atoms_layout, atoms);
        self.cpu.upload += t.elapsed().as_secs_f64();
        r
    }

    /// Reads the atoms in place from another pass's buffers from now on (the GPU fluid's
    /// positions and velocities, `m` atoms; see [`GpuAtoms::use_buffers`]): each step builds the
    /// atom grid over them and nothing is uploaded.
    pub fn use_atom_buffers(
        &mut self,
        pos: &wgpu::Buffer,
        vel: &wgpu::Buffer,
        m: u32,
    ) -> Result<(), GpuError> {
        self.sim.m = m;
        self.atoms.use_buffers(&self.device, &self.atoms_layout, pos, vel, m)
    }

    /// One whole step (Fig. 7-2) of `dt` seconds, the atom grid build included.
    pub fn step(&mut self, dt: f64) -> Result<(), GpuError> {
        self.run(&Pass::STEP, dt)?;
        self.step_index = self.step_index.wrapping_add(1);
        Ok(())
    }

    /// Changes the step's parameters from the next step on (the viewer's panel): those that size
    /// no buffer and no grid (φ, k_rep, damping, dispersion and its interval, the threshold
    /// scale, the splat factor, the step bounds, the rescue distance, the atom travel). The
    /// spacing, h_p, count, count mode and budget size the buffers and the particle grid:
    /// changing them is an error ([`SurfaceError::NotLive`]); they take a new surface.
    pub fn set_params(&mut self, p: &SurfaceParams) -> Result<(), GpuError> {
        let old = &self.params;
        let fixed = [
            ("the spacing", p.spacing == old.spacing),
            ("h_p", p.h_p_factor == old.h_p_factor),
            ("the particle count", p.count == old.count),
            ("the count mode", p.count_mode == old.count_mode),
            ("the budget", p.budget == old.budget),
        ];
        if let Some((what, _)) = fixed.iter().find(|(_, same)| !same) {
            return Err(SurfaceError::NotLive(what).into());
        }
        let s = &self.sim;
        let (n, m, step, dt) = (s.n, s.m, s.step, f64::from(s.dt));
        self.sim = sim_params(p, &self.field, n, m, self.seed, step, dt, &self.options);
        self.constants = StepConstants::new(p, &self.field);
        self.params = p.clone();
        Ok(())
    }

    /// The step constants as the next step writes them to its uniform (the viewer's test
    /// checks its panel against them).
    pub fn sim_params(&self) -> &SimParams {
        &self.sim
    }

    /// The next steps' integration bound, over atoms whose fastest moves `atom_travel` (world
    /// units) in a step: `StepConstants::step_bound` (core), as the CPU step takes it.
    pub fn set_atom_travel(&mut self, atom_travel: f64) {
        self.sim.max_step = self.constants.step_bound(atom_travel) as f32;
    }

    /// One step over the atoms (and atom grid) already on the GPU: every pass but the atom grid.
    pub fn step_without_atoms(&mut self, dt: f64) -> Result<(), GpuError> {
        self.run(&Pass::STEP[1..], dt)?;
        self.step_index = self.step_index.wrapping_add(1);
        Ok(())
    }

    /// A tracking substep of `dt` ([`Pass::TRACK`], as `SurfaceParticles::track`): the
    /// constraint with D_rep decaying and no repulsion impulse (`SimParams::tracking`), and the
    /// integration; the step index stays. With `atom_grid` false the atom grid is the one already built. The fate
    /// pass then builds its particle grid afresh (the particles moved since the step's).
    pub fn track(&mut self, dt: f64, atom_grid: bool) -> Result<(), GpuError> {
        let passes = if atom_grid { &Pass::TRACK[..] } else { &Pass::TRACK[1..] };
        self.sim.tracking = 1;
        let r = self.run(passes, dt);
        self.sim.tracking = 0;
        r?;
        Ok(())
    }

    /// Records and submits `passes` in the order given, with this step's constants.
    pub fn run(&mut self, passes: &[Pass], dt: f64) -> Result<(), GpuError> {
        self.sim.dt = dt as f32;
        self.sim.step = self.step_index;
        write(&self.queue, &self.params_buf, &[self.sim]);
        let started = Instant::now();
        let mut enc = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("metasurf.step"),
        });
        self.pass_timer.begin();
        self.record(&mut enc, passes);
        self.submit(enc, started)
    }

    /// The `k` surface substeps of `dt` each of a scene step over atoms that move on linearly,
    /// in one submission with one upload: in substep j the field is that of `atoms` moved on by
    /// their velocities for j·dt seconds (`move_atoms`), as the CPU's substeps place them, then
    /// the atom grid and the step's passes ([`Pass::STEP`]; [`Pass::TRACK`] after the first
    /// where `tracking`). Each substep's uniform is copied from `params_seq` in the encoder, the
    /// live count over it as in [`Self::run`]. Returns false, having done nothing, where it
    /// cannot run: over the hash structures, which are built on the CPU per substep. Timed,
    /// each stage of each substep is a pass with its timestamps ([`TIMED_PASSES`] hold the
    /// most substeps), summed by name. The step bound is the caller's
    /// ([`Self::set_atom_travel`]), as for [`Self::step`].
    pub fn moving_steps(
        &mut self,
        atoms: &Atoms,
        k: u32,
        dt: f64,
        tracking: bool,
    ) -> Result<bool, GpuError> {
        let t = Instant::now();
        let uploaded =
            self.atoms.upload_moving(&self.device, &self.queue, &self.atoms_layout, atoms)?;
        self.cpu.upload += t.elapsed().as_secs_f64();
        if !uploaded {
            return Ok(false);
        }
        self.sim.m = atoms.len() as u32;
        let Some(bufs) = self.atoms.moving_buffers() else { return Ok(false) };
        let built = self.move_atoms.as_ref().is_some_and(|(_, b)| b.iter().eq(bufs));
        if !built {
            let entries = [
                crate::device::Entry::uniform("P", &self.params_buf),
                crate::device::Entry::read("base_pos", bufs[0]),
                crate::device::Entry::read("atom_vel", bufs[1]),
                crate::device::Entry::read_write("atom_pos", bufs[2]),
            ];
            let pass = ComputePass::new(&self.device, "move_atoms", &entries, None, self.sim.m)?;
            self.move_atoms = Some((pass, bufs.map(|b| b.clone())));
        }
        let started = Instant::now();
        let mut enc = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("metasurf.moving_steps"),
        });
        let mut batch = self.begin_steps(k);
        for j in 0..k {
            let whole = j == 0 || !tracking;
            let at = f64::from(j) * dt;
            self.record_step(&mut enc, &mut batch, dt, whole, at, &[Pass::MoveAtoms])?;
        }
        self.end_steps(batch);
        self.submit(enc, started)?;
        Ok(true)
    }

    /// Starts a batch of at most `most` surface steps recorded into one encoder
    /// ([`Self::record_step`]), each over its own uniform, copied from `params_seq` in the
    /// encoder (a queue write of the uniform would give every step of the submission the
    /// last one); [`Self::end_steps`] writes those uniforms before the caller submits.
    pub fn begin_steps(&mut self, most: u32) -> StepBatch {
        let size = size_of::<SimParams>() as u64;
        if self.params_seq.size() < size * u64::from(most) {
            let bytes = size * u64::from(most.next_power_of_two());
            self.params_seq = storage(&self.device, "metasurf.params_seq", bytes);
        }
        self.pass_timer.begin();
        StepBatch { seq: Vec::with_capacity(most as usize), most }
    }

    /// Records into `enc` a step of `dt` of `batch`: a whole one ([`Pass::STEP`], the step
    /// index moving on) or, `whole` false, a tracking substep ([`Pass::TRACK`]), after the
    /// passes `before` (e.g. [`Pass::MoveAtoms`], the atoms moved on for `atom_time`
    /// seconds). Leaves no compute pass open on `enc`, so that other work can be recorded
    /// between steps. More steps than the batch was begun for are an error.
    pub fn record_step(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        batch: &mut StepBatch,
        dt: f64,
        whole: bool,
        atom_time: f64,
        before: &[Pass],
    ) -> Result<(), GpuError> {
        let j = batch.seq.len() as u32;
        if j >= batch.most {
            return Err(SurfaceError::BatchFull(batch.most).into());
        }
        let mut p = self.sim;
        p.dt = dt as f32;
        p.step = self.step_index;
        p.tracking = u32::from(!whole);
        p.atom_time = atom_time as f32;
        batch.seq.push(p);
        if whole {
            self.step_index = self.step_index.wrapping_add(1);
        }
        let size = size_of::<SimParams>() as u64;
        self.pass_timer.end_pass();
        enc.copy_buffer_to_buffer(&self.params_seq, u64::from(j) * size, &self.params_buf, 0, size);
        let passes = if whole { &Pass::STEP[..] } else { &Pass::TRACK[..] };
        self.record(enc, &[before, passes].concat());
        self.pass_timer.end_pass();
        Ok(())
    }

    /// Ends `batch`: writes its steps' uniforms (queued before the caller's next submission,
    /// which must hold the batch's encoder), and keeps the last step's constants.
    pub fn end_steps(&mut self, batch: StepBatch) {
        self.pass_timer.end_pass();
        write(&self.queue, &self.params_seq, &batch.seq);
        self.sim = batch.seq.last().copied().unwrap_or(self.sim);
        self.sim.tracking = 0;
        self.sim.atom_time = 0.0;
    }

    /// Whether the passes are timed (a batch of many steps would pass [`TIMED_PASSES`]).
    pub fn timed(&self) -> bool {
        self.pass_timer.enabled()
    }

    /// Records `passes` in the order given, over the uniform in `params_buf` with the GPU's
    /// live count copied over it.
    fn record(&mut self, enc: &mut wgpu::CommandEncoder, passes: &[Pass]) {
        self.pass_timer.end_pass();
        enc.clear_buffer(&self.stats, 0, Some(16));
        // The live count is the GPU's: over the CPU's copy in the uniform just written.
        enc.copy_buffer_to_buffer(&self.count, 0, &self.params_buf, 0, 4);
        for p in passes {
            match p {
                Pass::AtomGrid => self.atoms.encode(enc, &mut self.pass_timer),
                Pass::ParticleGrid if self.raster.is_some() => {
                    self.particle_grid.encode_bounds(enc, &mut self.pass_timer, "particles.bounds")
                }
                Pass::ParticleGrid => {
                    self.particle_grid.encode(enc, &mut self.pass_timer, "particles.grid")
                }
                Pass::Repulsion => match &self.raster {
                    Some(r) => r.encode(enc, &mut self.pass_timer),
                    None => self.repulsion.encode(enc, &mut self.pass_timer, None),
                },
                Pass::Constrain => {
                    self.constrain.encode(enc, &mut self.pass_timer, Some(&self.atoms.bind))
                }
                Pass::Disperse => {
                    self.disperse.encode(enc, &mut self.pass_timer, Some(&self.atoms.bind))
                }
                Pass::Integrate => self.integrate.encode(enc, &mut self.pass_timer, None),
                Pass::Fate => self.encode_fate(enc),
                Pass::MoveAtoms => {
                    if let Some((pass, _)) = &self.move_atoms {
                        pass.encode(enc, &mut self.pass_timer, None);
                    }
                }
            }
        }
    }

    /// Ends the encoder's passes, resolves its timestamps, submits it and (timing on) reads
    /// the pass times back; adds the CPU's time recording it (since `started`) and submitting
    /// it to `cpu`.
    fn submit(&mut self, mut enc: wgpu::CommandEncoder, started: Instant) -> Result<(), GpuError> {
        self.pass_timer.resolve(&mut enc);
        let commands = enc.finish();
        let t = Instant::now();
        self.queue.submit([commands]);
        self.cpu.record += (t - started).as_secs_f64();
        self.cpu.submit += t.elapsed().as_secs_f64();
        self.cpu.submissions += 1;
        if self.pass_timer.enabled() {
            self.last_times = self.pass_timer.read(&self.device, &self.queue)?;
        }
        Ok(())
    }

    /// The fate pass (area count mode) for a scene step of `dt`: the particle grid over the
    /// current positions, then births and deaths (see [`fate`]). The count stays on the GPU.
    pub fn fate(&mut self, dt: f64) -> Result<(), GpuError> {
        self.fate_over(dt, false)
    }

    /// [`Self::fate`] over the atoms of the last [`Self::moving_steps`] moved on for `t`
    /// seconds (`move_atoms`), gridded in the same submission: for a scene step whose atoms at
    /// t + dt are those at t moved on at the step's velocities, so that they are not uploaded
    /// again. The GPU then holds their positions at t + dt with the velocities of the step's
    /// motion, not the source's.
    pub fn fate_over_moved(&mut self, dt: f64, t: f64) -> Result<(), GpuError> {
        if self.move_atoms.is_none() {
            return self.fate_over(dt, false);
        }
        self.sim.atom_time = t as f32;
        let r = self.fate_passes(dt, &[Pass::MoveAtoms, Pass::AtomGrid, Pass::Fate]);
        self.sim.atom_time = 0.0;
        r
    }

    /// [`Self::fate`], with the atom grid built first in the same submission where `atom_grid`
    /// (over atoms just uploaded).
    pub fn fate_over(&mut self, dt: f64, atom_grid: bool) -> Result<(), GpuError> {
        let passes: &[Pass] = if atom_grid { &[Pass::AtomGrid, Pass::Fate] } else { &[Pass::Fate] };
        self.fate_passes(dt, passes)
    }

    /// The fate pass (built for the atoms' buffers if need be) after `passes`' others.
    fn fate_passes(&mut self, dt: f64, passes: &[Pass]) -> Result<(), GpuError> {
        let (atoms_in, m) = self.atoms.positions();
        let fits = self.fate.as_ref().is_some_and(|f| f.atom_slots >= m && f.atoms_in == *atoms_in);
        if !fits {
            let atoms_in = atoms_in.clone();
            let slots = m.saturating_add(m / 4).max(1);
            let layout = (&self.atoms_layout, self.options.atoms);
            let stats = self.fate_stats.clone();
            let pass = fate::FatePass::new(
                &self.device,
                &self.buffers(),
                layout,
                &atoms_in,
                slots,
                &self.count,
                stats,
            )?;
            self.fate = Some(pass);
        }
        if let Some(f) = &self.fate {
            let (sigma, spacing) = (self.params.even_sigma(), self.params.spacing);
            f.set(&self.queue, m, sigma, dt, spacing, self.fate_index);
        }
        self.run(passes, dt)?;
        self.fate_index = self.fate_index.wrapping_add(1);
        Ok(())
    }

    fn encode_fate(&mut self, enc: &mut wgpu::CommandEncoder) {
        let Some(f) = &self.fate else { return };
        // Over the current positions: the step's grid saw those of its last substep's start.
        self.particle_grid.encode(enc, &mut self.pass_timer, "fate.grid");
        f.encode(enc, &mut self.pass_timer, &self.atoms.bind);
        self.pass_timer.end_pass();
        enc.copy_buffer_to_buffer(&self.count, 0, &self.params_buf, 0, 4);
        enc.copy_buffer_to_buffer(&self.count, 0, &self.particle_grid.params, 0, 4);
        self.count_known = false;
    }

    /// The buffers the passes bind.
    fn buffers(&self) -> SurfaceBuffers<'_> {
        SurfaceBuffers {
            params: &self.params_buf,
            pos: &self.pos,
            force_sigma: &self.force_sigma,
            d_rep: &self.d_rep,
            vel: &self.vel,
            normal: &self.normal,
            distance: &self.distance,
            timer: &self.timer,
            target: &self.target,
            stats: &self.stats,
            grid: &self.particle_grid,
            n: self.capacity,
        }
    }

    /// The live particle count, read back from the GPU if a fate pass changed it since the CPU
    /// last knew it.
    pub fn count(&mut self) -> Result<u32, GpuError> {
        if !self.count_known {
            let c: Vec<u32> = read_buffer(&self.device, &self.queue, &self.count, 1, "the count")?;
            self.n = c[0];
            self.sim.n = self.n;
            self.count_known = true;
        }
        Ok(self.n)
    }

    /// The fate pass's births and deaths over all steps, and the live count.
    pub fn fate_totals(&mut self) -> Result<FateStats, GpuError> {
        let count = self.count()? as usize;
        let c: Vec<u32> = read_buffer(&self.device, &self.queue, &self.fate_stats, 7, "fate")?;
        let u = |k: usize| c[k] as usize;
        Ok(FateStats {
            split: u(0),
            seeded: u(1),
            died_dense: u(2),
            died_trapped: u(3),
            dropped: u(4),
            crowded: u(5),
            spared: u(6),
            count,
        })
    }

    /// Waits for all submitted work.
    pub fn wait(&self) -> Result<(), GpuError> {
        crate::device::readback::wait_for(&self.device, wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::readback("the queue", e))
    }

    /// This step's and the running totals of the disperse/raster counters.
    pub fn counters(&self) -> Result<(GpuCounters, GpuCounters), GpuError> {
        let c: Vec<u32> = read_buffer(&self.device, &self.queue, &self.stats, 8, "counters")?;
        let f = |o: usize| GpuCounters {
            dispersed: c[o],
            rescued: c[o + 1],
            unprojected: c[o + 2],
            lost: c[o + 3],
        };
        Ok((f(0), f(4)))
    }

    /// Uploads a whole CPU state (positions, velocities, D_rep, σ and force, normal and curvature,
    /// distance, timers, step index, seed).
    pub fn write_state(&mut self, s: &SurfaceParticles) -> Result<(), GpuError> {
        if s.is_empty() || s.len() > self.capacity as usize {
            return Err(SurfaceError::CountMismatch { state: s.len(), gpu: self.capacity }.into());
        }
        let q = &self.queue;
        let n = s.len() as u32;
        write(q, &self.count, &[n]);
        write(q, &self.particle_grid.params, &[n]);
        (self.n, self.sim.n, self.count_known) = (n, n, true);
        self.fate_index = s.fate_index;
        let to_f32 = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
        let moved: Vec<f64> = s.moved.iter().map(|&m| f64::from(u8::from(m))).collect();
        // Unmoved particles have target 0 (w = 0: integrate ignores the xyz).
        let target: Vec<_> = s.pos.iter().zip(&moved).map(|(p, &m)| *p * m).collect::<Vec<_>>();
        write(q, &self.pos, &vec4s(&s.pos));
        write(q, &self.vel, &vec4s(&s.vel));
        write(q, &self.d_rep, &vec4s(&s.d_rep));
        write(q, &self.force_sigma, &vec4s_with(&s.force, &s.sigma));
        write(q, &self.normal, &vec4s_with(&s.normal, &s.curvature));
        write(q, &self.distance, &to_f32(&s.distance));
        write(q, &self.timer, &to_f32(&s.timer));
        write(q, &self.target, &vec4s_with(&target, &moved));
        self.step_index = s.step_index;
        self.seed = s.seed;
        self.sim.seed = s.seed;
        Ok(())
    }

    /// Reads the whole state back into `s` (all its arrays take the GPU's count).
    pub fn read_state(&mut self, s: &mut SurfaceParticles) -> Result<(), GpuError> {
        let n = self.count()?;
        let (v4, f1) = (16 * n as u64, 4 * n as u64);
        let raw = read_ranges(
            &self.device,
            &self.queue,
            &[
                (&self.pos, 0, v4),
                (&self.vel, 0, v4),
                (&self.d_rep, 0, v4),
                (&self.force_sigma, 0, v4),
                (&self.normal, 0, v4),
                (&self.distance, 0, f1),
                (&self.timer, 0, f1),
                (&self.target, 0, v4),
            ],
            "the particle state",
        )?;
        let vec4 = |k: usize| cast_vec::<[f32; 4]>(&raw[k]);
        let scalar = |k: usize| cast_vec::<f32>(&raw[k]).iter().map(|&x| x as f64).collect();
        s.pos = dvec3s(&vec4(0));
        s.vel = dvec3s(&vec4(1));
        s.d_rep = dvec3s(&vec4(2));
        let force_sigma = vec4(3);
        s.force = dvec3s(&force_sigma);
        s.sigma = force_sigma.iter().map(|r| r[3] as f64).collect();
        let nrm = vec4(4);
        s.normal = dvec3s(&nrm);
        s.curvature = nrm.iter().map(|r| r[3] as f64).collect();
        s.distance = scalar(5);
        s.timer = scalar(6);
        s.moved = vec4(7).iter().map(|t| t[3] != 0.0).collect();
        s.step_index = self.step_index;
        s.fate_index = self.fate_index;
        Ok(())
    }

    /// Positions only.
    pub fn read_positions(&mut self) -> Result<Vec<DVec3>, GpuError> {
        let n = self.count()? as usize;
        Ok(dvec3s(&read_buffer(&self.device, &self.queue, &self.pos, n, "positions")?))
    }

    /// The SimParams uniform of the last step (the ray tracer's field constants).
    pub fn params_buffer(&self) -> &wgpu::Buffer {
        &self.params_buf
    }

    /// The layout of the atom lookup's bind group.
    pub fn atoms_layout(&self) -> &wgpu::BindGroupLayout {
        &self.atoms_layout
    }

    pub fn device(&self) -> &wgpu::Device {
        &self.device
    }

    pub fn queue(&self) -> &wgpu::Queue {
        &self.queue
    }

    /// Raster accumulation format, where the raster search is on.
    pub fn raster_format(&self) -> Option<wgpu::TextureFormat> {
        self.raster.as_ref().map(|r| r.acc_format)
    }
}

/// Surface steps being recorded into one encoder, each with its own uniform
/// ([`GpuSurfaceParticles::begin_steps`]).
#[derive(Debug)]
pub struct StepBatch {
    seq: Vec<SimParams>,
    most: u32,
}

/// The constants of one step in GPU form: every derived value comes from core's
/// [`StepConstants`], the one place they are computed.
pub fn sim_params(
    p: &SurfaceParams,
    f: &FieldParams,
    n: u32,
    m: u32,
    seed: u32,
    step: u32,
    dt: f64,
    o: &GpuOptions,
) -> SimParams {
    let k = StepConstants::new(p, f);
    SimParams {
        n,
        m,
        seed,
        step,
        h_a: k.h_a as f32,
        fa: k.field_scale as f32,
        iso: k.iso as f32,
        eps: k.eps as f32,
        h_p: k.h_p as f32,
        fp: k.repulsion_scale as f32,
        dt: dt as f32,
        damping: p.damping as f32,
        feedback: p.feedback as f32,
        splat_radius: k.splat_radius as f32,
        max_step: k.max_step as f32,
        rescue_dist: k.rescue_distance as f32,
        dispersion: p.dispersion as u32,
        disp_interval: p.dispersion_interval as f32,
        threshold: k.threshold as f32,
        proj_tol: k.project_tol as f32,
        proj_max_step: k.project_max_step as f32,
        raster_size: match o.neighbours {
            NeighbourSearch::Raster { size } => size,
            NeighbourSearch::Grid => 0,
        },
        proj_iterations: k.project_iterations,
        count_mode: u32::from(p.count_mode == CountMode::Area),
        min_gradient: k.min_gradient as f32,
        tracking: 0,
        atom_time: 0.0,
        _pad: 0,
    }
}
