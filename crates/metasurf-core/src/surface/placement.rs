//! The chapter's initial placement of the surface particles (§7.4, end).

use crate::atoms::Atoms;
use glam::DVec3;

/// Initial placement (§7.4, end): an equal number of particles on a sphere of radius `radius` around
/// every atom, in polar coordinates with the height z and the angle θ both varying linearly over
/// the particles of one atom (θ by the golden angle, which spreads them evenly). Where n is not a
/// multiple of m, atom j gets ⌊(j+1)n/m⌋ − ⌊jn/m⌋ particles, so the extra ones (or, for n < m,
/// the only ones) are spread evenly over the atom list rather than given to its first atoms.
pub fn initial_placement(atoms: &Atoms, count: usize, radius: f64) -> Vec<DVec3> {
    let m = atoms.len();
    if m == 0 {
        return vec![DVec3::ZERO; count];
    }
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let mut out = Vec::with_capacity(count);
    for j in 0..m {
        let k = ((j + 1) * count) / m - (j * count) / m;
        for i in 0..k {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / k as f64;
            let r = (1.0 - z * z).sqrt();
            let theta = golden * i as f64;
            out.push(atoms.pos[j] + DVec3::new(r * theta.cos(), r * theta.sin(), z) * radius);
        }
    }
    out
}
