//! The splat renderers (§7.6), three back ends of the same passes:
//! - [`TiledSplats`] (the default, compute): splats binned to 16×16 screen tiles, each tile
//!   blended in workgroup memory (`splat_tiled.wgsl`);
//! - [`ComputeSplats`] (compute, naive): one thread per splat with global atomics per pixel:
//!   `splat_atomic.wgsl` (clear, front-most depth, visibility test and alpha/normal
//!   accumulation), `splat_shade.wgsl` (one thread per pixel: normalise, perturb by
//!   curvature, shade);
//! - [`RasterSplats`] (hardware raster, the chapter's way): `splat_raster.wgsl` and
//!   `splat_raster_shade.wgsl`.
//!
//! The two compute back ends sum in 16.16 fixed point with integer atomics, so their images are
//! identical and do not depend on thread order.

use super::grid::Scan;
use super::{encode_pipeline, encode_stage, ComputeStage};
use crate::error::GpuError;
use crate::shader::{create_module, AtomsModule};
use crate::timing::PassTimer;
use crate::util::{
    bind, buf, cleared, color_target, compute_pipeline, depth_attachment, depth_test, layout,
    read_buffer_at, render_pipeline, storage, tex, texture, Kind,
};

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
    pub fn new(device: &wgpu::Device, input: SplatInputs, pixels: u32) -> Result<Self, GpuError> {
        let SplatInputs { params, pos, normal, rep, image, n } = input;
        use Kind::*;
        let k_splat = [Uniform, Read, Read, ReadWrite, ReadWrite, Read];
        let m = create_module(device, "splat_atomic", AtomsModule::Grid)?;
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
        let bufs = [params, pos, normal, &depth_buf, &accum, rep];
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

/// What every splat back end draws from and into: the render uniform, the particles' positions,
/// normals (w: curvature) and repulsion output (w: σ), the RGBA8 image, the particle count.
#[derive(Debug, Clone, Copy)]
pub struct SplatInputs<'a> {
    pub params: &'a wgpu::Buffer,
    pub pos: &'a wgpu::Buffer,
    pub normal: &'a wgpu::Buffer,
    pub rep: &'a wgpu::Buffer,
    pub image: &'a wgpu::Buffer,
    pub n: u32,
}

/// The tile-binned compute back end (`splat_tiled.wgsl`): count per tile, scan, scatter splat
/// indices into per-tile lists, then one workgroup per 16×16 tile blends its splats into the
/// tile's depth and alpha buffers in workgroup memory (no global atomics per pixel).
#[derive(Debug)]
pub struct TiledSplats {
    count: wgpu::ComputePipeline,
    scatter: wgpu::ComputePipeline,
    render: wgpu::ComputePipeline,
    bind: wgpu::BindGroup,
    scan: Scan,
    tile_start: wgpu::Buffer,
    tile_fill: wgpu::Buffer,
    tiles: u32,
    /// Capacity of the tile lists (splat–tile pairs).
    pub cap: u32,
    n: u32,
}

/// Tile-list entries to allocate before the first frame says how many there are.
pub fn initial_list_capacity(n: u32) -> u32 {
    n.saturating_mul(4).max(1 << 16)
}

impl TiledSplats {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        device: &wgpu::Device,
        input: SplatInputs,
        (width, height): (u32, u32),
        cap: u32,
    ) -> Result<Self, GpuError> {
        let SplatInputs { params, pos, normal, rep, image, n } = input;
        use Kind::*;
        let limit = device.limits().max_storage_buffer_binding_size;
        if cap as u64 * 4 > limit {
            return Err(GpuError::Invalid(format!(
                "{cap} splat tile entries need {} bytes; the adapter binds at most {limit}",
                cap as u64 * 4
            )));
        }
        let tiles = width.div_ceil(16) * height.div_ceil(16);
        let kinds = [Uniform, Read, Read, ReadWrite, ReadWrite, ReadWrite, ReadWrite, Read];
        let l = layout(device, "metasurf.splats.tiled", &kinds, wgpu::ShaderStages::COMPUTE);
        let m = create_module(device, "splat_tiled", AtomsModule::Grid)?;
        let pipe = |entry: &str| {
            compute_pipeline(device, &format!("metasurf.splat_tiled.{entry}"), &[&l], &m, entry)
        };
        let tile_start = storage(device, "metasurf.splats.tile_start", (tiles as u64 + 1) * 4);
        let tile_fill = storage(device, "metasurf.splats.tile_fill", tiles as u64 * 4);
        let list = storage(device, "metasurf.splats.list", cap as u64 * 4);
        let bind = bind(
            device,
            "metasurf.splats.tiled",
            &l,
            &[params, pos, normal, &tile_start, &tile_fill, &list, image, rep],
        );
        let scan = Scan::new(device, &tile_start, tiles + 1)?;
        Ok(Self {
            count: pipe("cs_count")?,
            scatter: pipe("cs_scatter")?,
            render: pipe("cs_render")?,
            bind,
            scan,
            tile_start,
            tile_fill,
            tiles,
            cap,
            n,
        })
    }

    pub fn encode(&self, enc: &mut wgpu::CommandEncoder, timer: &mut PassTimer) {
        enc.clear_buffer(&self.tile_start, 0, None);
        enc.clear_buffer(&self.tile_fill, 0, None);
        let b = &self.bind;
        encode_pipeline(enc, timer, "splats.count", &self.count, b, None, self.n);
        self.scan.encode(&mut timer.compute_pass(enc, "splats.scan"));
        encode_pipeline(enc, timer, "splats.scatter", &self.scatter, b, None, self.n);
        encode_pipeline(enc, timer, "splats.tiles", &self.render, b, None, self.tiles * 256);
    }

    /// Splat–tile pairs of the last frame (read back; above `cap`, some were dropped).
    pub fn entries(&self, device: &wgpu::Device, queue: &wgpu::Queue) -> Result<u32, GpuError> {
        let at = self.tiles as u64 * 4; // the scan's sentinel: the total
        Ok(read_buffer_at::<u32>(device, queue, &self.tile_start, at, 1, "tile lists")?[0])
    }
}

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
        let SplatInputs { params, pos, normal, rep, image, n } = input;
        use wgpu::TextureFormat as F;
        use Kind::*;
        let formats = if float32_blend {
            (F::Rgba32Float, F::R32Float)
        } else {
            (F::Rgba16Float, F::R16Float)
        };
        let m = create_module(device, "splat_raster", AtomsModule::Grid)?;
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
        let bind = bind(device, "metasurf.splats.raster", &l, &[params, pos, normal, rep]);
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
