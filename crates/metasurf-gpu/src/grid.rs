//! The GPU-built uniform grid (counting sort by cell with a prefix sum), for atoms and for
//! surface particles. See `shaders/grid/build.wgsl` for the stages and `shaders/grid/scan.wgsl` for
//! the prefix sum.

use crate::device::shader::create_module;
use crate::device::timing::PassTimer;
use crate::device::ComputeStage;
use crate::device::Entry;
use crate::device::{dispatch, storage, storage_init, uniform};
use crate::error::GpuError;
use crate::gpu_data::BuildParams;
use crate::scan::{scan_args, scan_levels, Scan};
use metasurf_core::atoms::AtomStructure;

/// A grid over `n` points (vec4, xyz used) with cells of at least `radius`, at most `cap` cells.
#[derive(Debug)]
pub struct GridBuild {
    stages: Vec<wgpu::ComputePipeline>,
    bind: wgpu::BindGroup,
    scan: Scan,
    /// Threads of the per-point stages: the points' capacity (the live count is `B.n`).
    pub n: u32,
    pub cap: u32,
    /// BuildParams; its `n` (the first word) is the live point count.
    pub params: wgpu::Buffer,
    /// GridInfo, written by the setup stage.
    pub info: wgpu::Buffer,
    /// Cell counts, then (after the scan) cell starts; cap + 1 entries, of which the build
    /// writes the grid's ncells + 1 (the rest stay zero).
    pub cells: wgpu::Buffer,
    /// (cell, rank in cell) per point.
    pub cell_rank: wgpu::Buffer,
    /// Point indices in cell order (ascending within a cell).
    pub sorted: wgpu::Buffer,
    /// Positions in cell order, w = the point's index as bits.
    pub sorted_pos: wgpu::Buffer,
    /// Velocities in cell order (atoms only).
    pub sorted_vel: wgpu::Buffer,
}

const ENTRIES: [&str; 5] = ["cs_bounds", "cs_setup", "cs_count", "cs_scatter", "cs_rank"];

/// The bounds buffer's start: no bounds yet (min keys at u32::MAX, max keys at 0) and no cells
/// written ([6]).
const NO_BOUNDS: [u32; 8] = [u32::MAX, u32::MAX, u32::MAX, 0, 0, 0, 0, 0];

impl GridBuild {
    pub fn new(
        device: &wgpu::Device,
        label: &str,
        points: &wgpu::Buffer,
        vel: Option<&wgpu::Buffer>,
        n: u32,
        cap: u32,
        radius: f32,
    ) -> Result<Self, GpuError> {
        Self::with_capacity(device, label, points, vel, (n, n), cap, radius)
    }

    /// A grid over the first `count.0` of up to `count.1` points (the live count can then change
    /// on the GPU, through the first word of [`Self::params`]).
    pub fn with_capacity(
        device: &wgpu::Device,
        label: &str,
        points: &wgpu::Buffer,
        vel: Option<&wgpu::Buffer>,
        count: (u32, u32),
        cap: u32,
        radius: f32,
    ) -> Result<Self, GpuError> {
        let (live, n) = (count.0, count.1.max(count.0));
        let module = create_module(device, "grid_build", AtomStructure::Grid)?;
        let with_vel = u32::from(vel.is_some());
        let levels = scan_levels(cap + 1);
        let build = BuildParams { n: live, cap, radius, with_vel, levels, _pad: [0; 3] };
        let params = uniform(device, label, &build);
        let info = storage(device, &format!("metasurf.{label}.info"), 48);
        let bounds = storage_init(device, "metasurf.grid.bounds", &NO_BOUNDS);
        let cells = storage(device, &format!("metasurf.{label}.cells"), (cap as u64 + 1) * 4);
        let cell_rank = storage(device, &format!("metasurf.{label}.cell_rank"), n as u64 * 8);
        // The identity until the first build, so `sorted` is always a permutation (constrain
        // uses it as its thread order).
        let identity: Vec<u32> = (0..n).collect();
        let sorted = storage_init(device, &format!("metasurf.{label}.sorted"), &identity);
        let scratch = storage(device, &format!("metasurf.{label}.scratch"), n as u64 * 4);
        let sorted_pos = storage(device, &format!("metasurf.{label}.sorted_pos"), n as u64 * 16);
        let vel_n = if vel.is_some() { n as u64 } else { 1 };
        let sorted_vel = storage(device, &format!("metasurf.{label}.sorted_vel"), vel_n * 16);
        let args = scan_args(device, &format!("metasurf.{label}.scan_args"), cap + 1);
        let entries = [
            Entry::uniform("B", &params),
            Entry::read("points", points),
            Entry::read_write("info", &info),
            Entry::read_write("bounds", &bounds),
            Entry::read_write("cells", &cells),
            Entry::read_write("cell_rank", &cell_rank),
            Entry::read_write("sorted", &sorted),
            Entry::read_write("sorted_pos", &sorted_pos),
            Entry::read("vel_in", vel.unwrap_or(points)),
            Entry::read_write("sorted_vel", &sorted_vel),
            Entry::read_write("scratch", &scratch),
            Entry::read_write("scan_args", &args),
        ];
        let first =
            ComputeStage::with_module(device, "grid_build", &module, ENTRIES[0], &entries, None)?;
        let mut stages = vec![first.pipeline.clone()];
        for e in &ENTRIES[1..] {
            stages.push(crate::device::compute_pipeline(
                device,
                &format!("metasurf.{label}.{e}"),
                &[&first.layout],
                &module,
                e,
            )?);
        }
        let bind = first.bind(device, &entries);
        let scan = Scan::with_lengths(device, &cells, cap + 1, &args)?;
        Ok(Self {
            stages,
            bind,
            scan,
            n,
            cap,
            params,
            info,
            cells,
            cell_rank,
            sorted,
            sorted_pos,
            sorted_vel,
        })
    }

    /// Records the whole build as one timed compute pass named `name`.
    pub fn encode(
        &self,
        enc: &mut wgpu::CommandEncoder,
        timer: &mut PassTimer,
        name: &'static str,
    ) {
        let pass = timer.compute_pass(enc, name);
        let s = &self.stages;
        let stage = |pass: &mut wgpu::ComputePass, k: usize| {
            pass.set_pipeline(&s[k]);
            pass.set_bind_group(0, &self.bind, &[]);
            dispatch(pass, self.n);
        };
        // Bounds (and the zeroing of the last build's cells), setup (one thread), count, the
        // scan over the grid's cells, scatter, rank.
        stage(pass, 0);
        pass.set_pipeline(&s[1]);
        pass.dispatch_workgroups(1, 1, 1);
        stage(pass, 2);
        self.scan.encode(pass);
        stage(pass, 3);
        stage(pass, 4);
    }

    /// Only the bounds and setup stages (the raster neighbour search needs the bounds alone).
    pub fn encode_bounds(
        &self,
        enc: &mut wgpu::CommandEncoder,
        timer: &mut PassTimer,
        name: &'static str,
    ) {
        let pass = timer.compute_pass(enc, name);
        pass.set_bind_group(0, &self.bind, &[]);
        pass.set_pipeline(&self.stages[0]);
        // Over the points (it zeroes the cells of the last full build too, which nothing reads
        // here).
        dispatch(pass, self.n);
        pass.set_pipeline(&self.stages[1]);
        pass.dispatch_workgroups(1, 1, 1);
    }
}
