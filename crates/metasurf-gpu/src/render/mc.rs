//! GPU marching cubes of F, the baseline the chapter's points are measured against
//! (`shaders/render/mc.wgsl`: setup, field, classify, scan, generate, args; then
//! `shaders/render/mc_draw.wgsl` rasterises the triangles with a depth test and
//! `shaders/render/resolve.wgsl` packs the image).
//!
//! How it works: everything stays on the GPU. The grid spans the atom grid's bounds (built on the
//! GPU each step) grown by h_a, with `res` cells along the longest axis; buffers are sized for a
//! cube of `res`³ cells. Classify writes each cell's triangle count, the prefix sum turns counts
//! into first-triangle offsets (one sentinel element past the end becomes the total), generate
//! writes the triangles, and the draw is indirect, so no count is read back to draw. The total is
//! read back after the frame only to see whether the triangle buffer was large enough; if not,
//! [`MarchingCubes::triangles`] reports it and the renderer builds a larger one and draws again.
//! The case table comes from `metasurf_core::quality::marching_cubes`, which is also the CPU reference.

use crate::device::shader::create_module;
use crate::device::timing::PassTimer;
use crate::device::{bind_entries, checked_layout, Entry};
use crate::device::{check_binding, encode_pipeline, encode_stage, ComputeStage};
use crate::device::{
    cleared, color_target, compute_pipeline, depth_attachment, depth_test, read_buffer,
    render_pipeline, storage, storage_init, texture, uniform,
};
use crate::error::{GpuError, RenderError};
use crate::gpu_data::McParams;
use crate::scan::Scan;
use metasurf_core::atoms::AtomStructure;

/// One marching-cubes resolution with its buffers, for one image size.
#[derive(Debug)]
pub struct MarchingCubes {
    pub res: u32,
    pub cap_tris: u32,
    cap_cells: u32,
    cap_vertices: u32,
    setup: wgpu::ComputePipeline,
    field: wgpu::ComputePipeline,
    classify: wgpu::ComputePipeline,
    generate: wgpu::ComputePipeline,
    args_stage: wgpu::ComputePipeline,
    bind: wgpu::BindGroup,
    scan: Scan,
    draw: wgpu::RenderPipeline,
    draw_bind: wgpu::BindGroup,
    resolve: ComputeStage,
    resolve_bind: wgpu::BindGroup,
    color: wgpu::TextureView,
    depth: wgpu::TextureView,
    /// GridInfo of the vertex grid (dims = vertices per axis).
    pub info: wgpu::Buffer,
    /// F at the grid vertices.
    pub values: wgpu::Buffer,
    /// Triangle counts per cell, then (after the scan) first-triangle offsets; cap_cells + 1.
    pub counts: wgpu::Buffer,
    /// (position, normal) per vertex, three vertices per triangle.
    pub verts: wgpu::Buffer,
    args: wgpu::Buffer,
    pixels: u32,
}

/// Triangles to allocate for `res` before the first frame says how many there are.
pub fn initial_triangle_capacity(res: u32) -> u32 {
    res.saturating_mul(res).saturating_mul(8).max(4096)
}

impl MarchingCubes {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        device: &wgpu::Device,
        atoms_layout: &wgpu::BindGroupLayout,
        sim_params: &wgpu::Buffer,
        render_params: &wgpu::Buffer,
        image: &wgpu::Buffer,
        (width, height): (u32, u32),
        res: u32,
        cap_tris: u32,
    ) -> Result<Self, GpuError> {
        if !(2..=1024).contains(&res) {
            return Err(RenderError::McResolution { res }.into());
        }
        let cap_vertices = (res + 1).pow(3);
        let cap_cells = res.pow(3);
        let vert_bytes = cap_tris as u64 * 3 * 32;
        for (what, bytes) in [
            ("field values", cap_vertices as u64 * 4),
            ("cell counts", (cap_cells as u64 + 1) * 4),
            ("triangles", vert_bytes),
        ] {
            check_binding(device, || format!("marching cubes at {res}³: the {what}"), bytes)?;
        }
        let table: Vec<i32> = metasurf_core::quality::marching_cubes::table()
            .iter()
            .flat_map(|c| c.iter().map(|&e| e as i32))
            .collect();
        let params =
            uniform(device, "metasurf.mc.params", &McParams { res, cap_cells, cap_tris, _pad: 0 });
        let info = storage(device, "metasurf.mc.info", 48);
        let values = storage(device, "metasurf.mc.values", cap_vertices as u64 * 4);
        let counts = storage(device, "metasurf.mc.counts", (cap_cells as u64 + 1) * 4);
        let cases = storage_init(device, "metasurf.mc.cases", &table);
        let verts = storage(device, "metasurf.mc.verts", vert_bytes);
        let args = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("metasurf.mc.args"),
            size: 32,
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::INDIRECT
                | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let entries = [
            Entry::uniform("P", sim_params),
            Entry::uniform("M", &params),
            Entry::read_write("info", &info),
            Entry::read_write("values", &values),
            Entry::read_write("counts", &counts),
            Entry::read("cases", &cases),
            Entry::read_write("verts", &verts),
            Entry::read_write("args", &args),
        ];
        let l = checked_layout(device, "mc", &entries, wgpu::ShaderStages::COMPUTE)?;
        let m = create_module(device, "mc", AtomStructure::Grid)?;
        let pipe = |entry: &str| {
            compute_pipeline(
                device,
                &format!("metasurf.mc.{entry}"),
                &[&l, atoms_layout],
                &m,
                entry,
            )
        };
        let bind = bind_entries(device, "metasurf.mc.bind", &l, &entries);
        let scan = Scan::new(device, &counts, cap_cells + 1)?;
        let dm = create_module(device, "mc_draw", AtomStructure::Grid)?;
        let draw_entries = [Entry::uniform("R", render_params), Entry::read("verts", &verts)];
        let vf = wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT;
        let dl = checked_layout(device, "mc_draw", &draw_entries, vf)?;
        let draw = render_pipeline(
            device,
            "metasurf.mc.draw",
            &dl,
            &dm,
            ("vs_mesh", "fs_mesh"),
            wgpu::PrimitiveTopology::TriangleList,
            &[color_target(wgpu::TextureFormat::Rgba32Float, false)],
            Some(depth_test(true, wgpu::CompareFunction::Less)),
        )?;
        let draw_bind = bind_entries(device, "metasurf.mc.draw", &dl, &draw_entries);
        let size = (width, height);
        let color = texture(device, "metasurf.mc.color", size, wgpu::TextureFormat::Rgba32Float);
        let depth = texture(device, "metasurf.mc.depth", size, wgpu::TextureFormat::Depth32Float);
        let resolving = [
            Entry::uniform("R", render_params),
            Entry::texture("color", &color),
            Entry::read_write("image", image),
        ];
        let resolve = ComputeStage::new(device, "resolve", "cs_main", &resolving, None)?;
        let resolve_bind = resolve.bind(device, &resolving);
        Ok(Self {
            res,
            cap_tris,
            cap_cells,
            cap_vertices,
            setup: pipe("cs_setup")?,
            field: pipe("cs_field")?,
            classify: pipe("cs_classify")?,
            generate: pipe("cs_generate")?,
            args_stage: pipe("cs_args")?,
            bind,
            scan,
            draw,
            draw_bind,
            resolve,
            resolve_bind,
            color,
            depth,
            info,
            values,
            counts,
            verts,
            args,
            pixels: width * height,
        })
    }

    /// Records the mesh extraction (no drawing).
    pub fn encode_mesh(
        &self,
        enc: &mut wgpu::CommandEncoder,
        timer: &mut PassTimer,
        atoms: &wgpu::BindGroup,
    ) {
        let (b, a) = (&self.bind, Some(atoms));
        encode_pipeline(enc, timer, "mc.setup", &self.setup, b, a, 1);
        encode_pipeline(enc, timer, "mc.field", &self.field, b, a, self.cap_vertices);
        encode_pipeline(enc, timer, "mc.classify", &self.classify, b, a, self.cap_cells + 1);
        self.scan.encode(timer.compute_pass(enc, "mc.scan"));
        encode_pipeline(enc, timer, "mc.generate", &self.generate, b, a, self.cap_cells);
        encode_pipeline(enc, timer, "mc.args", &self.args_stage, b, a, 1);
    }

    /// Records extraction, the indirect draw and the resolve into the image.
    pub fn encode(
        &self,
        enc: &mut wgpu::CommandEncoder,
        timer: &mut PassTimer,
        atoms: &wgpu::BindGroup,
    ) {
        self.encode_mesh(enc, timer, atoms);
        {
            let color = &[cleared(&self.color, wgpu::Color::TRANSPARENT)];
            let depth = depth_attachment(&self.depth, wgpu::LoadOp::Clear(1.0), false);
            let mut pass = timer.render_pass(enc, "mc.draw", color, depth);
            pass.set_pipeline(&self.draw);
            pass.set_bind_group(0, &self.draw_bind, &[]);
            pass.draw_indirect(&self.args, 0);
        }
        encode_stage(
            enc,
            timer,
            "mc.resolve",
            &self.resolve,
            &self.resolve_bind,
            None,
            self.pixels,
        );
    }

    /// The last frame's triangle count (read back; it may exceed `cap_tris`, when the frame
    /// drew only the first `cap_tris`).
    pub fn triangles(&self, device: &wgpu::Device, queue: &wgpu::Queue) -> Result<u32, GpuError> {
        Ok(read_buffer::<u32>(device, queue, &self.args, 5, "marching-cubes triangle count")?[4])
    }
}
