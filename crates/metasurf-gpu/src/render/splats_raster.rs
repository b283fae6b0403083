//! The hardware-raster splat back end, the chapter's way (`shaders/render/splat_raster.wgsl`,
//! `shaders/render/splat_raster_shade.wgsl`).

use super::splats::SplatInputs;
use crate::device::pipeline::{
    cleared, color_target, depth_attachment, depth_test, render_pipeline,
};
use crate::device::resources::texture;
use crate::device::shader::create_module;
use crate::device::stage::{encode_stage, ComputeStage};
use crate::device::timing::PassTimer;
use crate::device::{bind_entries, checked_layout, Entry};
use crate::error::GpuError;
use metasurf_core::atoms::AtomStructure;

/// The hardware-raster back end, the chapter's way (`splat_raster.wgsl`): a depth pass and an
/// additively blended visibility/alpha pass of one quad per splat, then a compute shading pass
/// (`splat_raster_shade.wgsl`). The accumulation targets are Rgba32Float + R32Float where the
/// adapter blends 32-bit floats, else Rgba16Float + R16Float.
#[derive(Debug)]
pub struct RasterSplats {
    depth_pipe: wgpu::RenderPipeline,
    accum_pipe: wgpu::RenderPipeline,
    shade: ComputeStage,
    bind: wgpu::BindGroup,
    bind_shade: wgpu::BindGroup,
    depth: wgpu::TextureView,
    acc_wn: wgpu::TextureView,
    acc_wk: wgpu::TextureView,
    pub formats: (wgpu::TextureFormat, wgpu::TextureFormat),
    pixels: u32,
    n: u32,
}

impl RasterSplats {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        device: &wgpu::Device,
        input: SplatInputs,
        size: (u32, u32),
        float32_blend: bool,
    ) -> Result<Self, GpuError> {
        let SplatInputs { params, pos, normal, force_sigma, image, n, .. } = input;
        use wgpu::TextureFormat as F;
        let formats = if float32_blend {
            (F::Rgba32Float, F::R32Float)
        } else {
            (F::Rgba16Float, F::R16Float)
        };
        let m = create_module(device, "splat_raster", AtomStructure::Grid)?;
        let entries = [
            Entry::uniform("R", params),
            Entry::read("pos", pos),
            Entry::read("normal", normal),
            Entry::read("force_sigma", force_sigma),
        ];
        let vf = wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT;
        let l = checked_layout(device, "splat_raster", &entries, vf)?;
        let depth_pipe = render_pipeline(
            device,
            "metasurf.splats.raster_depth",
            &l,
            &m,
            ("vs_splat", "fs_depth"),
            wgpu::PrimitiveTopology::TriangleList,
            &[],
            Some(depth_test(true, wgpu::CompareFunction::Less)),
        )?;
        let accum_pipe = render_pipeline(
            device,
            "metasurf.splats.raster_accum",
            &l,
            &m,
            ("vs_splat", "fs_accum"),
            wgpu::PrimitiveTopology::TriangleList,
            &[color_target(formats.0, true), color_target(formats.1, true)],
            Some(depth_test(false, wgpu::CompareFunction::LessEqual)),
        )?;
        let depth = texture(device, "metasurf.splats.raster_depth", size, F::Depth32Float);
        let acc_wn = texture(device, "metasurf.splats.raster_wn", size, formats.0);
        let acc_wk = texture(device, "metasurf.splats.raster_wk", size, formats.1);
        let shading = [
            Entry::uniform("R", params),
            Entry::texture("acc_wn", &acc_wn),
            Entry::texture("acc_wk", &acc_wk),
            Entry::read_write("image", image),
        ];
        let shade = ComputeStage::new(device, "splat_raster_shade", "cs_main", &shading, None)?;
        let bind = bind_entries(device, "metasurf.splats.raster", &l, &entries);
        let bind_shade = shade.bind(device, &shading);
        Ok(Self {
            depth_pipe,
            accum_pipe,
            shade,
            bind,
            bind_shade,
            depth,
            acc_wn,
            acc_wk,
            formats,
            pixels: size.0 * size.1,
            n,
        })
    }

    pub fn encode(&self, enc: &mut wgpu::CommandEncoder, timer: &mut PassTimer) {
        {
            let color = &[];
            let depth = depth_attachment(&self.depth, wgpu::LoadOp::Clear(1.0), true);
            let mut pass = timer.render_pass(enc, "splats.raster_depth", color, depth);
            pass.set_pipeline(&self.depth_pipe);
            pass.set_bind_group(0, &self.bind, &[]);
            pass.draw(0..6, 0..self.n);
        }
        {
            let color = &[
                cleared(&self.acc_wn, wgpu::Color::TRANSPARENT),
                cleared(&self.acc_wk, wgpu::Color::TRANSPARENT),
            ];
            let depth = depth_attachment(&self.depth, wgpu::LoadOp::Load, true);
            let mut pass = timer.render_pass(enc, "splats.raster_accum", color, depth);
            pass.set_pipeline(&self.accum_pipe);
            pass.set_bind_group(0, &self.bind, &[]);
            pass.draw(0..6, 0..self.n);
        }
        encode_stage(
            enc,
            timer,
            "splats.raster_shade",
            &self.shade,
            &self.bind_shade,
            None,
            self.pixels,
        );
    }
}
