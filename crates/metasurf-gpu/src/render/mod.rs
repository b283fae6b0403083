//! Pictures of the surface: the chapter's splats (§7.6) by one of three back ends, marching cubes
//! of the field, and a ray-traced ground truth of the exact field, all with the same camera,
//! environment and shading, so their difference is the method's error. FLIP (nv-flip), PSNR and
//! coverage-mask holes compare images.
//!
//! How it works: [`Renderer::render`] fills one RenderParams uniform (camera matrices and pixel
//! rays, image size, splat radius, visibility offset, glass, adaptive size), builds the method's
//! passes on first use, records them and reads back an RGBA8 image. Points: `splats_*.rs`
//! ([`SplatBackend`]). Marching cubes: `mc.rs`. Ray tracing: `raytrace.rs`. The
//! last two walk the GPU atom grid, which is why the renderer needs the Grid atom structure.
//! The tiled splats' list total comes back a frame or more late, without waiting; where it
//! passed the lists' capacity, they are rebuilt 25 % larger than needed for the next frames,
//! and the frame that was short drew its cut tiles from every splat (the same picture, only
//! slower). When a frame reports that the triangle buffer (marching cubes) was too small, it is
//! rebuilt 25 % larger than needed and the frame is drawn again (the count read back, waiting,
//! every frame). The image itself comes back asynchronously where
//! the caller wants it so ([`Renderer::render_pending`], [`Renderer::finish`]): the copy into one
//! of two reused staging buffers and its map are queued behind the render, and the caller
//! collects the picture after it has queued the next frame's steps, copied out or left mapped
//! for a worker thread to encode ([`Renderer::finish_frame`]).

pub mod camera;
pub mod mc;
pub mod raytrace;
pub mod splats;
pub mod splats_atomic;
pub mod splats_raster;
pub mod splats_tiled;

use crate::compare::Image;
use crate::device::context::GpuContext;
use crate::device::timing::PassTimer;
use crate::device::ComputePass;
use crate::device::{check_binding, storage, uniform, write, MappedRead, PendingRead};
use crate::error::{GpuError, RenderError};
use crate::gpu_data::RenderParams;
use crate::render::mc::{initial_triangle_capacity, MarchingCubes};
use crate::surface::GpuSurfaceParticles;
pub use camera::Camera;
use glam::DVec3;
use metasurf_core::atoms::AtomStructure;
use serde::Serialize;
use splats::SplatInputs;
use splats_atomic::AtomicSplats;
use splats_raster::RasterSplats;
use splats_tiled::{initial_list_capacity, TiledSplats};

bitflags::bitflags! {
    /// What a render draws (`RenderParams.flags`), mirrored by the `RENDER_*` constants of
    /// `shaders/common/render.wgsl` (`tests/shaders.rs` checks that the values agree).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct RenderFlags: u32 {
        /// The coverage mask (white where the method found the surface, black elsewhere)
        /// instead of the picture.
        const MASK = 1;
        /// Points, tiled back end: shade each covered pixel with the exact field's normal,
        /// −∇F / |∇F| at the front splat's hit (`shaders/render/field_shade.wgsl`), instead of the
        /// splats' blended normals (§7.6). Coverage is the splats' own. Not in the chapter.
        const FIELD_NORMALS = 2;
    }
}

bitflags::bitflags! {
    /// Test-only changes to the splat passes (`RenderParams.test_switches`, the `TEST_*`
    /// constants of `shaders/common/render.wgsl`), kept apart from [`RenderFlags`]: production
    /// renders never set them; tests use them to prove that the image tests catch a broken pass.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct TestSwitches: u32 {
        /// The shading uses the accumulated normal without normalising it by the weight.
        const BREAK_SHADING = 1;
        /// Every hit passes the visibility test (no depth test).
        const BREAK_VISIBILITY = 2;
        /// Splat footprints 3× wider than the bound: the image must not change.
        const WIDE_FOOTPRINTS = 4;
    }
}

/// What draws the surface.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// The chapter's splats.
    Points,
    /// The ray-traced exact field (ground truth).
    Raytrace,
    /// Marching cubes of F with this many cells along the longest axis, rasterised.
    Mc(u32),
}

impl From<&metasurf_core::scene::GlassSpec> for Glass {
    fn from(g: &metasurf_core::scene::GlassSpec) -> Self {
        Self {
            centre: g.centre,
            bottom: g.bottom,
            top: g.top,
            radius: g.radius,
            thickness: g.thickness,
        }
    }
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Self::Points => "points",
            Self::Raytrace => "raytrace",
            Self::Mc(_) => "mc",
        }
    }

    /// The name with the marching-cubes resolution, e.g. `mc 256³`.
    pub fn label(self) -> String {
        match self {
            Self::Mc(r) => format!("mc {r}³"),
            m => m.name().to_string(),
        }
    }
}

/// How the points' splats are drawn; all three run the same §7.6 passes with the same shading.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum SplatBackend {
    /// Compute: splats binned to 16×16 tiles, blended per pixel in workgroup memory (default).
    #[default]
    Tiled,
    /// Compute: one thread per splat, global atomic min/add per covered pixel.
    Atomic,
    /// Hardware raster: quads with a depth pass and additive blending, the chapter's way.
    Raster,
}

impl SplatBackend {
    pub const ALL: [SplatBackend; 3] = [Self::Tiled, Self::Atomic, Self::Raster];

    pub fn name(self) -> &'static str {
        match self {
            Self::Tiled => "tiled",
            Self::Atomic => "atomic",
            Self::Raster => "raster",
        }
    }
}

/// A glass container drawn around the fluid (an open cylinder with thin walls), in world units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Glass {
    /// Axis position (x, z).
    pub centre: [f64; 2],
    pub bottom: f64,
    pub top: f64,
    /// Outer radius.
    pub radius: f64,
    pub thickness: f64,
}

/// The render passes for one image size over one [`GpuSurfaceParticles`].
#[derive(Debug)]
pub struct Renderer {
    pub width: u32,
    pub height: u32,
    params: wgpu::Buffer,
    image: wgpu::Buffer,
    /// Per pixel, the tiled splats' front hit distance (for `field_shade`).
    depth: wgpu::Buffer,
    field_shade: ComputePass,
    /// Shade the tiled points with the exact field's normal ([`RenderFlags::FIELD_NORMALS`] on
    /// every render).
    pub field_normals: bool,
    /// The splat back end Method::Points uses.
    pub backend: SplatBackend,
    tiled: Option<TiledSplats>,
    atomic: Option<AtomicSplats>,
    raster: Option<RasterSplats>,
    float32_blend: bool,
    ray: ComputePass,
    timer: PassTimer,
    device: wgpu::Device,
    queue: wgpu::Queue,
    /// (pass, ms) of the last render, when the adapter has timestamps.
    pub last_times: Vec<(&'static str, f64)>,
    /// The glass container to draw, if any.
    pub glass: Option<Glass>,
    /// Adaptive splat size: the largest factor a splat may grow by where its particle has fewer
    /// neighbours than an even sampling (radius × √(σ_even / σ), clamped to [1, this]); 1 = off.
    pub adaptive_size: f64,
    /// Marching cubes at the last resolution asked for (built on first use).
    mc: Option<MarchingCubes>,
    /// Triangles of the last marching-cubes frame.
    pub last_triangles: u32,
    /// Read the passes' GPU times back after each render (a wait for the GPU per frame), when
    /// the adapter has timestamps. On by default.
    pub read_times: bool,
    /// Image-sized staging buffers that finished frames gave back, for the next ones.
    staging: Vec<wgpu::Buffer>,
    /// Where mapped frames ([`Frame::Mapped`]) send their staging buffers back once read, and
    /// how many are out.
    staging_back: (std::sync::mpsc::Sender<wgpu::Buffer>, std::sync::mpsc::Receiver<wgpu::Buffer>),
    mapped_out: usize,
    /// The tiled lists' total of a recent frame on its way back, and a spare staging buffer.
    tile_count: Option<PendingRead>,
    tile_count_spare: Option<wgpu::Buffer>,
    /// The lists' capacity to rebuild them with, after a total that passed it.
    grow_tiles: Option<u32>,
}

/// A finished frame's picture ([`Renderer::finish_frame`]): copied out, or still in its mapped
/// staging buffer.
#[derive(Debug)]
pub enum Frame {
    Copied(Image),
    Mapped(MappedImage),
}

/// An RGBA8 picture in a mapped staging buffer, readable on any thread; dropped, the buffer goes
/// back to its renderer.
#[derive(Debug)]
pub struct MappedImage {
    read: MappedRead,
    pub width: u32,
    pub height: u32,
}

impl Frame {
    pub fn size(&self) -> (u32, u32) {
        match self {
            Frame::Copied(i) => (i.width, i.height),
            Frame::Mapped(m) => (m.width, m.height),
        }
    }

    /// Writes the picture as an RGBA8 PNG.
    pub fn save_png(
        &self,
        path: &std::path::Path,
    ) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        let (w, h) = self.size();
        self.with_rgba(|rgba| image::save_buffer(path, rgba, w, h, image::ColorType::Rgba8))??;
        Ok(())
    }

    /// `f` of the RGBA8 bytes, rows top to bottom.
    pub fn with_rgba<R>(&self, f: impl FnOnce(&[u8]) -> R) -> Result<R, GpuError> {
        match self {
            Frame::Copied(i) => Ok(f(&i.rgba)),
            Frame::Mapped(m) => m.read.with_bytes(f),
        }
    }
}

/// A rendered frame whose picture is on its way back ([`PendingRead`] of the image buffer).
/// [`Renderer::finish`] waits for it; later renders may be queued before that.
#[derive(Debug)]
pub struct PendingImage {
    read: PendingRead,
    width: u32,
    height: u32,
}

impl Renderer {
    pub fn new(
        ctx: &GpuContext,
        surface: &GpuSurfaceParticles,
        width: u32,
        height: u32,
    ) -> Result<Self, GpuError> {
        if surface.options.atoms != AtomStructure::Grid {
            return Err(RenderError::NeedsAtomGrid.into());
        }
        if width == 0 || height == 0 || width > 8192 || height > 8192 {
            return Err(RenderError::ImageSize { width, height }.into());
        }
        let accumulation = 20 * width as u64 * height as u64;
        check_binding(
            &ctx.device,
            || format!("a {width}x{height} image's accumulation"),
            accumulation,
        )?;
        let d = &ctx.device;
        let params = uniform(d, "metasurf.render.params", &RenderParams::default());
        let pixels = width * height;
        let image = storage(d, "metasurf.render.image", pixels as u64 * 4);
        let depth = storage(d, "metasurf.render.depth", pixels as u64 * 4);
        let ray = raytrace::raytrace(
            d,
            surface.atoms_layout(),
            surface.params_buffer(),
            &params,
            &image,
            pixels,
        )?;
        let field_shade = raytrace::field_shade(
            d,
            surface.atoms_layout(),
            surface.params_buffer(),
            &params,
            &image,
            &depth,
            pixels,
        )?;
        let timer = PassTimer::new(d, &ctx.queue, ctx.timestamps, 16);
        Ok(Self {
            width,
            height,
            params,
            image,
            depth,
            field_shade,
            field_normals: false,
            backend: SplatBackend::default(),
            tiled: None,
            atomic: None,
            raster: None,
            float32_blend: ctx.float32_blend,
            ray,
            timer,
            device: d.clone(),
            queue: ctx.queue.clone(),
            last_times: Vec::new(),
            glass: None,
            adaptive_size: 1.0,
            mc: None,
            last_triangles: 0,
            read_times: true,
            staging: Vec::new(),
            staging_back: std::sync::mpsc::channel(),
            mapped_out: 0,
            tile_count: None,
            tile_count_spare: None,
            grow_tiles: None,
        })
    }

    /// Renders the surface's current particles (points, by `self.backend`) or its current atom
    /// grid (marching cubes, ray tracing): the picture, or with [`RenderFlags::MASK`] the
    /// coverage mask.
    pub fn render(
        &mut self,
        surface: &GpuSurfaceParticles,
        camera: &Camera,
        method: Method,
        flags: RenderFlags,
    ) -> Result<Image, GpuError> {
        self.render_with_test_switches(surface, camera, method, flags, TestSwitches::empty())
    }

    /// [`Self::render`] into the image buffer only ([`Self::image_buffer`]), nothing read back:
    /// for a caller that shows the picture on the GPU (the viewer).
    pub fn render_in_place(
        &mut self,
        surface: &GpuSurfaceParticles,
        camera: &Camera,
        method: Method,
        flags: RenderFlags,
    ) -> Result<(), GpuError> {
        self.draw(surface, camera, method, flags, TestSwitches::empty())
    }

    /// The picture: one `u32` per pixel, row by row from the top, RGBA8 (red in the low byte),
    /// sRGB-encoded, as [`Image::rgba`] holds it.
    pub fn image_buffer(&self) -> &wgpu::Buffer {
        &self.image
    }

    /// [`Self::render`] without waiting for the picture: the render, the image's copy into a
    /// staging buffer and its map are queued, and the caller goes on (queues the next steps,
    /// say) before [`Self::finish`] collects it. The surface may change after this returns;
    /// the picture is of the particles as they were.
    pub fn render_pending(
        &mut self,
        surface: &GpuSurfaceParticles,
        camera: &Camera,
        method: Method,
        flags: RenderFlags,
    ) -> Result<PendingImage, GpuError> {
        self.draw(surface, camera, method, flags, TestSwitches::empty())?;
        Ok(self.read_image_async())
    }

    /// The picture of a [`Self::render_pending`] frame, waiting for that frame's work only
    /// (not for what was queued after it). Its staging buffer is kept for the next frames.
    pub fn finish(&mut self, pending: PendingImage) -> Result<Image, GpuError> {
        let (rgba, staging) = pending.read.finish(&self.device, "image")?;
        if self.staging.len() < 2 {
            self.staging.push(staging);
        }
        // The lists' total was queued before the image: it is back, and sizes the next frames.
        self.take_tile_count()?;
        Ok(Image { width: pending.width, height: pending.height, rgba })
    }

    /// [`Self::finish`] without copying the picture out of its staging buffer, which stays
    /// mapped until the [`Frame`] is dropped: a worker thread encodes it from there (the copy
    /// of a 1080p frame is 8 MB of the caller's time). At most [`Self::MAX_MAPPED`] frames, and
    /// [`Self::MAPPED_BYTES`] of them (but always one), are out so at once (their staging
    /// buffers are memory the GPU maps); past that the frame is copied as [`Self::finish`] does.
    pub fn finish_frame(&mut self, pending: PendingImage) -> Result<Frame, GpuError> {
        self.collect_staging();
        let bytes = 4 * pending.width as u64 * pending.height as u64;
        let most = (Self::MAPPED_BYTES / bytes.max(1)).clamp(1, Self::MAX_MAPPED as u64) as usize;
        if self.mapped_out >= most {
            return Ok(Frame::Copied(self.finish(pending)?));
        }
        let back = self.staging_back.0.clone();
        let read = pending.read.finish_mapped(&self.device, "image", back)?;
        self.mapped_out += 1;
        self.take_tile_count()?;
        Ok(Frame::Mapped(MappedImage { read, width: pending.width, height: pending.height }))
    }

    /// Frames mapped for reading at once, at most ([`Self::finish_frame`]).
    pub const MAX_MAPPED: usize = 8;
    /// Their bytes at most, but for one frame: 8 frames of 1080p, 2 of 4K (3840 × 2160).
    pub const MAPPED_BYTES: u64 = 80 << 20;

    /// The staging buffers that mapped frames have sent back since.
    fn collect_staging(&mut self) {
        while let Ok(b) = self.staging_back.1.try_recv() {
            debug_assert!(self.mapped_out > 0, "a staging buffer came back that was not out");
            self.mapped_out = self.mapped_out.saturating_sub(1);
            if self.staging.len() < 2 {
                self.staging.push(b);
            }
        }
    }

    /// Queues the image's copy into a staging buffer (reused where one is free) and its map.
    fn read_image_async(&mut self) -> PendingImage {
        let bytes = 4 * self.width as u64 * self.height as u64;
        let enc = self.device.create_command_encoder(&Default::default());
        self.collect_staging();
        let spare = self.staging.pop();
        let read = PendingRead::start(&self.device, &self.queue, enc, &self.image, bytes, spare);
        PendingImage { read, width: self.width, height: self.height }
    }

    /// [`Self::render`] with parts of the splat passes broken or changed on purpose. For tests
    /// only: they prove that the image tests catch such a change.
    #[doc(hidden)]
    pub fn render_with_test_switches(
        &mut self,
        surface: &GpuSurfaceParticles,
        camera: &Camera,
        method: Method,
        flags: RenderFlags,
        test_switches: TestSwitches,
    ) -> Result<Image, GpuError> {
        self.draw(surface, camera, method, flags, test_switches)?;
        let pending = self.read_image_async();
        self.finish(pending)
    }

    /// Records and submits one frame's passes into the image buffer (grown lists redrawn).
    fn draw(
        &mut self,
        surface: &GpuSurfaceParticles,
        camera: &Camera,
        method: Method,
        flags: RenderFlags,
        test_switches: TestSwitches,
    ) -> Result<(), GpuError> {
        let flags = if self.field_normals { flags | RenderFlags::FIELD_NORMALS } else { flags };
        let (vp, inv, tan_half) = camera.matrices(self.width as f64 / self.height as f64);
        let rays = camera.rays(self.width, self.height);
        let v4 = |v: DVec3| [v.x as f32, v.y as f32, v.z as f32, 0.0];
        let h_a = surface.field.h_a;
        let atom_radius = surface.field.single_atom_radius().unwrap_or(0.5 * h_a);
        let light = DVec3::new(0.4, 0.8, 0.3).normalize();
        let p = RenderParams {
            view_proj: vp.to_cols_array_2d(),
            inv_view_proj: inv.to_cols_array_2d(),
            eye: [camera.eye.x as f32, camera.eye.y as f32, camera.eye.z as f32, 1.0],
            light: [light.x as f32, light.y as f32, light.z as f32, 0.0],
            width: self.width,
            height: self.height,
            n: surface.n,
            flags: flags.bits(),
            splat_radius: surface.params.splat_radius() as f32,
            vis_offset: atom_radius as f32,
            step: (h_a / 8.0) as f32,
            focal_px: (self.height as f64 / (2.0 * tan_half)) as f32,
            glass: self.glass.map_or([0.0; 4], |g| {
                [g.centre[0] as f32, g.bottom as f32, g.centre[1] as f32, g.radius as f32]
            }),
            glass_top: self
                .glass
                .map_or([0.0; 4], |g| [g.top as f32, g.thickness as f32, 1.0, 0.0]),
            adaptive: [self.adaptive_size as f32, surface.params.even_sigma() as f32],
            test_switches: test_switches.bits(),
            _pad: 0,
            ray00: v4(rays[0]),
            ray_dx: v4(rays[1]),
            ray_dy: v4(rays[2]),
        };
        write(&self.queue, &self.params, &[p]);
        if let Method::Mc(res) = method {
            self.prepare_mc(surface, res)?;
        }
        if method == Method::Points {
            self.take_tile_count()?;
            self.prepare_splats(surface, None)?;
        }
        self.encode_and_submit(surface, method, flags)?;
        if let (Method::Points, SplatBackend::Tiled, Some(t)) = (method, self.backend, &self.tiled)
        {
            if self.tile_count.is_none() {
                let spare = self.tile_count_spare.take();
                self.tile_count = Some(t.request_entries(&self.device, &self.queue, spare));
            }
        }
        if let (Method::Mc(res), Some(mc)) = (method, &self.mc) {
            self.last_triangles = mc.triangles(&self.device, &self.queue)?;
            if self.last_triangles > mc.cap_tris {
                // The triangle buffer was too small: grow it with a margin and draw again.
                let cap = self.last_triangles.saturating_add(self.last_triangles / 4);
                self.mc = None;
                self.mc = Some(self.new_mc(surface, res, cap)?);
                self.encode_and_submit(surface, method, flags)?;
            }
        }
        Ok(())
    }

    /// Takes the tiled lists' total of the frame last asked for, if it has come back (never
    /// waits); where it passed the capacity, the lists are dropped, to be rebuilt 25 % larger
    /// than it by the next [`Self::prepare_splats`].
    fn take_tile_count(&mut self) -> Result<(), GpuError> {
        if !self.tile_count.as_mut().is_some_and(|r| r.ready(&self.device)) {
            return Ok(());
        }
        let Some(read) = self.tile_count.take() else { return Ok(()) };
        let (bytes, staging) = read.finish(&self.device, "tile lists")?;
        self.tile_count_spare = Some(staging);
        let entries = crate::device::cast_vec::<u32>(&bytes).first().copied().unwrap_or(0);
        if self.tiled.as_ref().is_some_and(|t| entries > t.cap) {
            self.tiled = None;
            self.grow_tiles = Some(entries.saturating_add(entries / 4));
        }
        Ok(())
    }

    /// Builds the current splat back end unless it is built (render does this itself); `cap`:
    /// the tiled back end's list capacity.
    pub fn prepare_splats(
        &mut self,
        s: &GpuSurfaceParticles,
        cap: Option<u32>,
    ) -> Result<(), GpuError> {
        let grow = match self.backend {
            SplatBackend::Tiled if self.tiled.is_none() => self.grow_tiles.take(),
            _ => None,
        };
        let (d, size, pixels) = (&self.device, (self.width, self.height), self.width * self.height);
        let input = SplatInputs {
            params: &self.params,
            pos: &s.pos,
            normal: &s.normal,
            force_sigma: &s.force_sigma,
            image: &self.image,
            depth: &self.depth,
            n: s.capacity,
        };
        match self.backend {
            SplatBackend::Tiled if self.tiled.is_none() => {
                let cap = cap.or(grow).unwrap_or_else(|| initial_list_capacity(s.n));
                self.tiled = Some(TiledSplats::new(d, input, size, cap)?);
            }
            SplatBackend::Atomic if self.atomic.is_none() => {
                self.atomic = Some(AtomicSplats::new(d, input, pixels)?);
            }
            SplatBackend::Raster if self.raster.is_none() => {
                let f32b = self.float32_blend;
                self.raster = Some(RasterSplats::new(d, input, size, f32b)?);
            }
            _ => {}
        }
        Ok(())
    }

    /// Builds marching cubes at `res` unless it is built already (render does this itself).
    pub fn prepare_mc(&mut self, surface: &GpuSurfaceParticles, res: u32) -> Result<(), GpuError> {
        if self.mc.as_ref().is_none_or(|m| m.res != res) {
            self.mc = None; // free the old resolution's buffers first
            self.mc = Some(self.new_mc(surface, res, initial_triangle_capacity(res))?);
        }
        Ok(())
    }

    /// Entries the tiled back end's lists hold, once built.
    pub fn tile_list_capacity(&self) -> Option<u32> {
        self.tiled.as_ref().map(|t| t.cap)
    }

    /// The marching-cubes passes and buffers, once built.
    pub fn mc(&self) -> Option<&MarchingCubes> {
        self.mc.as_ref()
    }

    fn new_mc(
        &self,
        surface: &GpuSurfaceParticles,
        res: u32,
        cap: u32,
    ) -> Result<MarchingCubes, GpuError> {
        MarchingCubes::new(
            &self.device,
            surface.atoms_layout(),
            surface.params_buffer(),
            &self.params,
            &self.image,
            (self.width, self.height),
            res,
            cap,
        )
    }

    fn encode_and_submit(
        &mut self,
        surface: &GpuSurfaceParticles,
        method: Method,
        flags: RenderFlags,
    ) -> Result<(), GpuError> {
        let mut enc = self.device.create_command_encoder(&Default::default());
        // The live particle count is the GPU's (the fate pass may have changed it).
        let n_at = std::mem::offset_of!(RenderParams, n) as u64;
        enc.copy_buffer_to_buffer(&surface.count, 0, &self.params, n_at, 4);
        self.timer.begin();
        let atoms = &surface.atoms.bind;
        let t = &mut self.timer;
        match (method, self.backend) {
            (Method::Points, SplatBackend::Tiled) => {
                self.tiled.as_ref().map(|s| s.encode(&mut enc, t))
            }
            (Method::Points, SplatBackend::Atomic) => {
                self.atomic.as_ref().map(|s| s.encode(&mut enc, t))
            }
            (Method::Points, SplatBackend::Raster) => {
                self.raster.as_ref().map(|s| s.encode(&mut enc, t))
            }
            _ => Some(()),
        }
        .ok_or(RenderError::NotBuilt("the splat back end"))?;
        match (method, &self.mc) {
            (Method::Points, _)
                if self.backend == SplatBackend::Tiled
                    && flags.contains(RenderFlags::FIELD_NORMALS)
                    && !flags.contains(RenderFlags::MASK) =>
            {
                self.field_shade.encode(&mut enc, &mut self.timer, Some(atoms))
            }
            (Method::Points, _) => {}
            (Method::Raytrace, _) => self.ray.encode(&mut enc, &mut self.timer, Some(atoms)),
            (Method::Mc(_), Some(mc)) => mc.encode(&mut enc, &mut self.timer, atoms),
            (Method::Mc(_), None) => return Err(RenderError::NotBuilt("marching cubes").into()),
        }
        self.timer.resolve(&mut enc);
        self.queue.submit([enc.finish()]);
        if self.timer.enabled() && self.read_times {
            self.last_times = self.timer.read(&self.device, &self.queue)?;
        }
        Ok(())
    }
}
