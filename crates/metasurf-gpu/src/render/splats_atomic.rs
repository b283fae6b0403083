//! The naive compute splat back end: one thread per splat with global atomics per pixel
//! (`shaders/render/splat_atomic.wgsl`: clear, front-most depth, visibility and alpha/normal
//! accumulation in 16.16 fixed point), then one thread per pixel shades
//! (`shaders/render/splat_shade.wgsl`).

use super::splats::SplatInputs;
use crate::device::resources::storage;
use crate::device::shader::create_module;
use crate::device::stage::{encode_stage, ComputeStage};
use crate::device::timing::PassTimer;
use crate::device::Entry;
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
        let SplatInputs { params, pos, normal, force_sigma, image, n, .. } = input;
        let depth_buf = storage(device, "metasurf.splats.depth", pixels as u64 * 4);
        let accum = storage(device, "metasurf.splats.accum", pixels as u64 * 20);
        let splat = [
            Entry::uniform("R", params),
            Entry::read("pos", pos),
            Entry::read("normal", normal),
            Entry::read_write("depth", &depth_buf),
            Entry::read_write("accum", &accum),
            Entry::read("force_sigma", force_sigma),
        ];
        let m = create_module(device, "splat_atomic", AtomStructure::Grid)?;
        let stage =
            |entry| ComputeStage::with_module(device, "splat_atomic", &m, entry, &splat, None);
        let (clear, depth, accumulate) =
            (stage("cs_clear")?, stage("cs_depth")?, stage("cs_accumulate")?);
        let shading = [
            Entry::uniform("R", params),
            Entry::read("depth", &depth_buf),
            Entry::read("accum", &accum),
            Entry::read_write("image", image),
        ];
        let shade = ComputeStage::new(device, "splat_shade", "cs_main", &shading, None)?;
        let bind_splat = depth.bind(device, &splat);
        let bind_acc = accumulate.bind(device, &splat);
        let bind_shade = shade.bind(device, &shading);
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
