//! The compute splat renderer (§7.6): `splat_depth.wgsl` (clear, front-most depth),
//! `splat_accumulate.wgsl` (visibility test and alpha/normal accumulation) and `splat_shade.wgsl`
//! (normalise, perturb by curvature, shade). One thread per splat in the first two, one per pixel
//! in the last; pixel buffers are plain storage buffers, so no raster hardware is used.

use super::{encode_stage, ComputeStage};
use crate::error::GpuError;
use crate::shader::{create_module, AtomsModule};
use crate::timing::PassTimer;
use crate::util::{bind, storage, Kind};

#[derive(Debug)]
pub struct ComputeSplats {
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

impl ComputeSplats {
    pub fn new(
        device: &wgpu::Device,
        params: &wgpu::Buffer,
        pos: &wgpu::Buffer,
        normal: &wgpu::Buffer,
        image: &wgpu::Buffer,
        n: u32,
        pixels: u32,
    ) -> Result<Self, GpuError> {
        use Kind::*;
        let k_splat = [Uniform, Read, Read, ReadWrite, ReadWrite];
        let m = create_module(device, "splat_depth", AtomsModule::Grid)?;
        let clear =
            ComputeStage::with_module(device, "splat_depth", &m, "cs_clear", &k_splat, None)?;
        let depth =
            ComputeStage::with_module(device, "splat_depth", &m, "cs_main", &k_splat, None)?;
        let accumulate = ComputeStage::new(device, "splat_accumulate", "cs_main", &k_splat, None)?;
        let shade = ComputeStage::new(
            device,
            "splat_shade",
            "cs_main",
            &[Uniform, Read, Read, ReadWrite],
            None,
        )?;
        let depth_buf = storage(device, "metasurf.splats.depth", pixels as u64 * 4);
        let accum = storage(device, "metasurf.splats.accum", pixels as u64 * 20);
        let bufs = [params, pos, normal, &depth_buf, &accum];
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
