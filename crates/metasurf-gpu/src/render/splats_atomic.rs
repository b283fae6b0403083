//! The naive compute splat back end: one thread per splat with global atomics per pixel
//! (`shaders/render/splat_atomic.wgsl`: clear, front-most depth, visibility and alpha/normal
//! accumulation in 16.16 fixed point), then one thread per pixel shades
//! (`shaders/render/splat_shade.wgsl`).

use super::splats::SplatInputs;
use crate::device::pipeline::{bind, Kind};
use crate::device::resources::storage;
use crate::device::shader::create_module;
use crate::device::stage::{encode_stage, ComputeStage};
use crate::device::timing::PassTimer;
use crate::error::GpuError;
use metasurf_core::atoms::AtomStructure;

#[derive(Debug)]
pub struct AtomicSplats {
    clear: ComputeStage,
    depth: ComputeStage,
    accumulate: ComputeStage,
    shade: ComputeStage,
    bind_splat: wgpu::BindGroup,
    bind_acc: wgpu::BindGroup,
    bind_shade: wgpu::BindGroup,
    pixels: u32,
    n: u32,
}

impl AtomicSplats {
    pub fn new(device: &wgpu::Device, input: SplatInputs, pixels: u32) -> Result<Self, GpuError> {
        let SplatInputs { params, pos, normal, force_sigma, image, n } = input;
        use Kind::*;
        let k_splat = [Uniform, Read, Read, ReadWrite, ReadWrite, Read];
        let m = create_module(device, "splat_atomic", AtomStructure::Grid)?;
        let stage =
            |entry| ComputeStage::with_module(device, "splat_atomic", &m, entry, &k_splat, None);
        let (clear, depth, accumulate) =
            (stage("cs_clear")?, stage("cs_depth")?, stage("cs_accumulate")?);
        let shade = ComputeStage::new(
            device,
            "splat_shade",
            "cs_main",
            &[Uniform, Read, Read, ReadWrite],
            None,
        )?;
        let depth_buf = storage(device, "metasurf.splats.depth", pixels as u64 * 4);
        let accum = storage(device, "metasurf.splats.accum", pixels as u64 * 20);
        let bufs = [params, pos, normal, &depth_buf, &accum, force_sigma];
        let bind_splat = bind(device, "metasurf.splats.bind", &depth.layout, &bufs);
        let bind_acc = bind(device, "metasurf.splats.bind_acc", &accumulate.layout, &bufs);
        let bind_shade = bind(
            device,
            "metasurf.splats.bind_shade",
            &shade.layout,
            &[params, &depth_buf, &accum, image],
        );
        Ok(Self { clear, depth, accumulate, shade, bind_splat, bind_acc, bind_shade, pixels, n })
    }

    pub fn encode(&self, enc: &mut wgpu::CommandEncoder, timer: &mut PassTimer) {
        let (b, p, n) = (&self.bind_splat, self.pixels, self.n);
        encode_stage(enc, timer, "splats.clear", &self.clear, b, None, p);
        encode_stage(enc, timer, "splats.depth", &self.depth, b, None, n);
        encode_stage(enc, timer, "splats.accumulate", &self.accumulate, &self.bind_acc, None, n);
        encode_stage(enc, timer, "splats.shade", &self.shade, &self.bind_shade, None, p);
    }
}
