//! The fluid on the GPU: position-based fluids, the passes of `metasurf_core::source::pbf` by the
//! same names (`fluid.predict`, `fluid.grid` and `fluid.neighbours` (the reference's
//! `neighbours`, with the slots' start state in cell order), `fluid.lambda`, `fluid.delta`, `fluid.update`), in
//! `shaders/fluid/pbf.wgsl`.
//!
//! How it works: the atoms live in [`GpuFluid::pos`] and [`GpuFluid::vel`] (vec4). A substep
//! predicts into `pred`, builds the exact uniform grid over it ([`GridBuild`], cells ≥ h/2),
//! runs the constraint iterations in the grid's cell order (λ from `cur` into `packed`, each
//! slot's position with its λ, and δ from `packed` back into `cur`),
//! and the update writes the new velocities and positions in that cell order too, keeping the
//! substep's start in `start` and its displacement velocity in `motion` (what the surface
//! steps over: `live.rs`). So the atoms are kept sorted by cell, a substep behind, and the
//! next substep's predict, grid build and update read and write nearly in order (at 1M atoms,
//! writing back in the atoms' own order made the update 5× its 265k time: scattered writes);
//! `ids` holds the atom at each position, and [`GpuFluid::read`] puts them back in the atoms'
//! own order. A step of `dt` records all its substeps into one command buffer; nothing crosses
//! the bus unless something reads the atoms back.

use crate::device::timing::PassTimer;
use crate::device::{
    compute_pipeline, encode_pipeline, read_ranges, storage, storage_init, uniform, vec4s, write,
    ComputeStage, Entry, PendingRead,
};
use crate::error::{FluidError, GpuError};
use crate::gpu_data::{FluidParams, GridInfo};
use crate::grid::GridBuild;
use metasurf_core::atoms::Atoms;
use metasurf_core::kernels::{Poly6, Spiky};
use metasurf_core::source::pbf::{DepthFollow, PbfConstants, PbfFluid, PbfParams};
use metasurf_core::source::sph::Container;

/// The most attractor wells a GPU fluid takes (`FluidParams::well` holds two vec4 per well).
pub const MAX_WELLS: usize = 4;

/// Neighbours kept per atom and substep (4 bytes each). At rest an atom has ~33 within h = 2
/// spacings (the sphere of radius 2 holds 33.5 lattice sites), and PBF keeps the density within
/// a few % of rest, so 128 leaves room for atoms packed 3.9× denser (random atoms clamped onto
/// a cylinder's wall in the tests reached 97, past the 96 kept before); a count above it would
/// lose neighbours, and [`GpuFluid::most_neighbours`] tells (the tests check it). At 1M atoms
/// the lists take 512 MB. Past 4,194,303 atoms the lists pass the 2 GiB that one storage binding
/// holds on common drivers (NVIDIA: 2^31 − 4 bytes), so a fluid that large keeps as many slots
/// as fit the device's limit ([`neighbour_slots`]).
pub const MAX_NEIGHBOURS: u32 = 128;

/// An atom counts for [`TopSpeed::dense`] where its density (at the last `lambda` pass) is at
/// least this fraction of the rest density (`FluidParams::dense_density`).
pub const DENSE_FRACTION: f64 = 0.5;

/// The largest atom speeds of a request ([`GpuFluid::top_speed`]), m/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TopSpeed {
    /// Over every atom.
    pub all: f64,
    /// Over the atoms at least [`DENSE_FRACTION`] as dense as at rest: the bulk and its surface
    /// layer (a surface atom has about half its neighbours), not an atom flying alone (0.2 of
    /// the rest density with h = 2 spacings) or a loose pair, which have no isosurface of
    /// their own at iso 0.5, and whose speed would set a whole frame's surface substeps. (At
    /// 1/120 s substeps, before the CFL number, the CPU `PbfFluid` threw atoms off at 7–35 m/s
    /// from a dam break whose 99.9th percentile was ≤ 5 m/s: dam-break-1m at full size, 0.1–0.2
    /// s, 2026-12-23; on the GPU the fastest were dense atoms packed at the walls.)
    pub dense: f64,
    /// The largest |v| after XSPH (the fluid's own velocity, which the next substep moves the
    /// atoms by), over every atom: it sets the fluid's substeps (`PbfParams::substeps_for`), as
    /// the CPU's `Atoms::max_speed` does there. The motion's speed (`all`) holds the position
    /// corrections too, which grow as the substeps shorten: taken for the CFL number it made
    /// the substeps shorten themselves (13 substeps of a 0.01 s step at 0.1 s of the
    /// 1.33M-atom dam break, H200, 2026-12-23).
    pub velocity: f64,
    /// The deepest fluid (m) that `fluid.depth` measured since the last request
    /// ([`GpuFluid::encode_depth`]; 0 where none ran): the substep follows it
    /// ([`GpuFluid::follow_depth`]).
    pub depth: f64,
}

/// The fewest neighbour slots a GPU fluid runs with: at rest an atom has ~33 neighbours, and
/// PBF lets the density swing by a few tens of %, so 64 still leaves room for atoms packed
/// nearly twice as dense.
pub const MIN_NEIGHBOURS: u32 = 64;

/// The neighbour slots per atom for `m` atoms under a storage binding limit of `limit` bytes:
/// [`MAX_NEIGHBOURS`], or as many as fit when the lists (4 bytes a slot) would pass the limit.
/// Fewer than [`MIN_NEIGHBOURS`] is an error naming the most atoms that fit.
pub fn neighbour_slots(m: u32, limit: u64) -> Result<u32, FluidError> {
    let fit = limit / (4 * u64::from(m.max(1)));
    if fit >= u64::from(MIN_NEIGHBOURS) {
        Ok(fit.min(u64::from(MAX_NEIGHBOURS)) as u32)
    } else {
        Err(FluidError::TooManyAtoms { m, most: limit / (4 * u64::from(MIN_NEIGHBOURS)), limit })
    }
}

const STAGES: [&str; 7] = [
    "cs_predict",
    "cs_lambda",
    "cs_delta",
    "cs_update",
    "cs_neighbours_lambda",
    "cs_advance",
    "cs_depth",
];

/// A PBF fluid on the GPU.
#[derive(Debug)]
pub struct GpuFluid {
    /// Atoms.
    pub m: u32,
    /// Neighbour slots kept per atom ([`neighbour_slots`]).
    pub slots: u32,
    /// Positions and velocities (vec4, xyz), in the last substep's cell order (`ids`).
    pub pos: wgpu::Buffer,
    pub vel: wgpu::Buffer,
    /// The density at the last `lambda` pass (f32, the same order).
    pub density: wgpu::Buffer,
    /// The atom at each position of `pos`, `vel`, `density`, `start` and `motion` (u32).
    pub ids: wgpu::Buffer,
    _ids_sorted: wgpu::Buffer,
    /// λ per grid slot at the last `lambda` pass, the slots then being the atoms' order (`ids`;
    /// for the tests).
    pub lambda: wgpu::Buffer,
    /// The positions at the last substep's start and the velocity of its motion
    /// ((x(t + Δt) − x(t)) / Δt, before XSPH): the atoms as the surface steps over them, as
    /// `Simulation::try_step` gives them (the atoms at a substep's start, moving as they will).
    pub start: wgpu::Buffer,
    pub motion: wgpu::Buffer,
    _pred: wgpu::Buffer,
    // Held for the bind group: the iterations' positions, and the same with λ (`pbf.wgsl`).
    _cur: [wgpu::Buffer; 2],
    /// The neighbour lists of the last substep (u32 slots, k-major: slot s's k-th at
    /// k · m + s) and their counts (u32 per slot; the true count, which may pass the room).
    pub nbr: wgpu::Buffer,
    pub nbr_count: wgpu::Buffer,
    _clock: wgpu::Buffer,
    params: FluidParams,
    uniform: wgpu::Buffer,
    grid: GridBuild,
    stages: Vec<wgpu::ComputePipeline>,
    bind: wgpu::BindGroup,
    /// The largest |motion| since it was last taken (`cs_update`, f32 bits), and its way back:
    /// a copy being mapped, and a spare staging buffer ([`Self::request_top_speed`]).
    top_speed: wgpu::Buffer,
    _old_sorted: wgpu::Buffer,
    speed_pending: Option<PendingRead>,
    speed_spare: Option<wgpu::Buffer>,
    /// Requests skipped since the pending one was made (each a step whose speeds it lacks).
    speed_skipped: u32,
    /// Tests: a GPU that runs behind the CPU, whose readings of the top speeds arrive only
    /// where [`Self::top_speed`] waits for them.
    pub hold_readings: bool,
    /// The solver's parameters (iterations, substep length, …) as the CPU twin has them.
    pub pbf: PbfParams,
    /// The longest substep asked for and the depth `pbf.substep` was set for, as the CPU twin
    /// has them (`PbfFluid::depth_rule`; [`Self::follow_depth`]).
    pub depth_rule: DepthFollow,
    pub time: f64,
    pub substeps: u64,
}

impl GpuFluid {
    /// The GPU twin of `fluid` (its atoms, parameters, container and time).
    pub fn new(device: &wgpu::Device, fluid: &PbfFluid) -> Result<Self, GpuError> {
        let m = fluid.atoms.len() as u32;
        let given = fluid.params.attractors.len();
        if given > MAX_WELLS {
            return Err(FluidError::TooManyWells { given, max: MAX_WELLS }.into());
        }
        if m == 0 {
            return Err(FluidError::NoAtoms.into());
        }
        let slots = neighbour_slots(m, device.limits().max_storage_buffer_binding_size)?;
        let params = fluid_params(fluid, slots);
        let n4 = m as u64 * 16;
        let pos = storage_init(device, "metasurf.fluid.pos", &vec4s(&fluid.atoms.pos));
        let vel = storage_init(device, "metasurf.fluid.vel", &vec4s(&fluid.atoms.vel));
        let pred = storage(device, "metasurf.fluid.pred", n4);
        let cur = [
            storage(device, "metasurf.fluid.cur", n4),
            storage(device, "metasurf.fluid.packed", n4),
        ];
        let lambda = storage(device, "metasurf.fluid.lambda", m as u64 * 4);
        let start = storage_init(device, "metasurf.fluid.start", &vec4s(&fluid.atoms.pos));
        let motion = storage_init(device, "metasurf.fluid.motion", &vec4s(&fluid.atoms.vel));
        let density = storage_init(
            device,
            "metasurf.fluid.density",
            &fluid.density.iter().map(|&d| d as f32).collect::<Vec<_>>(),
        );
        let nbr = storage(device, "metasurf.fluid.nbr", m as u64 * slots as u64 * 4);
        let nbr_count = storage(device, "metasurf.fluid.nbr_count", m as u64 * 4);
        let clock =
            storage_init(device, "metasurf.fluid.clock", &[fluid.time as f32, 0.0, 0.0, 0.0]);
        let uniform = uniform(device, "metasurf.fluid.params", &params);
        let top_speed = storage(device, "metasurf.fluid.top_speed", 16);
        let old_sorted = storage(device, "metasurf.fluid.old_sorted", m as u64 * 16);
        let ids = storage_init(device, "metasurf.fluid.ids", &(0..m).collect::<Vec<u32>>());
        let ids_sorted = storage(device, "metasurf.fluid.ids_sorted", m as u64 * 4);
        let cap = (8 * m).max(4096);
        let h = fluid.constants.h as f32;
        let grid = GridBuild::new(device, "fluid.grid", &pred, None, m, cap, 0.5 * h)?;
        let entries = [
            Entry::uniform("F", &uniform),
            Entry::read_write("pos", &pos),
            Entry::read_write("vel", &vel),
            Entry::read_write("pred", &pred),
            Entry::read("grid_info", &grid.info),
            Entry::read("cells", &grid.cells),
            Entry::read("sorted_pos", &grid.sorted_pos),
            Entry::read_write("cur", &cur[0]),
            Entry::read_write("packed", &cur[1]),
            Entry::read_write("lambda", &lambda),
            Entry::read_write("density", &density),
            Entry::read_write("clock", &clock),
            Entry::read_write("motion", &motion),
            Entry::read_write("nbr", &nbr),
            Entry::read_write("nbr_count", &nbr_count),
            Entry::read_write("start", &start),
            Entry::read_write("top_speed", &top_speed),
            Entry::read_write("old_sorted", &old_sorted),
            Entry::read_write("ids", &ids),
            Entry::read_write("ids_sorted", &ids_sorted),
        ];
        let module = crate::device::shader::create_module(
            device,
            "pbf",
            metasurf_core::atoms::AtomStructure::Grid,
        )?;
        let first = ComputeStage::with_module(device, "pbf", &module, STAGES[0], &entries, None)?;
        let mut stages = vec![first.pipeline.clone()];
        for e in &STAGES[1..] {
            stages.push(compute_pipeline(
                device,
                &format!("metasurf.fluid.{e}"),
                &[&first.layout],
                &module,
                e,
            )?);
        }
        let bind = first.bind(device, &entries);
        Ok(Self {
            m,
            slots,
            pos,
            vel,
            density,
            ids,
            _ids_sorted: ids_sorted,
            lambda,
            start,
            motion,
            _pred: pred,
            _cur: cur,
            nbr,
            nbr_count,
            _clock: clock,
            params,
            uniform,
            grid,
            stages,
            bind,
            top_speed,
            _old_sorted: old_sorted,
            speed_pending: None,
            speed_spare: None,
            speed_skipped: 0,
            hold_readings: false,
            pbf: fluid.pbf.clone(),
            depth_rule: fluid.depth_rule,
            time: fluid.time,
            substeps: fluid.substeps,
        })
    }

    /// The fewest equal substeps of a step of `dt` (`PbfParams::substeps_of`): what
    /// [`Self::step`] takes, which knows no speed.
    pub fn substeps_of(&self, dt: f64) -> u32 {
        self.pbf.substeps_of(dt)
    }

    /// The substeps of a step of `dt` for atoms up to `v_max` fast (`PbfParams::substeps_for`,
    /// as the CPU `PbfFluid::substeps_of` takes them at its atoms' largest speed).
    pub fn substeps_for(&self, dt: f64, v_max: f64) -> u32 {
        self.pbf.substeps_for(dt, v_max, f64::from(self.params.h))
    }

    /// Records one substep of the length last set by [`Self::set_substep`].
    pub fn encode_substep(&self, enc: &mut wgpu::CommandEncoder, timer: &mut PassTimer) {
        let s = &self.stages;
        let run = |enc: &mut wgpu::CommandEncoder, timer: &mut PassTimer, name, k: usize| {
            encode_pipeline(enc, timer, name, &s[k], &self.bind, None, self.m);
        };
        run(enc, timer, "fluid.predict", 0);
        self.grid.encode(enc, timer, "fluid.grid");
        // The slots' start state in cell order, the lists and the first iteration's λ (at the
        // grid's positions) in one pass.
        run(enc, timer, "fluid.neighbours_lambda", 4);
        for it in 0..self.pbf.iterations {
            if it > 0 {
                run(enc, timer, "fluid.lambda", 1);
            }
            run(enc, timer, "fluid.delta", 2);
        }
        // The update moves the clock on too.
        run(enc, timer, "fluid.update", 3);
    }

    /// Records `fluid.depth` over the grid of the substep just recorded: the fluid's depth
    /// into the top speeds' request ([`TopSpeed::depth`]). The live scene records it after the
    /// first substep of each step.
    pub fn encode_depth(&self, enc: &mut wgpu::CommandEncoder, timer: &mut PassTimer) {
        encode_pipeline(enc, timer, "fluid.depth", &self.stages[6], &self.bind, None, self.m);
    }

    /// Sets `pbf.substep` for fluid `depth` m deep, as `PbfFluid::follow_depth` does
    /// (`DepthFollow::follow`; 0, none measured, counts as a depth of 0).
    pub fn follow_depth(&mut self, depth: f64) {
        self.depth_rule.follow(&mut self.pbf, depth);
    }

    /// The grid of the last substep as the GPU built it: each cell's first slot and the end
    /// (`cells`, its first `ncells + 1` entries), the grid's dims and its cell (tests).
    pub fn read_grid(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
    ) -> Result<(Vec<u32>, [u32; 3], f64), GpuError> {
        let info: Vec<GridInfo> =
            crate::device::read_buffer(device, queue, &self.grid.info, 1, "fluid grid info")?;
        let GridInfo { dims, cell, .. } = info[0];
        let n = dims.iter().map(|&d| d as usize).product::<usize>() + 1;
        let starts: Vec<u32> =
            crate::device::read_buffer(device, queue, &self.grid.cells, n, "fluid grid cells")?;
        Ok((starts, dims, f64::from(cell)))
    }

    /// Sets the substep length (uploads the uniform; takes effect at the next submission).
    pub fn set_substep(&mut self, queue: &wgpu::Queue, dt: f64) {
        self.params.dt = dt as f32;
        write(queue, &self.uniform, &[self.params]);
    }

    /// Records a step of `dt` ([`Self::substeps_of`] equal substeps) and advances the CPU-side
    /// clock; the caller submits.
    pub fn encode_step(
        &mut self,
        queue: &wgpu::Queue,
        enc: &mut wgpu::CommandEncoder,
        timer: &mut PassTimer,
        dt: f64,
    ) {
        let n = self.substeps_of(dt);
        self.set_substep(queue, dt / n as f64);
        for _ in 0..n {
            self.encode_substep(enc, timer);
        }
        self.time += dt;
        self.substeps += n as u64;
    }

    /// Advances by `dt` in one submission.
    pub fn step(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, dt: f64) {
        let mut timer = PassTimer::new(device, queue, false, 0);
        let mut enc = device.create_command_encoder(&Default::default());
        self.encode_step(queue, &mut enc, &mut timer, dt);
        timer.end_pass();
        queue.submit([enc.finish()]);
    }

    /// The atoms (positions and velocities) and their densities, read back in one round trip,
    /// in the atoms' own order.
    pub fn read(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
    ) -> Result<(Atoms, Vec<f64>), GpuError> {
        let (atoms, density, ids) = self.read_in_gpu_order(device, queue)?;
        let at = positions_of_atoms(&ids)?;
        let order = |v: &[glam::DVec3]| at.iter().map(|&k| v[k]).collect();
        let density = at.iter().map(|&k| density[k]).collect();
        Ok((Atoms { pos: order(&atoms.pos), vel: order(&atoms.vel) }, density))
    }

    /// [`Self::read`] in the order the GPU holds the atoms (the last substep's cell order), with
    /// the atom at each position (`ids`).
    pub fn read_in_gpu_order(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
    ) -> Result<(Atoms, Vec<f64>, Vec<u32>), GpuError> {
        let n = self.m as u64;
        let raw = read_ranges(
            device,
            queue,
            &[
                (&self.pos, 0, n * 16),
                (&self.vel, 0, n * 16),
                (&self.density, 0, n * 4),
                (&self.ids, 0, n * 4),
            ],
            "fluid atoms",
        )?;
        let v4 = |b: &[u8]| crate::device::dvec3s(&crate::device::cast_vec::<[f32; 4]>(b));
        let density = crate::device::cast_vec::<f32>(&raw[2]).iter().map(|&d| d as f64).collect();
        let ids = crate::device::cast_vec::<u32>(&raw[3]);
        Ok((Atoms { pos: v4(&raw[0]), vel: v4(&raw[1]) }, density, ids))
    }

    /// The atoms as the surface last stepped over them: [`Self::start`] and [`Self::motion`],
    /// in the order the GPU holds them (the last substep's cell order: what the surface reads).
    pub fn read_motion(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
    ) -> Result<Atoms, GpuError> {
        let n = self.m as u64;
        let raw = read_ranges(
            device,
            queue,
            &[(&self.start, 0, n * 16), (&self.motion, 0, n * 16)],
            "fluid motion",
        )?;
        let v4 = |b: &[u8]| crate::device::dvec3s(&crate::device::cast_vec::<[f32; 4]>(b));
        Ok(Atoms { pos: v4(&raw[0]), vel: v4(&raw[1]) })
    }

    /// Makes [`Self::start`] the current positions (the surface's atoms at the end of a step;
    /// [`Self::motion`] stays the last substep's).
    pub fn encode_settle_start(&self, enc: &mut wgpu::CommandEncoder) {
        enc.copy_buffer_to_buffer(&self.pos, 0, &self.start, 0, self.m as u64 * 16);
    }

    /// Sets the fraction of the substep by which [`Self::encode_advance_start`] moves `start`
    /// on (uploads the uniform; takes effect at the next submission, for all of it).
    pub fn set_advance(&mut self, queue: &wgpu::Queue, fraction: f64) {
        self.params.advance = fraction as f32;
        write(queue, &self.uniform, &[self.params]);
    }

    /// Records `start += motion · dt · advance` (`cs_advance`): the atoms as they will be a
    /// fraction further into the substep just recorded, for a surface substep over them.
    pub fn encode_advance_start(&self, enc: &mut wgpu::CommandEncoder, timer: &mut PassTimer) {
        encode_pipeline(enc, timer, "fluid.advance", &self.stages[5], &self.bind, None, self.m);
    }

    /// Submits `enc` with the copy of the largest |motion| since the last request behind it and
    /// the maximum's reset, the copy's map requested; [`Self::top_speed`] collects it later
    /// without waiting. While an earlier request is still on its way it only submits `enc` (the
    /// maximum then keeps growing over the steps until the next request).
    pub fn request_top_speed(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        enc: wgpu::CommandEncoder,
    ) {
        if self.speed_pending.is_some() {
            queue.submit([enc.finish()]);
            self.speed_skipped += 1;
            return;
        }
        self.speed_skipped = 0;
        let spare = self.speed_spare.take();
        let read = PendingRead::start(device, queue, enc, &self.top_speed, 16, spare);
        let mut reset = device.create_command_encoder(&Default::default());
        reset.clear_buffer(&self.top_speed, 0, None);
        queue.submit([reset.finish()]);
        self.speed_pending = Some(read);
    }

    /// Requests skipped since the pending one was made: the steps by which its speeds will be
    /// late where they arrive (0 where none is pending or it is the last step's).
    pub fn speed_skipped(&self) -> u32 {
        if self.speed_pending.is_some() {
            self.speed_skipped
        } else {
            0
        }
    }

    /// Whether the pending request is older than the last step (a request was skipped since):
    /// its speeds are then at least two steps old where they arrive.
    pub fn speed_lagging(&self) -> bool {
        self.speed_skipped() > 0
    }

    /// The largest atom speeds (|motion|, m/s) over the steps of the latest request, if its
    /// copy has arrived since the last call: polls the device once and never waits (`wait`:
    /// waits for it, for tests).
    pub fn top_speed(&mut self, device: &wgpu::Device, wait: bool) -> Option<TopSpeed> {
        let read = self.speed_pending.as_mut()?;
        if !wait && (self.hold_readings || !read.ready(device)) {
            return None;
        }
        let (bytes, staging) = self.speed_pending.take()?.finish(device, "top speed").ok()?;
        self.speed_spare = Some(staging);
        let at = |k: usize| {
            let bits = u32::from_le_bytes(bytes.get(4 * k..4 * k + 4)?.try_into().ok()?);
            Some(f32::from_bits(bits) as f64).filter(|v| v.is_finite())
        };
        Some(TopSpeed { all: at(0)?, dense: at(1)?, velocity: at(2)?, depth: at(3)? })
    }

    /// The most neighbours any atom had at the last substep (more than [`Self::slots`] would
    /// have lost some).
    pub fn most_neighbours(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
    ) -> Result<u32, GpuError> {
        let counts: Vec<u32> = crate::device::read_buffer(
            device,
            queue,
            &self.nbr_count,
            self.m as usize,
            "neighbour counts",
        )?;
        Ok(counts.into_iter().max().unwrap_or(0))
    }

    /// The neighbour lists of the last substep (`fluid.neighbours`), in the atoms' order: for
    /// each atom the atoms within h of it at the substep's predicted positions, ascending, as
    /// the reference's `neighbours` gives them (tests). Slot t's atom is `ids[t]` after the
    /// substep; a list longer than [`Self::slots`] comes back cut to it.
    pub fn read_neighbours(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
    ) -> Result<Vec<Vec<u32>>, GpuError> {
        let n = self.m as u64;
        let raw = read_ranges(
            device,
            queue,
            &[
                (&self.nbr, 0, n * self.slots as u64 * 4),
                (&self.nbr_count, 0, n * 4),
                (&self.ids, 0, n * 4),
            ],
            "fluid neighbours",
        )?;
        let nbr = crate::device::cast_vec::<u32>(&raw[0]);
        let count = crate::device::cast_vec::<u32>(&raw[1]);
        let ids = crate::device::cast_vec::<u32>(&raw[2]);
        let at = positions_of_atoms(&ids)?;
        let slot_atom = |t: u32| ids.get(t as usize).copied().unwrap_or(u32::MAX);
        Ok(at
            .iter()
            .map(|&s| {
                let k = count[s].min(self.slots) as usize;
                let mut list: Vec<u32> =
                    (0..k).map(|j| slot_atom(nbr[j * n as usize + s])).collect();
                list.sort_unstable();
                list
            })
            .collect())
    }

    /// λ of each atom at the last `lambda` pass, in the atoms' order (tests). The pass writes
    /// λ per slot of the last substep, whose order the atoms then keep (`ids`).
    pub fn read_lambda(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
    ) -> Result<Vec<f64>, GpuError> {
        let n = self.m as u64;
        let raw = read_ranges(
            device,
            queue,
            &[(&self.lambda, 0, n * 4), (&self.ids, 0, n * 4)],
            "fluid lambda",
        )?;
        let lambda = crate::device::cast_vec::<f32>(&raw[0]);
        let at = positions_of_atoms(&crate::device::cast_vec::<u32>(&raw[1]))?;
        Ok(at.iter().map(|&k| lambda[k] as f64).collect())
    }
}

/// Where each atom sits in the GPU's order: `ids[i]` is the atom at position i, so the result's
/// entry a is the i with `ids[i] == a`. Ids out of range or repeated are an error (they must be
/// a permutation of 0..ids.len()).
fn positions_of_atoms(ids: &[u32]) -> Result<Vec<usize>, GpuError> {
    let n = ids.len();
    let mut at = vec![usize::MAX; n];
    for (i, &id) in ids.iter().enumerate() {
        match at.get_mut(id as usize) {
            Some(slot) if *slot == usize::MAX => *slot = i,
            _ => return Err(FluidError::BadIds(id, n).into()),
        }
    }
    // n ids, none repeated and all below n: every atom has its position.
    Ok(at)
}

/// The uniform of `fluid`'s constants with `slots` neighbour slots per atom (dt is set per step).
fn fluid_params(fluid: &PbfFluid, slots: u32) -> FluidParams {
    let k: &PbfConstants = &fluid.constants;
    let g = fluid.params.gravity;
    let mut p = FluidParams {
        n: fluid.atoms.len() as u32,
        tensile_n: fluid.pbf.tensile_n,
        wells: fluid.params.attractors.len() as u32,
        h: k.h as f32,
        mass: k.mass as f32,
        rest_density: k.rest_density as f32,
        volume: k.volume as f32,
        epsilon: k.epsilon as f32,
        tensile: k.tensile as f32,
        inv_w_dq: k.inv_w_dq as f32,
        xsph: k.xsph as f32,
        poly6: Poly6::new(k.h).norm() as f32,
        spiky: Spiky::new(k.h).norm() as f32,
        max_neighbours: slots,
        dense_density: (DENSE_FRACTION * k.rest_density) as f32,
        gx: g[0] as f32,
        gy: g[1] as f32,
        gz: g[2] as f32,
        top: 3.0e38,
        ..Default::default()
    };
    match &fluid.container {
        Container::Open => {}
        Container::Box { min, max } => {
            p.container = 1;
            [p.lox, p.loy, p.loz] = min.map(|v| v as f32);
            [p.hix, p.hiy, p.hiz] = max.map(|v| v as f32);
        }
        Container::Cylinder { centre, radius, bottom, top } => {
            p.container = 2;
            [p.lox, p.loy, p.loz] = [centre[0] as f32, *bottom as f32, centre[1] as f32];
            p.radius = *radius as f32;
            p.top = top.map_or(3.0e38, |t| t as f32);
        }
    }
    for (k, a) in fluid.params.attractors.iter().enumerate() {
        let c = a.centre;
        let ax = a.axis.map(|v| (v * a.amplitude) as f32);
        p.well[2 * k] = [c[0] as f32, c[1] as f32, c[2] as f32, a.strength as f32];
        p.well[2 * k + 1] = [ax[0], ax[1], ax[2], a.period as f32];
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_neighbour_lists_fit_one_storage_binding() {
        // NVIDIA's limit (2^31 - 4 bytes, as the H100's Vulkan driver reports it), wgpu's
        // default (128 MiB) and lavapipe's.
        let nvidia = (1u64 << 31) - 4;
        assert_eq!(neighbour_slots(1_062_882, nvidia).ok(), Some(MAX_NEIGHBOURS));
        // 4,194,304 atoms at 128 slots are 2^31 bytes, 4 past the limit (the H100 run of
        // 2026-12-23 stopped there): they keep 127.
        assert_eq!(neighbour_slots(4_194_304, nvidia).ok(), Some(127));
        assert!(4_194_304 * 127 * 4 <= nvidia);
        // Every count up to the most that fit gets a list within the limit.
        for limit in [128u64 << 20, nvidia, u64::from(u32::MAX)] {
            let most = limit / (4 * u64::from(MIN_NEIGHBOURS));
            for m in [1, 1000, most as u32 / 2, most as u32 - 1, most as u32] {
                let s = neighbour_slots(m, limit).unwrap_or(0);
                assert!((MIN_NEIGHBOURS..=MAX_NEIGHBOURS).contains(&s), "{m} atoms: {s}");
                assert!(u64::from(m) * u64::from(s) * 4 <= limit, "{m} atoms: {s}");
            }
            match neighbour_slots(most as u32 + 1, limit) {
                Err(FluidError::TooManyAtoms { most: said, .. }) => assert_eq!(said, most),
                other => panic!("{} atoms under {limit}: {other:?}", most + 1),
            }
        }
    }
}
