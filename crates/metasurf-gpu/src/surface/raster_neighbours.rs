//! The chapter's two-pass raster neighbour search (§7.3.3, `shaders/raster_neighbours.wgsl`):
//! point pass with depth test, additive quad pass, then a compute gather at each particle's pixel.

use crate::device::shader::create_module;
use crate::device::timing::PassTimer;
use crate::device::ComputeStage;
use crate::device::{
    buf, cleared, color_target, depth_attachment, depth_test, dispatch, layout, render_pipeline,
    tex, texture, Kind,
};
use crate::error::GpuError;
use metasurf_core::atoms::AtomStructure;

#[derive(Debug)]
pub struct RasterNeighbours {
    points: wgpu::RenderPipeline,
    splats: wgpu::RenderPipeline,
    gather: ComputeStage,
    bind_points: wgpu::BindGroup,
    bind_splats: wgpu::BindGroup,
    bind_gather: wgpu::BindGroup,
    pos_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
    acc_view: wgpu::TextureView,
    pub size: u32,
    pub acc_format: wgpu::TextureFormat,
    n: u32,
}

impl RasterNeighbours {
    /// `size`² viewport; `float32_blend` picks Rgba32Float accumulation (else Rgba16Float).
    pub fn new(
        device: &wgpu::Device,
        float32_blend: bool,
        params: &wgpu::Buffer,
        pinfo: &wgpu::Buffer,
        pos: &wgpu::Buffer,
        force_sigma: &wgpu::Buffer,
        stats: &wgpu::Buffer,
        n: u32,
        size: u32,
    ) -> Result<Self, GpuError> {
        let module = create_module(device, "raster_neighbours", AtomStructure::Grid)?;
        let vf = wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT;
        use Kind::*;
        let l_points = layout(device, "metasurf.raster.points", &[Uniform, Read, Read], vf);
        let l_splats =
            layout(device, "metasurf.raster.splats", &[Uniform, Read, Read, Texture], vf);
        let gather = ComputeStage::with_module(
            device,
            "raster_neighbours",
            &module,
            "cs_gather",
            &[Uniform, Read, Read, Texture, Texture, ReadWrite, ReadWrite],
            None,
        )?;
        let acc_format = if float32_blend {
            wgpu::TextureFormat::Rgba32Float
        } else {
            wgpu::TextureFormat::Rgba16Float
        };
        let points = render_pipeline(
            device,
            "metasurf.raster.points",
            &l_points,
            &module,
            ("vs_points", "fs_points"),
            wgpu::PrimitiveTopology::PointList,
            &[color_target(wgpu::TextureFormat::Rgba32Float, false)],
            Some(depth_test(true, wgpu::CompareFunction::Less)),
        )?;
        let splats = render_pipeline(
            device,
            "metasurf.raster.splats",
            &l_splats,
            &module,
            ("vs_splat", "fs_splat"),
            wgpu::PrimitiveTopology::TriangleList,
            &[color_target(acc_format, true)],
            None,
        )?;
        let pos_view = texture(
            device,
            "metasurf.raster.positions",
            (size, size),
            wgpu::TextureFormat::Rgba32Float,
        );
        let depth_view = texture(
            device,
            "metasurf.raster.depth",
            (size, size),
            wgpu::TextureFormat::Depth32Float,
        );
        let acc_view = texture(device, "metasurf.raster.accumulation", (size, size), acc_format);
        let bind_points = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("metasurf.raster.points"),
            layout: &l_points,
            entries: &[buf(0, params), buf(1, pinfo), buf(2, pos)],
        });
        let bind_splats = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("metasurf.raster.splats"),
            layout: &l_splats,
            entries: &[buf(0, params), buf(1, pinfo), buf(2, pos), tex(3, &pos_view)],
        });
        let bind_gather = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("metasurf.raster.gather"),
            layout: &gather.layout,
            entries: &[
                buf(0, params),
                buf(1, pinfo),
                buf(2, pos),
                tex(3, &pos_view),
                tex(4, &acc_view),
                buf(5, force_sigma),
                buf(6, stats),
            ],
        });
        Ok(Self {
            points,
            splats,
            gather,
            bind_points,
            bind_splats,
            bind_gather,
            pos_view,
            depth_view,
            acc_view,
            size,
            acc_format,
            n,
        })
    }

    pub fn encode(&self, enc: &mut wgpu::CommandEncoder, timer: &mut PassTimer) {
        {
            let writes = timer.render_writes("raster.points");
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("metasurf.raster.points"),
                color_attachments: &[cleared(
                    &self.pos_view,
                    wgpu::Color { r: 0.0, g: 0.0, b: 0.0, a: -1.0 },
                )],
                depth_stencil_attachment: depth_attachment(
                    &self.depth_view,
                    wgpu::LoadOp::Clear(1.0),
                    false,
                ),
                timestamp_writes: writes,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&self.points);
            pass.set_bind_group(0, &self.bind_points, &[]);
            pass.draw(0..self.n, 0..1);
        }
        {
            let writes = timer.render_writes("raster.splats");
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("metasurf.raster.splats"),
                color_attachments: &[cleared(&self.acc_view, wgpu::Color::TRANSPARENT)],
                depth_stencil_attachment: None,
                timestamp_writes: writes,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&self.splats);
            pass.set_bind_group(0, &self.bind_splats, &[]);
            pass.draw(0..6, 0..self.n);
        }
        let mut pass = timer.compute_pass(enc, "raster.gather");
        pass.set_pipeline(&self.gather.pipeline);
        pass.set_bind_group(0, &self.bind_gather, &[]);
        dispatch(&mut pass, self.n);
    }
}
