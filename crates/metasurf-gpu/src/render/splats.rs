//! The splat renderers (§7.6): what the three back ends share. They run the same passes:
//! - [`super::splats_tiled::TiledSplats`] (the default, compute): splats binned to 16×16 screen tiles, each tile
//!   blended in workgroup memory (`splat_tiled.wgsl`);
//! - [`super::splats_atomic::AtomicSplats`] (compute, naive): one thread per splat with global atomics per pixel:
//!   `splat_atomic.wgsl` (clear, front-most depth, visibility test and alpha/normal
//!   accumulation), `splat_shade.wgsl` (one thread per pixel: normalise, perturb by
//!   curvature, shade);
//! - [`super::splats_raster::RasterSplats`] (hardware raster, the chapter's way): `splat_raster.wgsl` and
//!   `splat_raster_shade.wgsl`.
//!
//! The two compute back ends sum in 16.16 fixed point with integer atomics, so their images are
//! identical and do not depend on thread order.

/// What every splat back end draws from and into: the render uniform, the particles' positions,
/// normals (w: curvature) and repulsion output (w: σ), the RGBA8 image, the particle count.
#[derive(Debug, Clone, Copy)]
pub struct SplatInputs<'a> {
    pub params: &'a wgpu::Buffer,
    pub pos: &'a wgpu::Buffer,
    pub normal: &'a wgpu::Buffer,
    pub force_sigma: &'a wgpu::Buffer,
    pub image: &'a wgpu::Buffer,
    /// Per pixel, the front-most splat hit's distance along the pixel's ray (+∞: none); the
    /// tiled back end writes it, for the field-normal shading.
    pub depth: &'a wgpu::Buffer,
    pub n: u32,
}
