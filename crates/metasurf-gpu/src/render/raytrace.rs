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
    ComputePass::new(
        device,
        "raytrace",
        &entries,
        Some((atoms_layout, AtomStructure::Grid)),
        pixels,
    )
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
    ComputePass::new(
        device,
        "field_shade",
        &entries,
        Some((atoms_layout, AtomStructure::Grid)),
        pixels,
    )
}
