//! Exclusive prefix sum on the GPU (`shaders/grid/scan.wgsl`), for the grid builds, the tiled
//! splats' tile lists and marching cubes' triangle offsets.
//!
//! How it works: each level scans blocks of [`SCAN_BLOCK`] elements and writes the block sums to
//! the next level's buffer, until one block remains; then the block offsets are added back down
//! the levels. A scan made by [`Scan::with_lengths`] takes its levels' lengths and dispatches
//! from a buffer that a shader writes (the grid builds scan only the cells that the grid uses,
//! not the buffer's capacity).

use crate::device::shader::create_module;
use crate::device::{compute_pipeline, dispatch, storage, storage_init, uniform};
use crate::device::{ComputeStage, Entry};
use crate::error::GpuError;
use crate::gpu_data::ScanParams;
use metasurf_core::atoms::AtomStructure;

/// Elements per workgroup of a level (params.wgsl: SCAN_BLOCK).
pub const SCAN_BLOCK: u32 = 2048;

/// Exclusive prefix sum of a u32 buffer in place, over as many levels of [`SCAN_BLOCK`]-element
/// blocks as it takes.
#[derive(Debug)]
pub struct Scan {
    blocks: ComputeStage,
    add: wgpu::ComputePipeline,
    levels: Vec<(u32, wgpu::BindGroup)>,
    /// The indirect dispatches of [`Self::with_lengths`].
    args: Option<wgpu::Buffer>,
}

/// The levels of a scan of up to `n` elements.
pub fn scan_levels(n: u32) -> u32 {
    let mut len = n;
    let mut levels = 1;
    while len.div_ceil(SCAN_BLOCK) > 1 {
        len = len.div_ceil(SCAN_BLOCK);
        levels += 1;
    }
    levels
}

/// A buffer for the indirect dispatches of a scan of up to `n` elements (2 · levels entries of
/// four u32, build.wgsl's `scan_args`), which a shader fills before each scan (zeroed until
/// then).
pub fn scan_args(device: &wgpu::Device, label: &str, n: u32) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: 2 * u64::from(scan_levels(n)) * 16,
        usage: wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::INDIRECT
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

impl Scan {
    /// A scan of the first `n` elements of `data`.
    pub fn new(device: &wgpu::Device, data: &wgpu::Buffer, n: u32) -> Result<Self, GpuError> {
        let all = storage_init(device, "metasurf.scan.lens", &[[0u32, 0, 0, u32::MAX]]);
        Self::build(device, data, n, &all, false)
    }

    /// A scan of up to `n` elements of `data`, level k's length and dispatch from `args`
    /// ([`scan_args`]'s layout), written on the GPU before the scan runs.
    pub fn with_lengths(
        device: &wgpu::Device,
        data: &wgpu::Buffer,
        n: u32,
        args: &wgpu::Buffer,
    ) -> Result<Self, GpuError> {
        Self::build(device, data, n, args, true)
    }

    fn build(
        device: &wgpu::Device,
        data: &wgpu::Buffer,
        n: u32,
        lens: &wgpu::Buffer,
        indirect: bool,
    ) -> Result<Self, GpuError> {
        let module = create_module(device, "scan", AtomStructure::Grid)?;
        // Each level: its length, its data (the input, then the previous level's sums) and sums.
        let mut bufs = Vec::new();
        let mut data = data.clone();
        let mut len = n;
        loop {
            let nb = len.div_ceil(SCAN_BLOCK).max(1);
            let sums = storage(device, "metasurf.scan.sums", nb as u64 * 4);
            let entry = if indirect { bufs.len() as u32 } else { 0 };
            let params = uniform(device, "metasurf.scan.params", &ScanParams::new(len, entry));
            bufs.push((nb, params, data, sums.clone()));
            if nb <= 1 {
                break;
            }
            data = sums;
            len = nb;
        }
        debug_assert_eq!(bufs.len() as u32, scan_levels(n));
        type Level = (u32, wgpu::Buffer, wgpu::Buffer, wgpu::Buffer);
        fn entries<'a>(level: &'a Level, lens: &'a wgpu::Buffer) -> [Entry<'a>; 4] {
            let (_, params, data, sums) = level;
            [
                Entry::uniform("S", params),
                Entry::read_write("data", data),
                Entry::read_write("sums", sums),
                Entry::read("lens", lens),
            ]
        }
        let blocks = ComputeStage::with_module(
            device,
            "scan",
            &module,
            "cs_scan_blocks",
            &entries(&bufs[0], lens),
            None,
        )?;
        let add = compute_pipeline(
            device,
            "metasurf.scan.cs_scan_add",
            &[&blocks.layout],
            &module,
            "cs_scan_add",
        )?;
        let levels = bufs.iter().map(|b| (b.0, blocks.bind(device, &entries(b, lens)))).collect();
        Ok(Self { blocks, add, levels, args: indirect.then(|| lens.clone()) })
    }

    pub fn encode(&self, pass: &mut wgpu::ComputePass) {
        let top = self.levels.len();
        let run = |pass: &mut wgpu::ComputePass, nb: u32, entry: usize| match &self.args {
            Some(args) => pass.dispatch_workgroups_indirect(args, 16 * entry as u64),
            None => dispatch(pass, nb * crate::device::WG),
        };
        pass.set_pipeline(&self.blocks.pipeline);
        for (k, (nb, bg)) in self.levels.iter().enumerate() {
            pass.set_bind_group(0, bg, &[]);
            run(pass, *nb, k);
        }
        pass.set_pipeline(&self.add);
        for (k, (nb, bg)) in self.levels.iter().enumerate().rev().skip(1) {
            pass.set_bind_group(0, bg, &[]);
            run(pass, *nb, top + k);
        }
    }
}
