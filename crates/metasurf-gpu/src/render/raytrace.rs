//! The ground-truth ray tracer of C = F − iso over the GPU atom grid
//! (`shaders/render/raytrace.wgsl`): one thread per pixel; and the field-normal shading of the
//! splats, which evaluates the same field per pixel.

use crate::device::{ComputePass, Entry};
use crate::error::GpuError;
use metasurf_core::atoms::AtomStructure;

pub fn raytrace(
    device: &wgpu::Device,
    atoms_layout: &wgpu::BindGroupLayout,
    sim_params: &wgpu::Buffer,
    params: &wgpu::Buffer,
    image: &wgpu::Buffer,
    pixels: u32,
) -> Result<ComputePass, GpuError> {
    let entries = [
        Entry::uniform("P", sim_params),
        Entry::uniform("R", params),
        Entry::read_write("image", image),
    ];
    field_pixels(device, "raytrace", atoms_layout, &entries, pixels)
}

/// The field-normal shading of the tiled splats (`shaders/render/field_shade.wgsl`): one thread
/// per pixel, over the front hit distances that the tiled back end leaves in `depth`.
pub fn field_shade(
    device: &wgpu::Device,
    atoms_layout: &wgpu::BindGroupLayout,
    sim_params: &wgpu::Buffer,
    params: &wgpu::Buffer,
    image: &wgpu::Buffer,
    depth: &wgpu::Buffer,
    pixels: u32,
) -> Result<ComputePass, GpuError> {
    let entries = [
        Entry::uniform("P", sim_params),
        Entry::uniform("R", params),
        Entry::read_write("image", image),
        Entry::read_write("depth", depth),
    ];
    field_pixels(device, "field_shade", atoms_layout, &entries, pixels)
}

/// A pass of one thread per pixel that reads the field through the GPU atom grid.
fn field_pixels(
    device: &wgpu::Device,
    name: &'static str,
    atoms_layout: &wgpu::BindGroupLayout,
    entries: &[Entry],
    pixels: u32,
) -> Result<ComputePass, GpuError> {
    ComputePass::new(device, name, entries, Some((atoms_layout, AtomStructure::Grid)), pixels)
}
