//! The integration pass (`shaders/surface/integrate.wgsl`): a dispersed particle jumps to its
//! target, every other moves by ṗ Δt (clamped). CPU twin: `metasurf_core::surface::integrate`.

use super::SurfaceBuffers;
use crate::device::{ComputePass, Entry};
use crate::error::GpuError;

pub fn integrate(device: &wgpu::Device, b: &SurfaceBuffers) -> Result<ComputePass, GpuError> {
    let entries = [
        Entry::uniform("P", b.params),
        Entry::read_write("pos", b.pos),
        Entry::read("vel", b.vel),
        Entry::read("target_pos", b.target),
    ];
    ComputePass::new(device, "integrate", &entries, None, b.n)
}
