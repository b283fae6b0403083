//! The repulsion pass (Eq. 5–6): particle density σ and repulsion force f_rep at every particle,
//! over an exact uniform-grid neighbour search ([`PointGrid`]). Mirrored on the GPU by
//! `metasurf_gpu::surface::repulsion` (`shaders/surface/repulsion.wgsl`).

use crate::grid::PointGrid;
use crate::kernels::Spiky;
use crate::rng::uniform;
use glam::DVec3;
use rayon::prelude::*;

/// σ (Eq. 5) and f_rep = −∇σ (Eq. 6) at every particle, from an exact neighbour search.
/// Coincident particles (where ∇W is undefined) are pushed apart along a direction hashed from
/// their indices, so they can separate.
pub fn repulsion(pos: &[DVec3], h_p: f64, s_p: f64) -> (Vec<f64>, Vec<DVec3>) {
    let kernel = Spiky::new(h_p);
    let grid = PointGrid::build(pos, h_p);
    pos.par_iter()
        .enumerate()
        .map(|(i, &x)| {
            let mut sigma = 0.0;
            let mut grad = DVec3::ZERO;
            grid.for_each_within(x, h_p, |j, xj, d2| {
                sigma += kernel.value_r(d2.sqrt());
                if j == i {
                    return;
                }
                let r = x - xj;
                if d2 > 1e-18 * h_p * h_p {
                    grad += kernel.gradient(r);
                } else {
                    let (a, b) = (i.min(j) as u32, i.max(j) as u32);
                    let dir = crate::rng::unit_vector(uniform(a, b, 1), uniform(a, b, 2));
                    let dir = if i < j { dir } else { -dir };
                    // Gradient magnitude at r → 0⁺ is 3 · norm · h²; pushes i away along dir.
                    grad -= dir * kernel.gradient(DVec3::X * 1e-9 * h_p).length();
                }
            });
            (s_p * sigma, -s_p * grad)
        })
        .unzip()
}
