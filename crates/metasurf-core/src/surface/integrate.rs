//! The integration pass: the Euler position update of every particle (a particle that dispersion
//! or rescue moved starts from its new position, with the surface's velocity there).
//! Mirrored on the GPU by `metasurf_gpu::surface::integrate` (`shaders/surface/integrate.wgsl`).

use glam::DVec3;
use rayon::prelude::*;

/// The Euler position update `p ← p + ṗ Δt`; a step is at most `max_step` long (same
/// direction).
pub fn integrate(pos: &mut [DVec3], vel: &[DVec3], dt: f64, max_step: f64) {
    pos.par_iter_mut().zip(vel).for_each(|(x, v)| {
        let mut d = *v * dt;
        if !d.is_finite() {
            return;
        }
        let len = d.length();
        if len > max_step {
            d *= max_step / len;
        }
        *x += d;
    });
}
