//! Quality metrics of a set of surface particles against the true isosurface.
//!
//! How it works, per metric:
//! - *adherence*: `|F − iso| / |∇F|` (a first-order distance to the surface) in units of h_a,
//!   RMS and max over the particles on the surface, i.e. within the off-surface distance. The
//!   others are counted apart, so the metric is finite even where a particle sits at ∇F = 0.
//! - *holes*: the fraction of reference points, drawn uniformly by area on the true isosurface
//!   ([`reference_samples`]), that have no particle within the splat radius, split by cause
//!   ([`hole_causes`]: bare, lagging, thin); and the same within the mean nearest-neighbour
//!   distance, which a splat radius larger than the real spacing cannot flatter.
//! - *uniformity*: the coefficient of variation (std / mean) of nearest-neighbour distances,
//!   over the particles that have a neighbour within [`ISOLATED_FACTOR`] × the median
//!   nearest-neighbour distance. The others are counted apart (`isolated`): a particle alone on
//!   a droplet too small for two at the sampling's spacing is the right sampling of it, and its
//!   "nearest neighbour" is on another piece, so its distance measures the gap between pieces,
//!   not the sampling (on the dam break, 1–4 such particles out of 20–34k doubled the CV's
//!   variance). The mean nearest-neighbour distance is over the same particles.
//! - *off-surface*: particles that are non-finite, at ∇F = 0, or farther than the rescue distance
//!   from the surface, i.e. lost to the visualisation; split into those trapped inside the fluid
//!   (F > iso) and those left outside (F ≤ iso, or not finite).

use crate::atoms::Atoms;
use crate::field::Field;
use crate::grid::PointGrid;
use crate::quality::isosurface::reference_samples;
use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

/// Distance from the surface, in units of h_a, beyond which the metrics count a particle as off
/// the surface (the default rescue distance; fixed here so that tuning the rescue does not change
/// what the metrics measure).
pub const OFF_SURFACE_DISTANCE: f64 = 0.5;

/// A particle whose nearest neighbour is farther than this × the median nearest-neighbour
/// distance is *isolated* (see the module docs): left out of the uniformity CV and counted.
pub const ISOLATED_FACTOR: f64 = 2.0;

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

impl MetricSettings {
    /// The settings of a scene's metrics after `steps` steps (the seed changes per step).
    pub fn for_scene(scene: &crate::scene::Scene, steps: u64) -> Self {
        Self {
            splat_radius: scene.surface.splat_radius(),
            mesh_cell: 0.25,
            reference_points: 20_000,
            off_surface_distance: OFF_SURFACE_DISTANCE,
            seed: scene.seed ^ (steps as u32).wrapping_mul(2_654_435_761),
        }
    }
}

/// The metrics of one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Metrics {
    pub count: usize,
    /// Over the particles on the surface (see the module docs), in units of h_a.
    pub adherence_rms: f64,
    pub adherence_max: f64,
    /// Holes at the splat radius.
    pub hole_fraction: f64,
    /// The holes at the splat radius by cause (see [`hole_causes`]): no particle near, particles
    /// near but off the surface, particles near on the surface but too sparse.
    pub holes_bare: f64,
    pub holes_lagging: f64,
    pub holes_thin: f64,
    /// Of the holes at the splat radius, those on the walls of cavities closed inside the fluid
    /// (see [`enclosed`]): surface no camera outside the fluid sees, counted in the hole
    /// fraction all the same (a fraction of all reference points, like the causes).
    pub holes_enclosed: f64,
    /// Holes at the mean nearest-neighbour distance.
    pub hole_fraction_nn: f64,
    /// Over the particles that are not isolated.
    pub uniformity_cv: f64,
    /// Mean nearest-neighbour distance of the particles that are not isolated, world units.
    pub nn_mean: f64,
    /// Particles with no neighbour within [`ISOLATED_FACTOR`] × the median nearest-neighbour
    /// distance (alone on a piece of surface), left out of the two above.
    pub isolated: usize,
    pub off_surface: usize,
    /// Off-surface particles inside the fluid (F > iso) and outside it.
    pub off_inside: usize,
    pub off_outside: usize,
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

/// RMS and max of the adherences (units of h_a) that are within `off_surface_distance`: the
/// particles on the surface.
pub fn on_surface_rms_max(adherence: &[f64], off_surface_distance: f64) -> (f64, f64) {
    let on: Vec<f64> = adherence.iter().copied().filter(|&a| a <= off_surface_distance).collect();
    rms_max(&on)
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

/// A particle nearer than this (units of h_a, first-order distance) to the surface is on it for
/// the split of the holes by cause.
pub const LAG_DISTANCE: f64 = 0.05;

/// Why a reference point is a hole ([`hole_cause`]); None where it is covered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HoleCause {
    Bare,
    Lagging,
    Thin,
}

/// The cause of each reference point's hole at the splat radius `r` (None: covered), as
/// [`hole_causes`] counts them.
pub fn hole_cause(refs: &[DVec3], pos: &[DVec3], adh: &[f64], r: f64) -> Vec<Option<HoleCause>> {
    let grid = PointGrid::build(pos, r);
    refs.par_iter()
        .map(|&x| {
            let mut best: Option<(usize, f64)> = None;
            grid.for_each_within(x, 3.0 * r, |j, _, d2| {
                if best.is_none_or(|(_, b)| d2 < b) {
                    best = Some((j, d2));
                }
            });
            match best {
                Some((_, d2)) if d2 < r * r => None,
                None => Some(HoleCause::Bare),
                Some((j, _)) if !(adh[j] <= LAG_DISTANCE) => Some(HoleCause::Lagging),
                Some(_) => Some(HoleCause::Thin),
            }
        })
        .collect()
}

/// The holes at the splat radius `r` split by cause, as fractions of all reference points (they
/// sum to the hole fraction): *bare*, no particle within 3 r (new surface that none has reached,
/// e.g. a split-off drop); *lagging*, the nearest particle is within 3 r but farther than
/// [`LAG_DISTANCE`] from the surface (the particles there have not kept up); *thin*, the nearest
/// is on the surface (the sampling is too sparse there). `adh[i]`: particle i's adherence.
pub fn hole_causes(refs: &[DVec3], pos: &[DVec3], adh: &[f64], r: f64) -> [f64; 3] {
    cause_fractions(&hole_cause(refs, pos, adh, r))
}

/// The fractions of bare, lagging and thin among `causes` (of all of them).
fn cause_fractions(causes: &[Option<HoleCause>]) -> [f64; 3] {
    if causes.is_empty() {
        return [0.0; 3];
    }
    let share = |c: HoleCause| {
        causes.iter().filter(|&&x| x == Some(c)).count() as f64 / causes.len() as f64
    };
    [share(HoleCause::Bare), share(HoleCause::Lagging), share(HoleCause::Thin)]
}

/// Whether the surface point `x` is on the wall of a cavity closed inside the fluid: from it
/// along its outward normal (−∇F) the field rises above iso again within `reach` (marched from
/// h_a in steps of h_a / 4). An air pocket's wall, or the inner side of a fluid shell; a point
/// of the outer surface looks out into the open. A point under an overhang, facing other fluid
/// across a gap, counts too (one ray, not every direction). Points with no gradient count as
/// open.
pub fn enclosed(field: &Field, x: DVec3, reach: f64) -> bool {
    let (h_a, iso) = (field.params.h_a, field.params.iso);
    let (_, g) = field.value_grad(x);
    let Some(n) = (-g).try_normalize() else { return false };
    let mut t = h_a;
    while t <= reach {
        if field.value_grad(x + n * t).0 > iso {
            return true;
        }
        t += 0.25 * h_a;
    }
    false
}

/// The fraction, of `total` reference points, of the holes `bare` that are [`enclosed`],
/// marching at most the diagonal of the atoms' bounds.
pub fn enclosed_holes(field: &Field, atoms: &Atoms, bare: &[DVec3], total: usize) -> f64 {
    let Some((lo, hi)) = atoms.bounds() else { return 0.0 };
    if total == 0 {
        return 0.0;
    }
    let reach = (hi - lo).length();
    let n = bare.par_iter().filter(|&&x| enclosed(field, x, reach)).count();
    n as f64 / total as f64
}

/// Fraction of `refs` with no particle within `radius`.
pub fn hole_fraction(refs: &[DVec3], pos: &[DVec3], radius: f64) -> f64 {
    if refs.is_empty() {
        return 0.0;
    }
    uncovered(refs, pos, radius).len() as f64 / refs.len() as f64
}

/// Coefficient of variation of nearest-neighbour distances (see [`nearest_neighbour_stats`]).
pub fn uniformity_cv(pos: &[DVec3], cell: f64) -> f64 {
    nearest_neighbour_stats(pos, cell).cv
}

/// Nearest-neighbour statistics of a set of points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeighbourStats {
    /// Mean distance, over the points that are not isolated.
    pub mean: f64,
    /// Its coefficient of variation, over the same points.
    pub cv: f64,
    /// Points whose nearest neighbour is farther than [`ISOLATED_FACTOR`] × the median distance.
    pub isolated: usize,
}

/// Nearest-neighbour statistics (all zero for fewer than two points).
pub fn nearest_neighbour_stats(pos: &[DVec3], cell: f64) -> NeighbourStats {
    let none = NeighbourStats { mean: 0.0, cv: 0.0, isolated: 0 };
    if pos.len() < 2 {
        return none;
    }
    let grid = PointGrid::build(pos, cell);
    let all: Vec<f64> = (0..pos.len())
        .into_par_iter()
        .filter_map(|i| grid.nearest(pos[i], Some(i)).map(|(_, d)| d))
        .collect();
    let mut sorted = all.clone();
    sorted.sort_by(f64::total_cmp);
    let limit = ISOLATED_FACTOR * sorted[sorted.len() / 2];
    let d: Vec<f64> = all.into_iter().filter(|&x| x <= limit).collect();
    let isolated = pos.len() - d.len();
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    let var = d.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / d.len() as f64;
    if mean > 0.0 {
        NeighbourStats { mean, cv: var.sqrt() / mean, isolated }
    } else {
        NeighbourStats { isolated, ..none }
    }
}

/// All metrics of one frame.
pub fn measure(field: &Field, atoms: &Atoms, pos: &[DVec3], s: &MetricSettings) -> Metrics {
    let h_a = field.params.h_a;
    let adh = adherence(field, pos);
    let (adherence_rms, adherence_max) = on_surface_rms_max(&adh, s.off_surface_distance);
    let refs = reference_samples(field, atoms, s.mesh_cell * h_a, s.reference_points, s.seed);
    let finite: Vec<DVec3> = pos.iter().copied().filter(|p| p.is_finite()).collect();
    let finite_adh: Vec<f64> =
        pos.iter().zip(&adh).filter(|(p, _)| p.is_finite()).map(|(_, a)| *a).collect();
    let causes = hole_cause(&refs.points, &finite, &finite_adh, s.splat_radius);
    let [holes_bare, holes_lagging, holes_thin] = cause_fractions(&causes);
    let bare: Vec<DVec3> =
        refs.points.iter().zip(&causes).filter(|(_, c)| c.is_some()).map(|(x, _)| *x).collect();
    let nn = nearest_neighbour_stats(&finite, s.splat_radius);
    let (nn_mean, uniformity_cv) = (nn.mean, nn.cv);
    let off: Vec<usize> = (0..pos.len()).filter(|&i| !(adh[i] <= s.off_surface_distance)).collect();
    let inside = |i: usize| pos[i].is_finite() && field.value_grad(pos[i]).0 > field.params.iso;
    let off_inside = off.iter().filter(|&&i| inside(i)).count();
    Metrics {
        count: pos.len(),
        adherence_rms,
        adherence_max,
        hole_fraction: holes_bare + holes_lagging + holes_thin,
        holes_bare,
        holes_lagging,
        holes_thin,
        holes_enclosed: enclosed_holes(field, atoms, &bare, refs.points.len()),
        hole_fraction_nn: if nn_mean > 0.0 {
            hole_fraction(&refs.points, &finite, nn_mean)
        } else {
            f64::from(u8::from(!refs.points.is_empty())) // fewer than two particles
        },
        uniformity_cv,
        nn_mean,
        isolated: nn.isolated,
        off_surface: off.len(),
        off_inside,
        off_outside: off.len() - off_inside,
        area: refs.area,
        reference_points: refs.points.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::atoms::{AtomIndex, AtomStructure};
    use crate::field::FieldParams;

    /// A shell of fluid (atoms on a lattice between radii 0.5 and 0.8): the points of its inner
    /// surface are enclosed, those of its outer surface open; with particles on the outer
    /// surface alone, the holes are the inner surface's, and all of them enclosed.
    #[test]
    fn the_holes_on_a_closed_cavity_are_counted_as_enclosed() {
        let fp = FieldParams { h_a: 0.1, s_a: 0.05f64.powi(3), iso: 0.5 };
        let mut pos = Vec::new();
        for i in -18..=18 {
            for j in -18..=18 {
                for k in -18..=18 {
                    let p = DVec3::new(i as f64, j as f64, k as f64) * 0.05;
                    if (0.5..=0.8).contains(&p.length()) {
                        pos.push(p);
                    }
                }
            }
        }
        let atoms = Atoms { vel: vec![DVec3::ZERO; pos.len()], pos };
        let index = AtomIndex::build(&atoms, fp.h_a, AtomStructure::Grid);
        let field = Field::new(fp, &index);
        let refs = reference_samples(&field, &atoms, 0.025, 4000, 5).points;
        let reach = 3.0;
        let (inner, outer): (Vec<DVec3>, Vec<DVec3>) = refs.iter().partition(|x| x.length() < 0.65);
        assert!(inner.len() > 200 && outer.len() > 200, "{} / {}", inner.len(), outer.len());
        assert!(inner.iter().all(|&x| enclosed(&field, x, reach)), "an inner point looks out");
        assert!(outer.iter().all(|&x| !enclosed(&field, x, reach)), "an outer point is enclosed");
        // Particles on the outer surface only: every hole is on the inner, enclosed surface.
        let bare = uncovered(&refs, &outer, 0.05);
        let h = enclosed_holes(&field, &atoms, &bare, refs.len());
        let want = inner.len() as f64 / refs.len() as f64;
        assert!((h - want).abs() < 1e-12, "enclosed holes {h} against the inner share {want}");
        let none = uncovered(&refs, &refs, 0.05);
        assert_eq!(enclosed_holes(&field, &atoms, &none, refs.len()), 0.0);
        // The same through the metrics: every hole enclosed, and as many as there are.
        let settings = MetricSettings {
            splat_radius: 0.05,
            mesh_cell: 0.25,
            reference_points: 4000,
            off_surface_distance: 0.5,
            seed: 5,
        };
        let m = measure(&field, &atoms, &outer, &settings);
        assert!(m.hole_fraction > 0.2, "{m:?}");
        assert!((m.holes_enclosed - m.hole_fraction).abs() < 1e-12, "{m:?}");
    }

    /// One atom: a particle at its centre (∇F = 0, F > iso: trapped inside), one far away
    /// (∇F = 0, F = 0: left outside) and a ring on the sphere F = iso. Adherence is that of the
    /// ring alone, finite; the two others are off the surface, one on each side.
    #[test]
    fn particles_where_the_gradient_vanishes_count_as_off_surface_not_as_infinite_adherence() {
        let fp = FieldParams { h_a: 1.0, s_a: 1.0, iso: 0.5 };
        let atoms = Atoms { pos: vec![DVec3::ZERO], vel: vec![DVec3::ZERO] };
        let index = AtomIndex::build(&atoms, fp.h_a, AtomStructure::BruteForce);
        let field = Field::new(fp, &index);
        let r = fp.single_atom_radius().expect("one atom reaches iso");
        let mut pos: Vec<DVec3> = (0..64)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 64.0;
                DVec3::new(a.cos(), a.sin(), 0.0) * r
            })
            .collect();
        pos.push(DVec3::ZERO);
        pos.push(DVec3::splat(10.0));
        let s = MetricSettings {
            splat_radius: 0.2,
            mesh_cell: 0.25,
            reference_points: 500,
            off_surface_distance: 0.5,
            seed: 3,
        };
        let m = measure(&field, &atoms, &pos, &s);
        assert!(m.adherence_rms.is_finite() && m.adherence_max < 1e-9, "{m:?}");
        assert_eq!((m.off_surface, m.off_inside, m.off_outside), (2, 1, 1), "{m:?}");
        // The ring's neighbours are a chord 2r sin(π/64) apart; the centre's nearest is r away
        // and the far particle's about 17, both past twice the median (the chord): they are
        // isolated, and the mean and its CV are the ring's alone. The mean is below the splat
        // radius, so its holes are more (the ring covers a band around the equator only).
        let chord = 2.0 * r * (std::f64::consts::PI / 64.0).sin();
        assert_eq!(m.isolated, 2, "{m:?}");
        assert!((m.nn_mean - chord).abs() < 1e-9 * chord, "nn mean {} vs {chord}", m.nn_mean);
        assert!(m.uniformity_cv < 1e-6, "{m:?}");
        assert!(m.hole_fraction > 0.5, "{m:?}");
        assert!(m.hole_fraction_nn >= m.hole_fraction && m.hole_fraction_nn < 1.0, "{m:?}");
        assert!(m.area > 0.0);
    }
}
