//! The dispersion and rescue pass (`shaders/surface/disperse.wgsl`), over the atom lookup
//! (group 1). CPU twin: `metasurf_core::surface::SurfaceParticles::disperse`.

use super::{AtomsGroup, SurfaceBuffers};
use crate::device::{ComputePass, Entry};
use crate::error::GpuError;

pub fn disperse(
    device: &wgpu::Device,
    b: &SurfaceBuffers,
    atoms: AtomsGroup,
) -> Result<ComputePass, GpuError> {
    let entries = [
        Entry::uniform("P", b.params),
        Entry::read("pos", b.pos),
        Entry::read("normal", b.normal),
        Entry::read("distance", b.distance),
        Entry::read("force_sigma", b.force_sigma),
        Entry::read_write("timer", b.timer),
        Entry::read_write("target_pos", b.target),
        Entry::read_write("d_rep", b.d_rep),
        Entry::read_write("vel", b.vel),
        Entry::read_write("stats", b.stats),
    ];
    ComputePass::new(device, "disperse", &entries, Some(atoms), b.n)
}
