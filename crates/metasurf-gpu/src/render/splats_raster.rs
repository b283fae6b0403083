//! The hardware-raster splat back end, the chapter's way (`shaders/render/splat_raster.wgsl`,
//! `shaders/render/splat_raster_shade.wgsl`).

use super::splats::SplatInputs;
use crate::device::pipeline::{
    bind, buf, cleared, color_target, depth_attachment, depth_test, layout, render_pipeline, tex,
    Kind,
};
use crate::device::resources::texture;
use crate::device::shader::create_module;
use crate::device::stage::{encode_stage, ComputeStage};
use crate::device::timing::PassTimer;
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
        let SplatInputs { params, pos, normal, force_sigma, image, n } = input;
        use wgpu::TextureFormat as F;
        use Kind::*;
        let formats = if float32_blend {
            (F::Rgba32Float, F::R32Float)
        } else {
            (F::Rgba16Float, F::R16Float)
        };
        let m = create_module(device, "splat_raster", AtomStructure::Grid)?;
        let l = layout(
            device,
            "metasurf.splats.raster",
            &[Uniform, Read, Read, Read],
            wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
        );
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
        let shade = ComputeStage::new(
            device,
            "splat_raster_shade",
            "cs_main",
            &[Uniform, Texture, Texture, ReadWrite],
            None,
        )?;
        let depth = texture(device, "metasurf.splats.raster_depth", size, F::Depth32Float);
        let acc_wn = texture(device, "metasurf.splats.raster_wn", size, formats.0);
        let acc_wk = texture(device, "metasurf.splats.raster_wk", size, formats.1);
        let bind = bind(device, "metasurf.splats.raster", &l, &[params, pos, normal, force_sigma]);
        let bind_shade = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("metasurf.splats.raster_shade"),
            layout: &shade.layout,
            entries: &[buf(0, params), tex(1, &acc_wn), tex(2, &acc_wk), buf(3, image)],
        });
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
            let writes = timer.render_writes("splats.raster_depth");
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("metasurf.splats.raster_depth"),
                color_attachments: &[],
                depth_stencil_attachment: depth_attachment(
                    &self.depth,
                    wgpu::LoadOp::Clear(1.0),
                    true,
                ),
                timestamp_writes: writes,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&self.depth_pipe);
            pass.set_bind_group(0, &self.bind, &[]);
            pass.draw(0..6, 0..self.n);
        }
        {
            let writes = timer.render_writes("splats.raster_accum");
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("metasurf.splats.raster_accum"),
                color_attachments: &[
                    cleared(&self.acc_wn, wgpu::Color::TRANSPARENT),
                    cleared(&self.acc_wk, wgpu::Color::TRANSPARENT),
                ],
                depth_stencil_attachment: depth_attachment(&self.depth, wgpu::LoadOp::Load, true),
                timestamp_writes: writes,
                occlusion_query_set: None,
                multiview_mask: None,
            });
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
