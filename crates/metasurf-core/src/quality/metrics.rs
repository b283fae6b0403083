//! Quality metrics of a set of surface particles against the true isosurface.
//!
//! How it works, per metric:
//! - *adherence*: `|F − iso| / |∇F|` at every particle (a first-order distance to the surface),
//!   RMS and max, in units of h_a. A particle where ∇F = 0 has infinite adherence.
//! - *holes*: the fraction of reference points, drawn uniformly by area on the true isosurface
//!   ([`reference_samples`]), that have no particle within the splat radius.
//! - *uniformity*: the coefficient of variation (std / mean) of nearest-neighbour distances.
//! - *off-surface*: particles that are non-finite or farther than the rescue distance from the
//!   surface, i.e. lost to the visualisation.

use crate::atoms::Atoms;
use crate::field::Field;
use crate::grid::PointGrid;
use crate::quality::isosurface::reference_samples;
use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

/// How the metrics are computed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MetricSettings {
    pub splat_radius: f64,
    /// Reference-mesh cell, as a fraction of h_a.
    pub mesh_cell: f64,
    pub reference_points: usize,
    /// Distance (units of h_a) beyond which a particle counts as off the surface.
    pub off_surface_distance: f64,
    pub seed: u32,
}

/// The metrics of one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Metrics {
    pub count: usize,
    pub adherence_rms: f64,
    pub adherence_max: f64,
    pub hole_fraction: f64,
    pub uniformity_cv: f64,
    pub off_surface: usize,
    /// Area of the reference mesh.
    pub area: f64,
    pub reference_points: usize,
}

/// Adherence of each particle in units of h_a.
pub fn adherence(field: &Field, pos: &[DVec3]) -> Vec<f64> {
    let h_a = field.params.h_a;
    pos.par_iter()
        .map(|&x| {
            if !x.is_finite() {
                return f64::INFINITY;
            }
            let (f, g) = field.value_grad(x);
            let g = g.length();
            if g > 0.0 {
                (f - field.params.iso).abs() / g / h_a
            } else {
                f64::INFINITY
            }
        })
        .collect()
}

/// RMS and max of a list.
pub fn rms_max(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (0.0, 0.0);
    }
    let rms = (v.iter().map(|a| a * a).sum::<f64>() / v.len() as f64).sqrt();
    (rms, v.iter().copied().fold(0.0, f64::max))
}

/// The reference points with no particle within `radius` (the holes; also what hole filling fills).
pub fn uncovered(refs: &[DVec3], pos: &[DVec3], radius: f64) -> Vec<DVec3> {
    let grid = PointGrid::build(pos, radius);
    refs.par_iter()
        .copied()
        .filter(|&x| {
            let mut covered = false;
            grid.for_each_within(x, radius, |_, _, _| covered = true);
            !covered
        })
        .collect()
}

/// Fraction of `refs` with no particle within `radius`.
pub fn hole_fraction(refs: &[DVec3], pos: &[DVec3], radius: f64) -> f64 {
    if refs.is_empty() {
        return 0.0;
    }
    uncovered(refs, pos, radius).len() as f64 / refs.len() as f64
}

/// Coefficient of variation of nearest-neighbour distances.
pub fn uniformity_cv(pos: &[DVec3], cell: f64) -> f64 {
    if pos.len() < 2 {
        return 0.0;
    }
    let grid = PointGrid::build(pos, cell);
    let d: Vec<f64> = (0..pos.len())
        .into_par_iter()
        .filter_map(|i| grid.nearest(pos[i], Some(i)).map(|(_, d)| d))
        .collect();
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    let var = d.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / d.len() as f64;
    if mean > 0.0 {
        var.sqrt() / mean
    } else {
        0.0
    }
}

/// All metrics of one frame.
pub fn measure(field: &Field, atoms: &Atoms, pos: &[DVec3], s: &MetricSettings) -> Metrics {
    let h_a = field.params.h_a;
    let adh = adherence(field, pos);
    let (adherence_rms, adherence_max) = rms_max(&adh);
    let refs = reference_samples(field, atoms, s.mesh_cell * h_a, s.reference_points, s.seed);
    let finite: Vec<DVec3> = pos.iter().copied().filter(|p| p.is_finite()).collect();
    Metrics {
        count: pos.len(),
        adherence_rms,
        adherence_max,
        hole_fraction: hole_fraction(&refs.points, &finite, s.splat_radius),
        uniformity_cv: uniformity_cv(&finite, s.splat_radius),
        off_surface: adh.iter().filter(|&&a| !(a <= s.off_surface_distance)).count(),
        area: refs.area,
        reference_points: refs.points.len(),
    }
}
