//! The chapter's two-pass raster neighbour search (§7.3.3, `shaders/surface/raster_neighbours.wgsl`):
//! point pass with depth test, additive quad pass, then a compute gather at each particle's pixel.

use super::SurfaceBuffers;
use crate::device::shader::create_module;
use crate::device::timing::PassTimer;
use crate::device::ComputeStage;
use crate::device::{bind_entries, checked_layout, Entry};
use crate::device::{
    cleared, color_target, depth_attachment, depth_test, dispatch, render_pipeline, texture,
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
        b: &SurfaceBuffers,
        size: u32,
    ) -> Result<Self, GpuError> {
        let (params, pinfo, pos, n) = (b.params, &b.grid.info, b.pos, b.n);
        let module = create_module(device, "raster_neighbours", AtomStructure::Grid)?;
        let acc_format = if float32_blend {
            wgpu::TextureFormat::Rgba32Float
        } else {
            wgpu::TextureFormat::Rgba16Float
        };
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
        // The points pass binds the first three, the splat pass one more, the gather pass all.
        let gather_entries = [
            Entry::uniform("P", params),
            Entry::read("pinfo", pinfo),
            Entry::read("pos", pos),
            Entry::texture("pos_tex", &pos_view),
            Entry::texture("acc_tex", &acc_view),
            Entry::read_write("force_sigma", b.force_sigma),
            Entry::read_write("stats", b.stats),
        ];
        let (common, splat_entries) = (&gather_entries[..3], &gather_entries[..4]);
        let vf = wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT;
        let l_points = checked_layout(device, "raster_neighbours", common, vf)?;
        let l_splats = checked_layout(device, "raster_neighbours", splat_entries, vf)?;
        let gather = ComputeStage::with_module(
            device,
            "raster_neighbours",
            &module,
            "cs_gather",
            &gather_entries,
            None,
        )?;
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
        let bind_points = bind_entries(device, "metasurf.raster.points", &l_points, common);
        let bind_splats = bind_entries(device, "metasurf.raster.splats", &l_splats, splat_entries);
        let bind_gather = gather.bind(device, &gather_entries);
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
            let color = &[cleared(&self.pos_view, wgpu::Color { r: 0.0, g: 0.0, b: 0.0, a: -1.0 })];
            let depth = depth_attachment(&self.depth_view, wgpu::LoadOp::Clear(1.0), false);
            let mut pass = timer.render_pass(enc, "raster.points", color, depth);
            pass.set_pipeline(&self.points);
            pass.set_bind_group(0, &self.bind_points, &[]);
            pass.draw(0..self.n, 0..1);
        }
        {
            let color = &[cleared(&self.acc_view, wgpu::Color::TRANSPARENT)];
            let depth = None;
            let mut pass = timer.render_pass(enc, "raster.splats", color, depth);
            pass.set_pipeline(&self.splats);
            pass.set_bind_group(0, &self.bind_splats, &[]);
            pass.draw(0..6, 0..self.n);
        }
        let pass = timer.compute_pass(enc, "raster.gather");
        pass.set_pipeline(&self.gather.pipeline);
        pass.set_bind_group(0, &self.bind_gather, &[]);
        dispatch(pass, self.n);
    }
}
