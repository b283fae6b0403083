//! Comparing pictures: RGBA8 images (PNG in and out, montages), NVIDIA FLIP (nv-flip) error maps
//! and means, PSNR, and image-space holes from coverage masks.
//!
//! How it works: every method renders the same camera and shading, so the difference of its image
//! from the ray-traced one is the method's error. A coverage mask (render flag
//! [`crate::render::RenderFlags::MASK`]) is white where the method found the surface; holes are
//! the pixels where the ray tracer's mask is white and the method's is not.

use crate::error::{GpuError, ImageError};
use std::path::Path;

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
        let height = one_size("side_by_side (one height)", images, |i| i.height)?;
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
        let width = one_size("stacked (one width)", images, |i| i.width)?;
        let height = images.iter().map(|i| i.height).sum();
        let rgba = images.iter().flat_map(|i| i.rgba.iter().copied()).collect();
        Ok(Image { width, height, rgba })
    }

    /// (width, height).
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    fn rgb(&self) -> Vec<u8> {
        self.rgba.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect()
    }
}

/// The `side` (width or height) all `images` share, else an error naming the first that differs.
fn one_size(
    what: &'static str,
    images: &[&Image],
    side: fn(&Image) -> u32,
) -> Result<u32, GpuError> {
    let first = images.first().map_or(0, |i| side(i));
    match images.iter().find(|i| side(i) != first) {
        Some(other) => {
            Err(ImageError::SizeMismatch { what, a: images[0].size(), b: other.size() }.into())
        }
        None => Ok(first),
    }
}

/// Fails unless `a` and `b` have one size (`what` names the comparison).
fn same_size(what: &'static str, a: &Image, b: &Image) -> Result<(), GpuError> {
    if a.size() != b.size() {
        return Err(ImageError::SizeMismatch { what, a: a.size(), b: b.size() }.into());
    }
    Ok(())
}

/// The FLIP error map of `test` against `reference`, at the default viewing distance (67 pixels
/// per degree). The sizes must agree.
fn flip_error(reference: &Image, test: &Image) -> Result<nv_flip::FlipImageFloat, GpuError> {
    same_size("FLIP", reference, test)?;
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
    Ok(flip_map_and_mean(reference, test)?.0)
}

/// [`flip_map`] and [`flip_mean`] from one FLIP evaluation (the viewer's split view does both
/// every frame).
pub fn flip_map_and_mean(reference: &Image, test: &Image) -> Result<(Image, f32), GpuError> {
    let error = flip_error(reference, test)?;
    let mean = nv_flip::FlipPool::from_image(&error).mean();
    let rgb = error.apply_color_lut(&nv_flip::magma_lut()).to_vec();
    let rgba = rgb.chunks_exact(3).flat_map(|p| [p[0], p[1], p[2], 255]).collect();
    Ok((Image { width: reference.width, height: reference.height, rgba }, mean))
}

/// Holes in image space: the fraction of the pixels where `truth_mask` (the ray tracer's
/// coverage, [`crate::render::RenderFlags::MASK`]) shows the surface and `mask` does not.
pub fn hole_fraction(truth_mask: &Image, mask: &Image) -> Result<f64, GpuError> {
    same_size("hole_fraction", truth_mask, mask)?;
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
