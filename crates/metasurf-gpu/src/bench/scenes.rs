//! The synthetic scene every benchmark runs over: a ball of atoms on a lattice with the field
//! settings of a file input, and surface particles on its iso sphere.

use glam::DVec3;
use metasurf_core::atoms::{AtomIndex, AtomStructure, Atoms};
use metasurf_core::field::{Field, FieldParams};
use metasurf_core::surface::SurfaceParams;

/// Atoms on a lattice filling a ball, with the field settings of a file input.
pub fn ball(m: u32) -> (Atoms, FieldParams) {
    let d = 1.0 / (m as f64).cbrt(); // lattice spacing; the ball radius follows from m
    let r = (3.0 * m as f64 / (4.0 * std::f64::consts::PI)).cbrt() * d;
    let k = (r / d).ceil() as i64 + 1;
    let mut pos = Vec::new();
    for z in -k..=k {
        for y in -k..=k {
            for x in -k..=k {
                let p = DVec3::new(x as f64, y as f64, z as f64) * d;
                if p.length() <= r {
                    pos.push(p);
                }
            }
        }
    }
    let vel = pos.iter().map(|p| DVec3::new(-p.y, p.x, 0.0) * 0.5).collect();
    (Atoms { pos, vel }, FieldParams { h_a: 2.0 * d, s_a: d * d * d, iso: 0.5 })
}

/// N particles on the iso sphere of [`ball`], and the surface parameters that cover it.
pub fn sphere_particles(atoms: &Atoms, field: &FieldParams, n: u32) -> (Vec<DVec3>, SurfaceParams) {
    let index = AtomIndex::build(atoms, field.h_a, AtomStructure::TraditionalHash);
    let f = Field::new(*field, &index);
    let rmax = atoms.pos.iter().map(|p| p.length()).fold(0.0, f64::max) + field.h_a;
    let dir = DVec3::new(0.3, 0.5, 0.8).normalize();
    let (mut lo, mut hi) = (0.0, rmax);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if f.constraint(dir * mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let r = 0.5 * (lo + hi);
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let pos = (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let s = (1.0 - z * z).sqrt();
            let t = golden * i as f64;
            DVec3::new(s * t.cos(), s * t.sin(), z) * r
        })
        .collect();
    let spacing = (4.0 * std::f64::consts::PI * r * r / n as f64).sqrt();
    (pos, SurfaceParams::new(n as usize, spacing))
}
