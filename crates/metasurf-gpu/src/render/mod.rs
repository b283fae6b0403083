//! Pictures of the surface: the chapter's splats (§7.6) by one of three back ends, marching cubes
//! of the field, and a ray-traced ground truth of the exact field, all with the same camera,
//! environment and shading, so their difference is the method's error. FLIP (nv-flip), PSNR and
//! coverage-mask holes compare images.
//!
//! How it works: [`Renderer::render`] fills one RenderParams uniform (camera matrices and pixel
//! rays, image size, splat radius, visibility offset, glass, adaptive size), builds the method's
//! passes on first use, records them and reads back an RGBA8 image. Points: `passes/splats.rs`
//! ([`SplatBackend`]). Marching cubes: `passes/mc.rs`. Ray tracing: `passes/raytrace.rs`. The
//! last two walk the GPU atom grid, which is why the renderer needs the Grid atom structure.
//! When a frame reports that the tile lists (tiled splats) or the triangle buffer (marching
//! cubes) were too small, they are rebuilt 25 % larger than needed and the frame is drawn again;
//! the count is read back every frame for this.

use crate::atoms::AtomStructure;
use crate::context::GpuContext;
use crate::error::GpuError;
use crate::gpu_data::RenderParams;
use crate::passes::mc::{initial_triangle_capacity, MarchingCubes};
use crate::passes::raytrace::RayTrace;
use crate::passes::splats::{
    initial_list_capacity, ComputeSplats, RasterSplats, SplatInputs, TiledSplats,
};
use crate::system::GpuSurface;
use crate::timing::PassTimer;
use crate::util::{read_buffer, storage, uniform, write};
use glam::{DMat4, DVec3, Mat4};
use serde::Serialize;
use std::path::Path;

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

/// A pinhole camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Camera {
    pub eye: DVec3,
    pub target: DVec3,
    pub fov_y_deg: f64,
}

impl Camera {
    /// Looks at the centre of a box from above and in front, far enough to see all of it.
    pub fn framing(lo: DVec3, hi: DVec3) -> Self {
        let centre = 0.5 * (lo + hi);
        let radius = 0.5 * (hi - lo).length().max(1e-3);
        let fov_y_deg: f64 = 35.0;
        let dist = 1.15 * radius / (0.5 * fov_y_deg.to_radians()).sin();
        let dir = DVec3::new(0.45, 0.55, 1.0).normalize();
        Self { eye: centre + dir * dist, target: centre, fov_y_deg }
    }

    /// The unnormalised view ray through the centre of pixel (0, 0) of a `width`×`height` image,
    /// and its change per pixel in x and y (the ray is affine in the pixel position).
    pub fn rays(&self, width: u32, height: u32) -> [DVec3; 3] {
        let inv = self.view_proj(width as f64 / height as f64).inverse();
        let ray = |x: f64, y: f64| {
            let ndc = (2.0 * (x + 0.5) / width as f64 - 1.0, 1.0 - 2.0 * (y + 0.5) / height as f64);
            let a = inv * glam::DVec4::new(ndc.0, ndc.1, 0.0, 1.0);
            let b = inv * glam::DVec4::new(ndc.0, ndc.1, 1.0, 1.0);
            b.truncate() / b.w - a.truncate() / a.w
        };
        let r00 = ray(0.0, 0.0);
        [r00, ray(1.0, 0.0) - r00, ray(0.0, 1.0) - r00]
    }

    fn view_proj(&self, aspect: f64) -> DMat4 {
        let near = 0.01 * (self.eye - self.target).length();
        let far = 100.0 * (self.eye - self.target).length();
        let view = DMat4::look_at_rh(self.eye, self.target, DVec3::Y);
        DMat4::perspective_rh(self.fov_y_deg.to_radians(), aspect, near, far) * view
    }

    fn matrices(&self, aspect: f64) -> (Mat4, Mat4, f64) {
        let vp = self.view_proj(aspect);
        (vp.as_mat4(), vp.inverse().as_mat4(), (0.5 * self.fov_y_deg.to_radians()).tan())
    }
}

/// An RGBA8 image, rows top to bottom.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
}

impl Image {
    pub fn save_png(&self, path: &Path) -> Result<(), image::ImageError> {
        image::save_buffer(path, &self.rgba, self.width, self.height, image::ColorType::Rgba8)
    }

    pub fn load_png(path: &Path) -> Result<Self, image::ImageError> {
        let img = image::open(path)?.to_rgba8();
        Ok(Self { width: img.width(), height: img.height(), rgba: img.into_raw() })
    }

    /// Images of one height placed left to right.
    pub fn side_by_side(images: &[&Image]) -> Result<Image, GpuError> {
        let height = images.first().map_or(0, |i| i.height);
        if images.iter().any(|i| i.height != height) {
            return Err(GpuError::Invalid("side_by_side needs images of one height".into()));
        }
        let width: u32 = images.iter().map(|i| i.width).sum();
        let mut rgba = Vec::with_capacity((width * height * 4) as usize);
        for y in 0..height as usize {
            for img in images {
                let row = img.width as usize * 4;
                rgba.extend_from_slice(&img.rgba[y * row..(y + 1) * row]);
            }
        }
        Ok(Image { width, height, rgba })
    }

    /// Images of one width placed top to bottom.
    pub fn stacked(images: &[&Image]) -> Result<Image, GpuError> {
        let width = images.first().map_or(0, |i| i.width);
        if images.iter().any(|i| i.width != width) {
            return Err(GpuError::Invalid("stacked needs images of one width".into()));
        }
        let height = images.iter().map(|i| i.height).sum();
        let rgba = images.iter().flat_map(|i| i.rgba.iter().copied()).collect();
        Ok(Image { width, height, rgba })
    }

    fn rgb(&self) -> Vec<u8> {
        self.rgba.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect()
    }
}

/// The FLIP error map of `test` against `reference`, at the default viewing distance (67 pixels
/// per degree). The sizes must agree.
fn flip_error(reference: &Image, test: &Image) -> Result<nv_flip::FlipImageFloat, GpuError> {
    if (reference.width, reference.height) != (test.width, test.height) {
        return Err(GpuError::Invalid(format!(
            "FLIP needs images of one size, got {}x{} and {}x{}",
            reference.width, reference.height, test.width, test.height
        )));
    }
    let a = nv_flip::FlipImageRgb8::with_data(reference.width, reference.height, &reference.rgb());
    let b = nv_flip::FlipImageRgb8::with_data(test.width, test.height, &test.rgb());
    Ok(nv_flip::flip(a, b, nv_flip::DEFAULT_PIXELS_PER_DEGREE))
}

/// Mean FLIP error of `test` against `reference` (0 = identical, 1 = maximal).
pub fn flip_mean(reference: &Image, test: &Image) -> Result<f32, GpuError> {
    Ok(nv_flip::FlipPool::from_image(&flip_error(reference, test)?).mean())
}

/// The FLIP error map of `test` against `reference` as a colour image (magma).
pub fn flip_map(reference: &Image, test: &Image) -> Result<Image, GpuError> {
    let rgb = flip_error(reference, test)?.apply_color_lut(&nv_flip::magma_lut()).to_vec();
    let rgba = rgb.chunks_exact(3).flat_map(|p| [p[0], p[1], p[2], 255]).collect();
    Ok(Image { width: reference.width, height: reference.height, rgba })
}

/// Flag of [`Renderer::render`]: the coverage mask (white where the method found the surface,
/// black elsewhere) instead of the picture.
pub const MASK: u32 = 4;

/// Holes in image space: the fraction of the pixels where `truth_mask` (the ray tracer's
/// coverage, [`MASK`]) shows the surface and `mask` does not.
pub fn hole_fraction(truth_mask: &Image, mask: &Image) -> Result<f64, GpuError> {
    if (truth_mask.width, truth_mask.height) != (mask.width, mask.height) {
        return Err(GpuError::Invalid("hole_fraction needs masks of one size".into()));
    }
    let covered = |i: &Image, k: usize| i.rgba[4 * k] > 127;
    let pixels = (mask.width * mask.height) as usize;
    let surface = (0..pixels).filter(|&k| covered(truth_mask, k)).count();
    let holes = (0..pixels).filter(|&k| covered(truth_mask, k) && !covered(mask, k)).count();
    Ok(holes as f64 / surface.max(1) as f64)
}

/// PSNR in dB over the RGB channels (infinite for identical images).
pub fn psnr(reference: &Image, test: &Image) -> f64 {
    let (a, b) = (reference.rgb(), test.rgb());
    let mse = a.iter().zip(&b).map(|(x, y)| (*x as f64 - *y as f64).powi(2)).sum::<f64>()
        / a.len().max(1) as f64;
    if mse == 0.0 {
        f64::INFINITY
    } else {
        10.0 * (255.0f64 * 255.0 / mse).log10()
    }
}

/// The render passes for one image size over one [`GpuSurface`].
#[derive(Debug)]
pub struct Renderer {
    pub width: u32,
    pub height: u32,
    params: wgpu::Buffer,
    image: wgpu::Buffer,
    /// The splat back end Method::Points uses.
    pub backend: SplatBackend,
    tiled: Option<TiledSplats>,
    atomic: Option<ComputeSplats>,
    raster: Option<RasterSplats>,
    float32_blend: bool,
    ray: RayTrace,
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
}

impl Renderer {
    pub fn new(
        ctx: &GpuContext,
        surface: &GpuSurface,
        width: u32,
        height: u32,
    ) -> Result<Self, GpuError> {
        if surface.options.atoms != AtomStructure::Grid {
            return Err(GpuError::Invalid(
                "rendering needs the GPU atom grid (--atoms grid): the ray tracer marches it"
                    .into(),
            ));
        }
        if width == 0 || height == 0 || width > 8192 || height > 8192 {
            return Err(GpuError::Invalid(format!("image size {width}x{height} is not 1..8192")));
        }
        let limit = ctx.device.limits().max_storage_buffer_binding_size;
        if 20 * width as u64 * height as u64 > limit {
            return Err(GpuError::Invalid(format!(
                "a {width}x{height} image needs {} bytes of accumulation; {} allows {limit}",
                20 * width as u64 * height as u64,
                ctx.info.name
            )));
        }
        let d = &ctx.device;
        let params = uniform(d, "metasurf.render.params", &RenderParams::default());
        let pixels = width * height;
        let image = storage(d, "metasurf.render.image", pixels as u64 * 4);
        let ray = RayTrace::new(
            d,
            surface.atoms_layout(),
            surface.params_buffer(),
            &params,
            &image,
            pixels,
        )?;
        let timer = PassTimer::new(d, &ctx.queue, ctx.timestamps, 16);
        Ok(Self {
            width,
            height,
            params,
            image,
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
        })
    }

    /// Renders the surface's current particles (points, by `self.backend`) or its current atom
    /// grid (marching cubes, ray tracing). `flags`: RenderParams.flags (0 for a picture, [`MASK`]
    /// for the coverage mask; tests set the others).
    pub fn render(
        &mut self,
        surface: &GpuSurface,
        camera: &Camera,
        method: Method,
        flags: u32,
    ) -> Result<Image, GpuError> {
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
            flags,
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
            adaptive: [self.adaptive_size as f32, surface.params.even_sigma() as f32, 0.0, 0.0],
            ray00: v4(rays[0]),
            ray_dx: v4(rays[1]),
            ray_dy: v4(rays[2]),
        };
        write(&self.queue, &self.params, &[p]);
        if let Method::Mc(res) = method {
            self.prepare_mc(surface, res)?;
        }
        if method == Method::Points {
            self.prepare_splats(surface, None)?;
        }
        self.encode_and_submit(surface, method)?;
        if let (Method::Points, SplatBackend::Tiled, Some(t)) = (method, self.backend, &self.tiled)
        {
            let entries = t.entries(&self.device, &self.queue)?;
            if entries > t.cap {
                // The tile lists were too small: grow them with a margin and draw again.
                self.tiled = None;
                self.prepare_splats(surface, Some(entries.saturating_add(entries / 4)))?;
                self.encode_and_submit(surface, method)?;
            }
        }
        if let (Method::Mc(res), Some(mc)) = (method, &self.mc) {
            self.last_triangles = mc.triangles(&self.device, &self.queue)?;
            if self.last_triangles > mc.cap_tris {
                // The triangle buffer was too small: grow it with a margin and draw again.
                let cap = self.last_triangles.saturating_add(self.last_triangles / 4);
                self.mc = None;
                self.mc = Some(self.new_mc(surface, res, cap)?);
                self.encode_and_submit(surface, method)?;
            }
        }
        let px: Vec<u32> = read_buffer(
            &self.device,
            &self.queue,
            &self.image,
            (self.width * self.height) as usize,
            "image",
        )?;
        Ok(Image {
            width: self.width,
            height: self.height,
            rgba: bytemuck::cast_slice(&px).to_vec(),
        })
    }

    /// Builds the current splat back end unless it is built (render does this itself); `cap`:
    /// the tiled back end's list capacity.
    pub fn prepare_splats(&mut self, s: &GpuSurface, cap: Option<u32>) -> Result<(), GpuError> {
        let (d, size, pixels) = (&self.device, (self.width, self.height), self.width * self.height);
        let input = SplatInputs {
            params: &self.params,
            pos: &s.pos,
            normal: &s.normal,
            rep: &s.rep,
            image: &self.image,
            n: s.n,
        };
        match self.backend {
            SplatBackend::Tiled if self.tiled.is_none() => {
                let cap = cap.unwrap_or_else(|| initial_list_capacity(s.n));
                self.tiled = Some(TiledSplats::new(d, input, size, cap)?);
            }
            SplatBackend::Atomic if self.atomic.is_none() => {
                self.atomic = Some(ComputeSplats::new(d, input, pixels)?);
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
    pub fn prepare_mc(&mut self, surface: &GpuSurface, res: u32) -> Result<(), GpuError> {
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

    fn new_mc(&self, surface: &GpuSurface, res: u32, cap: u32) -> Result<MarchingCubes, GpuError> {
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

    fn encode_and_submit(&mut self, surface: &GpuSurface, method: Method) -> Result<(), GpuError> {
        let mut enc = self.device.create_command_encoder(&Default::default());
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
        .ok_or_else(|| GpuError::Invalid("splat back end not built".into()))?;
        match (method, &self.mc) {
            (Method::Points, _) => {}
            (Method::Raytrace, _) => self.ray.encode(&mut enc, &mut self.timer, atoms),
            (Method::Mc(_), Some(mc)) => mc.encode(&mut enc, &mut self.timer, atoms),
            (Method::Mc(_), None) => {
                return Err(GpuError::Invalid("marching cubes not built".into()))
            }
        }
        self.timer.resolve(&mut enc);
        self.queue.submit([enc.finish()]);
        if self.timer.enabled() {
            self.last_times = self.timer.read(&self.device, &self.queue)?;
        }
        Ok(())
    }
}
