//! The fate pass (not in the chapter): particles are born and die so that the count follows the
//! surface's area, Witkin and Heckbert's fission and death (SIGGRAPH 1994, as
//! `benardp/Wickbert`'s `ParticleFate` does them on the CPU) plus seeds for surface that has no
//! particle near. Mirrored on the GPU by `metasurf_gpu::surface::fate`
//! (`shaders/surface/fate.wgsl`), in the same three stages:
//!
//! The pass runs at the end of each scene step, over the atoms at the particles' new time.
//!
//! 1. *flags*, per particle i, from σ of the last repulsion pass against the even sampling's
//!    σ_e ([`super::SurfaceParams::even_sigma`]), with r = σ_i / σ_e and one uniform u per
//!    (particle, step):
//!    - it dies if it is *trapped*: off the surface at the end of the step (not finite, farther
//!      than [`FATE_OFF_SURFACE`] h_a by |C| / |∇F|, or where F is a plateau at the iso level,
//!      |∇F| < [`super::FATE_MIN_GRADIENT`] iso / h_a), e.g. inside the fluid, on a piece that
//!      vanished or is about to;
//!    - it dies if it is *redundant*: r > [`FATE_DIE_ABOVE`] and u < [`FATE_RATE`] Δt (r − that);
//!    - it *splits* where the sampling is thin: on the surface, r < [`FATE_SPLIT_BELOW`] and
//!      u < rate Δt (that − r); the child lands one spacing away along the tangential part of
//!      the particle's repulsion force (away from its neighbours, into the gap), projected onto
//!      F = iso (no child where the projection fails).
//! 2. *seeds*, per atom a: a probe half an h_a from the atom in a random direction (fresh each step), projected onto
//!    F = iso, is kept if it converged within h_a of the atom and no particle is within h_p of
//!    it. Two tests at the start point, with δ = |C| / |∇F| there, skip the projection: δ > h_a
//!    (the surface is out of reach: atoms deep inside cost one field evaluation), or a particle
//!    within h_p − 2δ (the surface point about δ away is surely covered). Of the kept probes in one cell of side h_p (hashed into a
//!    table of a power of two ≥ the atom count), the one of the highest atom index seeds a
//!    particle. So a piece that split off without particles gets some in the next step, and
//!    fission fills it in.
//! 3. *compaction*: an exclusive prefix sum over the flags (one per survivor, then one per
//!    child, then one per seeding atom) gives every survivor, child and seed its new index, in
//!    that order, so survivors keep their relative order and come first; children and seeds that
//!    land at or past the capacity are dropped (survivors never exceed the old count).
//!
//! Decisions are pure functions of (seed, index, step) and of the state, so the GPU makes the
//! same ones.

use super::disperse::project;
use super::{
    StepConstants, SurfaceParticles, FATE_DIE_ABOVE, FATE_OFF_SURFACE, FATE_RATE, FATE_SPLIT_BELOW,
};
use crate::atoms::Atoms;
use crate::field::{tangent_frame, Field};
use crate::grid::PointGrid;
use crate::rng::{pcg_hash, uniform, unit_vector};
use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

/// RNG streams of the fate pass (after those of [`super::disperse::stream`]).
pub mod stream {
    pub const FATE: u32 = 5;
    pub const SPLIT_ANGLE: u32 = 6;
    pub const PROBE_U: u32 = 7;
    pub const PROBE_V: u32 = 8;
    pub const BIRTH_TIMER: u32 = 9;
}

/// What one fate pass did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct FateStats {
    /// Children placed by fission.
    pub split: usize,
    /// Particles seeded on surface that had none near.
    pub seeded: usize,
    /// Particles removed where the sampling was dense.
    pub died_dense: usize,
    /// Particles removed because they were off the surface (trapped, or on a vanished piece).
    pub died_trapped: usize,
    /// Children and seeds that did not fit the capacity.
    pub dropped: usize,
    /// Particles after the pass.
    pub count: usize,
}

/// One particle's fate: stays, dies, or stays and gets a child at the position given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fate {
    Stay,
    DieDense,
    DieTrapped,
    Split(DVec3),
}

/// The fate of particle `i` (stage 1 of the module docs).
pub fn particle_fate(
    p: &SurfaceParticles,
    field: &Field,
    k: &StepConstants,
    sigma_even: f64,
    i: usize,
    dt: f64,
) -> Fate {
    let x = p.pos[i];
    if !x.is_finite() {
        return Fate::DieTrapped;
    }
    let (f, g) = field.value_grad(x);
    let g = g.length();
    if !(g >= k.min_gradient.max(f64::MIN_POSITIVE)
        && (f - k.iso).abs() <= FATE_OFF_SURFACE * k.h_a * g)
    {
        return Fate::DieTrapped;
    }
    let r = p.sigma[i] / sigma_even;
    let u = uniform(p.seed ^ stream::FATE, i as u32, p.step_index);
    let rate = FATE_RATE * dt;
    if r > FATE_DIE_ABOVE && u < rate * (r - FATE_DIE_ABOVE) {
        return Fate::DieDense;
    }
    if p.on_surface(i, k) && r < FATE_SPLIT_BELOW && u < rate * (FATE_SPLIT_BELOW - r) {
        let (c, ok) = project(field, k, x + split_direction(p, i) * p.params.spacing);
        if ok && c.is_finite() {
            return Fate::Split(c);
        }
    }
    Fate::Stay
}

/// Where particle i's child goes: along the tangential part of its repulsion force, which points
/// away from its neighbours into the sparsest side; where that vanishes (f32-small against the
/// force's scale), a random tangent direction.
pub fn split_direction(p: &SurfaceParticles, i: usize) -> DVec3 {
    let n = p.normal[i];
    let f = p.force[i];
    let t = f - n * f.dot(n);
    if t.length() > 1e-3 * f.length() && t.length() > 0.0 {
        return t / t.length();
    }
    let (t1, t2) = if n.length_squared() > 0.0 { tangent_frame(n) } else { (DVec3::X, DVec3::Y) };
    let a = std::f64::consts::TAU * uniform(p.seed ^ stream::SPLIT_ANGLE, i as u32, p.step_index);
    t1 * a.cos() + t2 * a.sin()
}

/// The probe of atom `a` (stage 2): the projected point if it converged within h_a of the atom
/// and no particle of `grid` is within h_p of it.
pub fn probe(
    field: &Field,
    k: &StepConstants,
    grid: &PointGrid,
    atom: DVec3,
    seed: u32,
    a: usize,
    step: u32,
) -> Option<DVec3> {
    let dir = unit_vector(
        uniform(seed ^ stream::PROBE_U, a as u32, step),
        uniform(seed ^ stream::PROBE_V, a as u32, step),
    );
    let x0 = atom + dir * (0.5 * k.h_a);
    let (f, g) = field.value_grad(x0);
    let delta = (f - k.iso).abs() / g.length();
    // Out of reach, or surely covered: a particle within h_p − 2δ of the start is within h_p
    // of the surface point about δ away.
    if !(delta <= k.h_a) || (2.0 * delta < k.h_p && covered(grid, x0, k.h_p - 2.0 * delta)) {
        return None;
    }
    let (x, ok) = project(field, k, x0);
    (ok && x.is_finite() && (x - atom).length() <= k.h_a && !covered(grid, x, k.h_p)).then_some(x)
}

/// Whether a particle of `grid` is within `r` of `x`.
fn covered(grid: &PointGrid, x: DVec3, r: f64) -> bool {
    let mut any = false;
    grid.for_each_within(x, r, |_, _, _| any = true);
    any
}

/// The slot of the probe table (of `len`, a power of two) for the cell of side `cell` holding
/// `x`: the PCG hash of the cell's integer coordinates (wrapped to 32 bits), as in WGSL.
pub fn probe_slot(x: DVec3, cell: f64, len: usize) -> usize {
    let c = (x / cell).floor();
    let (i, j, l) = (c.x as i32 as u32, c.y as i32 as u32, c.z as i32 as u32);
    (pcg_hash(i ^ pcg_hash(j ^ pcg_hash(l))) as usize) & (len - 1)
}

/// The probe table's length for `m` atoms.
pub fn probe_table_len(m: usize) -> usize {
    m.max(1).next_power_of_two()
}

impl SurfaceParticles {
    /// The fate pass (see the module docs) over the field of `atoms`, for a scene step of `dt`,
    /// keeping at most `capacity` particles.
    pub fn fate(
        &mut self,
        field: &Field,
        atoms: &Atoms,
        k: &StepConstants,
        dt: f64,
        capacity: usize,
    ) -> FateStats {
        let sigma_even = self.params.even_sigma();
        let n = self.len();
        let this = &*self;
        let fates: Vec<Fate> = (0..n)
            .into_par_iter()
            .map(|i| particle_fate(this, field, k, sigma_even, i, dt))
            .collect();
        // Seeds: kept probes, one per hashed cell, with no particle within h_p.
        let grid = PointGrid::build(&self.pos, k.h_p);
        let (seed, step) = (self.seed, self.step_index);
        let probes: Vec<Option<DVec3>> = (0..atoms.len())
            .into_par_iter()
            .map(|a| probe(field, k, &grid, atoms.pos[a], seed, a, step))
            .collect();
        let len = probe_table_len(atoms.len());
        let mut table = vec![0u32; len];
        for (a, x) in probes.iter().enumerate() {
            if let Some(x) = x {
                let s = probe_slot(*x, k.h_p, len);
                table[s] = table[s].max(a as u32 + 1);
            }
        }
        let seeds: Vec<(usize, DVec3)> = probes
            .iter()
            .enumerate()
            .filter_map(|(a, x)| {
                x.filter(|x| table[probe_slot(*x, k.h_p, len)] == a as u32 + 1).map(|x| (a, x))
            })
            .collect();
        // Compaction, in the order survivors, children (by parent), seeds (by atom).
        let mut stats = FateStats::default();
        let mut next = SurfaceParticles::from_positions(self.params.clone(), Vec::new(), self.seed);
        next.step_index = self.step_index;
        next.last = self.last;
        let interval = self.params.dispersion_interval;
        for (i, f) in fates.iter().enumerate() {
            match f {
                Fate::DieDense => stats.died_dense += 1,
                Fate::DieTrapped => stats.died_trapped += 1,
                Fate::Stay | Fate::Split(_) => next.push_copy(self, i),
            }
        }
        let children = fates.iter().enumerate().filter_map(|(i, f)| match f {
            Fate::Split(c) => Some((i, *c)),
            _ => None,
        });
        for (i, c) in children {
            if next.len() < capacity {
                let timer = interval * uniform(seed ^ stream::BIRTH_TIMER, i as u32, step);
                next.push_new(c, self.normal[i], self.curvature[i], self.sigma[i], timer);
                stats.split += 1;
            } else {
                stats.dropped += 1;
            }
        }
        for (a, x) in seeds {
            if next.len() < capacity {
                // Atom counters follow the particle counters in the timer stream.
                let timer = interval * uniform(seed ^ stream::BIRTH_TIMER, (n + a) as u32, step);
                next.push_new(x, DVec3::ZERO, 0.0, 0.0, timer);
                stats.seeded += 1;
            } else {
                stats.dropped += 1;
            }
        }
        stats.count = next.len();
        *self = next;
        stats
    }

    fn push_copy(&mut self, from: &SurfaceParticles, i: usize) {
        self.pos.push(from.pos[i]);
        self.vel.push(from.vel[i]);
        self.d_rep.push(from.d_rep[i]);
        self.sigma.push(from.sigma[i]);
        self.force.push(from.force[i]);
        self.normal.push(from.normal[i]);
        self.curvature.push(from.curvature[i]);
        self.distance.push(from.distance[i]);
        self.timer.push(from.timer[i]);
        self.moved.push(from.moved[i]);
    }

    /// A new particle on the surface at `x`, at rest, with the normal, curvature and σ given (its
    /// parent's for a child, zero for a seed) until the next constrain and repulsion passes.
    fn push_new(&mut self, x: DVec3, normal: DVec3, curvature: f64, sigma: f64, timer: f64) {
        self.pos.push(x);
        self.vel.push(DVec3::ZERO);
        self.d_rep.push(DVec3::ZERO);
        self.sigma.push(sigma);
        self.force.push(DVec3::ZERO);
        self.normal.push(normal);
        self.curvature.push(curvature);
        self.distance.push(0.0);
        self.timer.push(timer);
        self.moved.push(false);
    }
}
