//! The repulsion pass (Eq. 5–6) over the exact particle grid (`shaders/surface/repulsion.wgsl`):
//! σ and the repulsion force per particle. CPU twin: `metasurf_core::surface::repulsion`.

use super::SurfaceBuffers;
use crate::device::{ComputePass, Entry};
use crate::error::GpuError;

/// Reads the particle grid (`pinfo`, `cell_start`, `sorted_pos`), writes `force_sigma`.
pub fn repulsion(device: &wgpu::Device, b: &SurfaceBuffers) -> Result<ComputePass, GpuError> {
    let entries = [
        Entry::uniform("P", b.params),
        Entry::read("pinfo", &b.grid.info),
        Entry::read("cell_start", &b.grid.cells),
        Entry::read("sorted_pos", &b.grid.sorted_pos),
        Entry::read_write("force_sigma", b.force_sigma),
    ];
    ComputePass::new(device, "repulsion", &entries, None, b.n)
}
