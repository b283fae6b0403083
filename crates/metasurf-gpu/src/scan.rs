//! Exclusive prefix sum on the GPU (`shaders/grid/scan.wgsl`), for the grid builds, the tiled
//! splats' tile lists and marching cubes' triangle offsets.
//!
//! How it works: each level scans blocks of 1024 elements and writes the block sums to the next
//! level's buffer, until one block remains; then the block offsets are added back down the levels.

use crate::device::shader::create_module;
use crate::device::{compute_pipeline, dispatch, storage, uniform, ComputeStage, Entry};
use crate::error::GpuError;
use crate::gpu_data::LenParams;
use metasurf_core::atoms::AtomStructure;

/// Exclusive prefix sum of a u32 buffer in place, over as many levels of 1024-element blocks as
/// it takes.
#[derive(Debug)]
pub struct Scan {
    blocks: ComputeStage,
    add: wgpu::ComputePipeline,
    levels: Vec<(u32, wgpu::BindGroup)>,
}

impl Scan {
    pub fn new(device: &wgpu::Device, data: &wgpu::Buffer, n: u32) -> Result<Self, GpuError> {
        let module = create_module(device, "scan", AtomStructure::Grid)?;
        // Each level: its length, its data (the input, then the previous level's sums) and sums.
        let mut bufs = Vec::new();
        let mut data = data.clone();
        let mut len = n;
        loop {
            let nb = len.div_ceil(1024).max(1);
            let sums = storage(device, "metasurf.scan.sums", nb as u64 * 4);
            let params =
                uniform(device, "metasurf.scan.params", &LenParams { n: len, _pad: [0; 3] });
            bufs.push((nb, params, data, sums.clone()));
            if nb <= 1 {
                break;
            }
            data = sums;
            len = nb;
        }
        fn entries(level: &(u32, wgpu::Buffer, wgpu::Buffer, wgpu::Buffer)) -> [Entry<'_>; 3] {
            let (_, params, data, sums) = level;
            [
                Entry::uniform("S", params),
                Entry::read_write("data", data),
                Entry::read_write("sums", sums),
            ]
        }
        let blocks = ComputeStage::with_module(
            device,
            "scan",
            &module,
            "cs_scan_blocks",
            &entries(&bufs[0]),
            None,
        )?;
        let add = compute_pipeline(
            device,
            "metasurf.scan.cs_scan_add",
            &[&blocks.layout],
            &module,
            "cs_scan_add",
        )?;
        let levels = bufs.iter().map(|b| (b.0, blocks.bind(device, &entries(b)))).collect();
        Ok(Self { blocks, add, levels })
    }

    pub fn encode(&self, pass: &mut wgpu::ComputePass) {
        pass.set_pipeline(&self.blocks.pipeline);
        for (nb, bg) in &self.levels {
            pass.set_bind_group(0, bg, &[]);
            dispatch(pass, nb * 256);
        }
        pass.set_pipeline(&self.add);
        for (nb, bg) in self.levels.iter().rev().skip(1) {
            pass.set_bind_group(0, bg, &[]);
            dispatch(pass, nb * 256);
        }
    }
}
