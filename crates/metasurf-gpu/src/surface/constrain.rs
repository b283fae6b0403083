//! The constrain pass (`shaders/surface/constrain.wgsl`): Eq. 2 with D_env and damped D_rep, the
//! normal, the curvature scalar and the distance to the surface, over the atom lookup (group 1),
//! threads in the particle grid's cell order. CPU twin: `metasurf_core::surface::constrain`.

use super::{AtomsGroup, SurfaceBuffers};
use crate::device::{ComputePass, Entry};
use crate::error::GpuError;

pub fn constrain(
    device: &wgpu::Device,
    b: &SurfaceBuffers,
    atoms: AtomsGroup,
) -> Result<ComputePass, GpuError> {
    let entries = [
        Entry::uniform("P", b.params),
        Entry::read("pos", b.pos),
        Entry::read("force_sigma", b.force_sigma),
        Entry::read_write("d_rep", b.d_rep),
        Entry::read_write("vel", b.vel),
        Entry::read_write("normal", b.normal),
        Entry::read_write("distance", b.distance),
        Entry::read("order", &b.grid.sorted),
    ];
    ComputePass::new(device, "constrain", &entries, Some(atoms), b.n)
}
