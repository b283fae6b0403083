//! The fate pass (not in the chapter): particles are born and die so that the count follows the
//! surface's area, Witkin and Heckbert's fission and death (SIGGRAPH 1994, as
//! `benardp/Wickbert`'s `ParticleFate` does them on the CPU) plus seeds for surface that has no
//! particle near. Mirrored on the GPU by `metasurf_gpu::surface::fate`
//! (`shaders/surface/fate.wgsl`), in the same three stages:
//!
//! The pass runs at the end of each scene step, over the atoms at the particles' new time. It
//! reuses what the step measured (σ and the force of the last repulsion pass) and builds a
//! neighbour grid over the particles' current positions (the step's own grid saw those of its
//! last substep's start: where the fluid is fast, up to a step bound away); the field is
//! evaluated once per particle (its distance to the surface now), and for children and probes.
//!
//! 1. *flags*, per particle i, from σ of the last repulsion pass against the even sampling's
//!    σ_e ([`super::SurfaceParams::even_sigma`]), with r = σ_i / σ_e and one uniform u per
//!    (particle, step):
//!    - it dies if it is *trapped*: not finite, or off the surface of the atoms at the new time
//!      ([`fate_distance`]: farther than [`FATE_OFF_SURFACE`] h_a by |C| / |∇F|, or
//!      infinitely far where F is a plateau at the iso level, |∇F| <
//!      [`super::FATE_MIN_GRADIENT`] iso / h_a, and then by its Newton projection onto the
//!      surface too, or where that does not converge), e.g. inside the fluid, on a piece that
//!      vanished or is about to. Measured here, not taken from the step's last constrain pass: that one
//!      saw the atoms of the last substep's start, and where a drop merges into the pool within
//!      that substep, the particles between them are suddenly inside (up to 0.49 h_a in a
//!      frame of the drop sequence, which held its adherence RMS at 0.011 h_a);
//!    - it dies if it is *redundant*: r > [`FATE_DIE_ABOVE`] and u < [`FATE_RATE`] Δt (r − that),
//!      unless it is *spared* ([`spared`]): where its death would leave its site with no other
//!      particle within [`FATE_SEED_RADIUS`] spacings that is not dying in this pass, it stays;
//!    - it *splits* where the sampling is thin: on the surface (within the rescue distance), r < [`FATE_SPLIT_BELOW`] and
//!      u < rate Δt (that − r); the child lands [`FATE_CHILD_DISTANCE`] spacings away along the tangential part of
//!      the particle's repulsion force (away from its neighbours, into the gap), projected onto
//!      F = iso (no child where a surviving particle other than the parent is within
//!      [`FATE_CHILD_CLEARANCE`] spacings of that start, which is then not projected
//!      ([`child_of`]), nor where the projection fails, nor where such a particle is within
//!      the clearance of the projected point: the gap was smaller
//!      than it looked; nor where the child of a lower parent index that is placed is that
//!      near: neighbours split into the same gap, see [`apart`]. Without these tests a step's fresh children sat in close pairs, and they
//!      held the dam break's NN CV at up to 0.19; with them 0.154).
//! 2. *seeds*, per atom a, one atom in [`FATE_PROBE_EVERY`] in turn: a probe half an h_a from
//!    the atom in a random direction (fresh each step), projected onto F = iso, is kept if it
//!    converged within h_a of the atom and no surviving particle is within [`FATE_SEED_RADIUS`]
//!    spacings of it, nor a child placed in this pass ([`seed_covered`]; a particle that dies in
//!    this pass covers nothing: counted, it hid the holes its death opened). Two tests at the
//!    start point, with δ = |C| / |∇F| there, skip the projection: δ > h_a (the surface is out
//!    of reach: atoms deep inside cost one field evaluation), or a surviving particle within
//!    that radius − 2δ (the surface point about δ away is surely covered); a third, at the
//!    projection's first Newton step from it ([`first_estimate`]), skips it where a surviving
//!    particle is within [`FATE_PROBE_ESTIMATE`] of the seed radius of that estimate. Of the
//!    kept probes in one cell of side [`FATE_SEED_CELL`] spacings ([`seed_cell`], hashed into a
//!    table of a power of two ≥ the atom count), the one of the highest atom index seeds a
//!    particle. So a piece
//!    that split off without particles gets some within a few steps, and fission fills it in.
//! 3. *compaction* in place, by filling the holes from the tail: with D deaths the survivors
//!    take the first n − D slots; the survivors at or past n − D move, in index order, into
//!    the dead slots below it, in index order (exclusive prefix sums over the death flags rank
//!    both). Every other particle keeps its index, so the pass moves data in proportion to the
//!    deaths, not to the count. Then the children (by parent index) and the seeds (by atom
//!    index) are appended; those that land at or past the capacity are dropped.
//!
//! Decisions are pure functions of (seed, index, step) and of the state, so the GPU makes the
//! same ones and stores the particles in the same order.

use super::constrain::surface_distance_from;
use super::disperse::project;
use super::{
    StepConstants, SurfaceParticles, FATE_CHILD_CLEARANCE, FATE_CHILD_DISTANCE, FATE_CHILD_ROUNDS,
    FATE_DIE_ABOVE, FATE_OFF_SURFACE, FATE_PROBE_ESTIMATE, FATE_PROBE_EVERY, FATE_RATE,
    FATE_SEED_CELL, FATE_SEED_RADIUS, FATE_SPLIT_BELOW,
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
    /// Children not placed for want of room ([`FATE_CHILD_CLEARANCE`]).
    pub crowded: usize,
    /// Particles found dense that stayed: their death would have opened a hole ([`spared`]).
    pub spared: usize,
    /// Particles after the pass.
    pub count: usize,
}

/// One particle's fate: stays, dies, or stays and is a split candidate whose child starts at the
/// position given (unprojected: [`child_of`]).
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
    let d = fate_distance(field, k, x);
    if !(d <= FATE_OFF_SURFACE * k.h_a) {
        return Fate::DieTrapped;
    }
    let r = p.sigma[i] / sigma_even;
    let u = uniform(p.seed ^ stream::FATE, i as u32, p.step_index);
    let rate = FATE_RATE * dt;
    if r > FATE_DIE_ABOVE && u < rate * (r - FATE_DIE_ABOVE) {
        return Fate::DieDense;
    }
    if d <= k.rescue_distance && r < FATE_SPLIT_BELOW && u < rate * (FATE_SPLIT_BELOW - r) {
        return Fate::Split(x + split_direction(p, i) * (FATE_CHILD_DISTANCE * p.params.spacing));
    }
    Fate::Stay
}

/// What became of a split candidate's child ([`child_of`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Child {
    /// A surviving particle but its parent is within the clearance of its start: not projected.
    Crowded,
    /// Its projection did not converge.
    Failed,
    /// Projected onto F = iso here (its room is tested again there).
    At(DVec3),
}

/// The child of a split candidate from its start `s` (where [`particle_fate`] put it), where
/// `room` says no surviving particle but its parent is within the clearance of a point. A
/// child crowded at its start is not projected: most children of a settled sampling are, and
/// their projections were the pass's costliest stage.
pub fn child_of(field: &Field, k: &StepConstants, s: DVec3, room: impl Fn(DVec3) -> bool) -> Child {
    if !room(s) {
        return Child::Crowded;
    }
    match project(field, k, s) {
        (c, true) if c.is_finite() => Child::At(c),
        _ => Child::Failed,
    }
}

/// The distance from `x` to the surface of `field` ([`surface_distance_from`], as the
/// constrain pass measures it).
pub fn surface_distance(field: &Field, k: &StepConstants, x: DVec3) -> f64 {
    let (f, g) = field.value_grad(x);
    surface_distance_from(f - k.iso, g.length(), k)
}

/// The distance by which the fate pass judges a particle at `x` trapped: [`surface_distance`];
/// where that is past [`FATE_OFF_SURFACE`] h_a (or infinite), the length of the particle's
/// Newton projection onto F = iso instead, if the projection converges (infinite where `x` is
/// not finite). The first-order |C| / |∇F| overstates the distance where |∇F| is small: on the
/// crest of a thinning sheet (`double-dam-break` at full size, 0.5–0.8 s) the bare reference
/// points had a median |∇F| h_a / iso of 0.29–0.46 against 2.2 over the surface, and 7–11 % of
/// the particles near them died as trapped in a pass, against 0.2–0.7 % over the surface
/// (`examples/hole_map.rs`, lavapipe, 2026-12-24).
pub fn fate_distance(field: &Field, k: &StepConstants, x: DVec3) -> f64 {
    if !x.is_finite() {
        return f64::INFINITY;
    }
    let d = surface_distance(field, k, x);
    if d <= FATE_OFF_SURFACE * k.h_a {
        return d;
    }
    match project(field, k, x) {
        (y, true) if y.is_finite() => (y - x).length(),
        _ => d,
    }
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

/// Whether atom `a` probes in fate pass `fate_index` (one in [`FATE_PROBE_EVERY`], in turn).
#[allow(clippy::modulo_one)] // FATE_PROBE_EVERY may be 1: every atom probes
pub fn probes(a: usize, fate_index: u32) -> bool {
    (a as u32).wrapping_add(fate_index) % FATE_PROBE_EVERY == 0
}

/// The probe of atom `a` (stage 2): the projected point if it converged within h_a of the atom
/// and no `living` particle of `grid` is within [`FATE_SEED_RADIUS`] spacings of it, nor the
/// child placed this pass of one of them (`children`, by particle index; see [`seed_covered`]).
#[allow(clippy::too_many_arguments)]
pub fn probe(
    field: &Field,
    k: &StepConstants,
    grid: &PointGrid,
    living: &[bool],
    children: &[Option<DVec3>],
    spacing: f64,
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
    let radius = FATE_SEED_RADIUS * spacing;
    // Out of reach, or surely covered: a particle within r − 2δ of the start is within r of
    // the surface point about δ away.
    if !(delta <= k.h_a)
        || (2.0 * delta < radius && any_within(grid, living, usize::MAX, x0, radius - 2.0 * delta))
    {
        return None;
    }
    if any_within(
        grid,
        living,
        usize::MAX,
        first_estimate(field, k, x0, f, g),
        FATE_PROBE_ESTIMATE * radius,
    ) {
        return None;
    }
    let (x, ok) = project(field, k, x0);
    let reach = (FATE_SEED_RADIUS + CHILD_REACH) * spacing;
    let uncovered = !seed_covered(grid, living, children, x, radius, reach);
    (ok && x.is_finite() && (x - atom).length() <= k.h_a && uncovered).then_some(x)
}

/// The first Newton step of the projection from `x` (where F = `f`, ∇F = `g`,
/// [`Field::newton_step`]): the probe's first estimate of its surface point
/// ([`FATE_PROBE_ESTIMATE`]).
pub fn first_estimate(field: &Field, k: &StepConstants, x: DVec3, f: f64, g: DVec3) -> DVec3 {
    x + field.newton_step(f, g, k.project_max_step)
}

/// Which of the children `spots` (parent index, position; in parent order) to place so that no
/// two are within `r`: the first in parent order wins, as a greedy pass in that order would
/// choose, computed in [`FATE_CHILD_ROUNDS`] synchronous rounds (as the GPU does them): an
/// undecided child is placed once every nearer-than-`r` child of a lower parent is dropped, and
/// dropped once one of them is placed; those still undecided after the rounds are dropped.
pub fn apart(spots: &[(usize, DVec3)], r: f64) -> Vec<bool> {
    #[derive(Clone, Copy, PartialEq)]
    enum S {
        Undecided,
        Placed,
        Dropped,
    }
    if spots.is_empty() {
        return Vec::new();
    }
    let pts: Vec<DVec3> = spots.iter().map(|s| s.1).collect();
    let grid = PointGrid::build(&pts, r);
    let lower: Vec<Vec<usize>> = (0..pts.len())
        .map(|a| {
            let mut v = Vec::new();
            grid.for_each_within(pts[a], r, |b, _, _| {
                if b < a {
                    v.push(b)
                }
            });
            v
        })
        .collect();
    let mut state = vec![S::Undecided; pts.len()];
    for _ in 0..FATE_CHILD_ROUNDS {
        let prev = state.clone();
        for a in 0..pts.len() {
            if prev[a] != S::Undecided {
                continue;
            }
            if lower[a].iter().any(|&b| prev[b] == S::Placed) {
                state[a] = S::Dropped;
            } else if lower[a].iter().all(|&b| prev[b] == S::Dropped) {
                state[a] = S::Placed;
            }
        }
    }
    state.into_iter().map(|s| s == S::Placed).collect()
}

/// How far from its parent a child may land (spacings), as the seeds' test looks for it: the
/// child is placed [`FATE_CHILD_DISTANCE`] spacings away in the tangent plane, then projected
/// onto F = iso.
pub const CHILD_REACH: f64 = 1.5;

/// Whether a seed at `x` would be covered: a `living` particle of `grid` (one that does not
/// die in this pass) is within `r` of it, or the child placed this pass of one within `reach`
/// (`r` + [`CHILD_REACH`] spacings; `children`, by particle index). Without the children, a
/// seed and a child took the same gap: with seeds at one spacing the GPU test of appearing
/// particles (tests/sequences.rs) had an NN CV of 0.153.
pub fn seed_covered(
    grid: &PointGrid,
    living: &[bool],
    children: &[Option<DVec3>],
    x: DVec3,
    r: f64,
    reach: f64,
) -> bool {
    let mut any = false;
    grid.for_each_within(x, reach, |j, _, d2| {
        any |= (living[j] && d2 < r * r)
            || children[j].is_some_and(|c| (c - x).length_squared() < r * r);
    });
    any
}

/// Whether a particle of `grid` other than `skip` and marked in `among` is within `r` of `x`
/// (WGSL `any_within`, whose modes say which particles count).
fn any_within(grid: &PointGrid, among: &[bool], skip: usize, x: DVec3, r: f64) -> bool {
    let mut any = false;
    grid.for_each_within(x, r, |j, _, _| any |= j != skip && among[j]);
    any
}

/// Whether particle `i`, found dense, is spared (stage 1): its death would leave its site with
/// no particle of `grid` (over the current positions) within [`FATE_SEED_RADIUS`] spacings
/// but it and those not `kept` (found dying in this pass: dense, spared or not, or trapped). σ counts
/// neighbours out to h_p, so a particle can be dense where its nearest ones are far. Before
/// the spares (and while the seeds' test still counted the particles dying in the pass as
/// cover), 45 of the 53 holes left after a fate pass of the r = 0.01 dam break were next to such
/// a death (CPU, 0.22–0.29 s); its mean holes over 0.1–0.32 s went 0.152 → 0.008 % (the seeds'
/// test alone: 0.111 %). Also testing a ring of six points at half a spacing around the site
/// gave 0.005 %, but an NN CV of 0.154 on the r = 0.02 dam break (0.141 without it).
pub fn spared(grid: &PointGrid, kept: &[bool], pos: DVec3, i: usize, spacing: f64) -> bool {
    !any_within(grid, kept, i, pos, FATE_SEED_RADIUS * spacing)
}

/// The slot of the probe table (of `len`, a power of two) for the cell of side `cell` holding
/// `x`: the PCG hash of the cell's integer coordinates (wrapped to 32 bits), as in WGSL.
pub fn probe_slot(x: DVec3, cell: f64, len: usize) -> usize {
    let c = (x / cell).floor();
    let (i, j, l) = (c.x as i32 as u32, c.y as i32 as u32, c.z as i32 as u32);
    (pcg_hash(i ^ pcg_hash(j ^ pcg_hash(l))) as usize) & (len - 1)
}

/// The side of the probe table's cells ([`FATE_SEED_CELL`] spacings; world units).
pub fn seed_cell(spacing: f64) -> f64 {
    FATE_SEED_CELL * spacing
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
        let mut fates: Vec<Fate> = (0..n)
            .into_par_iter()
            .map(|i| particle_fate(this, field, k, sigma_even, i, dt))
            .collect();
        let grid = PointGrid::build(&self.pos, k.h_p);
        let dead = |f: &Fate| matches!(f, Fate::DieDense | Fate::DieTrapped);
        // Deaths that would open a hole are spared, each against the deaths as first found.
        let kept: Vec<bool> = fates.iter().map(|f| !dead(f)).collect();
        let spacing = self.params.spacing;
        let spare: Vec<bool> = (0..n)
            .into_par_iter()
            .map(|i| fates[i] == Fate::DieDense && spared(&grid, &kept, this.pos[i], i, spacing))
            .collect();
        let mut stats = FateStats::default();
        for (f, _) in fates.iter_mut().zip(&spare).filter(|(_, &s)| s) {
            *f = Fate::Stay;
            stats.spared += 1;
        }
        let living: Vec<bool> = fates.iter().map(|f| !dead(f)).collect();
        // Children with room (no surviving particle but the parent within the clearance) take
        // their parent's normal, curvature and σ (read before the compaction).
        let clearance = FATE_CHILD_CLEARANCE * spacing;
        let room = |i: usize, c: DVec3| !any_within(&grid, &living, i, c, clearance);
        let candidates: Vec<(usize, DVec3)> = (fates.iter().enumerate())
            .filter_map(|(i, f)| match f {
                Fate::Split(s) => Some((i, *s)),
                _ => None,
            })
            .collect();
        let tried: Vec<(usize, Child)> = candidates
            .par_iter()
            .map(|&(i, s)| (i, child_of(field, k, s, |x| room(i, x))))
            .collect();
        let split: Vec<(usize, DVec3)> = (tried.iter())
            .filter_map(|&(i, c)| match c {
                Child::At(c) => Some((i, c)),
                _ => None,
            })
            .collect();
        let spots: Vec<(usize, DVec3)> =
            split.iter().copied().filter(|&(i, c)| room(i, c)).collect();
        let keep = apart(&spots, clearance);
        let children: Vec<(usize, DVec3, DVec3, f64, f64)> = (spots.iter().zip(&keep))
            .filter(|(_, &k)| k)
            .map(|(&(i, c), _)| (i, c, self.normal[i], self.curvature[i], self.sigma[i]))
            .collect();
        // Seeds: kept probes, one per hashed cell, with no particle nor placed child within the
        // seed radius.
        let mut placed = vec![None; n];
        for &(i, c, ..) in &children {
            placed[i] = Some(c);
        }
        let (seed, step, turn) = (self.seed, self.step_index, self.fate_index);
        let probes: Vec<Option<DVec3>> = (0..atoms.len())
            .into_par_iter()
            .map(|a| {
                probes(a, turn).then(|| {
                    probe(field, k, &grid, &living, &placed, spacing, atoms.pos[a], seed, a, step)
                })?
            })
            .collect();
        let (len, cell) = (probe_table_len(atoms.len()), seed_cell(spacing));
        let mut table = vec![0u32; len];
        for (a, x) in probes.iter().enumerate() {
            if let Some(x) = x {
                let s = probe_slot(*x, cell, len);
                table[s] = table[s].max(a as u32 + 1);
            }
        }
        let seeds: Vec<(usize, DVec3)> = probes
            .iter()
            .enumerate()
            .filter_map(|(a, x)| {
                x.filter(|x| table[probe_slot(*x, cell, len)] == a as u32 + 1).map(|x| (a, x))
            })
            .collect();
        // Compaction in place: the survivors past n − D fill the dead slots below it.
        stats.crowded = tried.iter().filter(|(_, c)| *c == Child::Crowded).count() + split.len()
            - children.len();
        for f in &fates {
            match f {
                Fate::DieDense => stats.died_dense += 1,
                Fate::DieTrapped => stats.died_trapped += 1,
                _ => {}
            }
        }
        let survivors = n - stats.died_dense - stats.died_trapped;
        let holes = (0..survivors).filter(|&i| dead(&fates[i]));
        let movers = (survivors..n).filter(|&i| !dead(&fates[i]));
        for (hole, from) in holes.zip(movers) {
            self.copy_within(from, hole);
        }
        self.truncate(survivors);
        let interval = self.params.dispersion_interval;
        for (i, c, nrm, curv, sigma) in children {
            if self.len() < capacity {
                let timer = interval * uniform(seed ^ stream::BIRTH_TIMER, i as u32, step);
                self.push_new(c, nrm, curv, sigma, timer);
                stats.split += 1;
            } else {
                stats.dropped += 1;
            }
        }
        for (a, x) in seeds {
            if self.len() < capacity {
                // Atom counters follow the particle counters in the timer stream.
                let timer = interval * uniform(seed ^ stream::BIRTH_TIMER, (n + a) as u32, step);
                self.push_new(x, DVec3::ZERO, 0.0, 0.0, timer);
                stats.seeded += 1;
            } else {
                stats.dropped += 1;
            }
        }
        self.fate_index = self.fate_index.wrapping_add(1);
        stats.count = self.len();
        stats
    }

    /// Copies every per-particle field of particle `from` to slot `to`.
    fn copy_within(&mut self, from: usize, to: usize) {
        self.pos[to] = self.pos[from];
        self.vel[to] = self.vel[from];
        self.d_rep[to] = self.d_rep[from];
        self.sigma[to] = self.sigma[from];
        self.force[to] = self.force[from];
        self.normal[to] = self.normal[from];
        self.curvature[to] = self.curvature[from];
        self.distance[to] = self.distance[from];
        self.timer[to] = self.timer[from];
        self.moved[to] = self.moved[from];
    }

    /// Keeps the first `n` particles.
    fn truncate(&mut self, n: usize) {
        self.pos.truncate(n);
        self.vel.truncate(n);
        self.d_rep.truncate(n);
        self.sigma.truncate(n);
        self.force.truncate(n);
        self.normal.truncate(n);
        self.curvature.truncate(n);
        self.distance.truncate(n);
        self.timer.truncate(n);
        self.moved.truncate(n);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// A flat hexagonal lattice of neighbour distance `a` (spacings) in the plane z = 0, the
    /// particle at the origin first.
    fn lattice(a: f64) -> Vec<DVec3> {
        let mut pts = vec![DVec3::ZERO];
        for j in -6i32..=6 {
            for i in -6i32..=6 {
                let x =
                    DVec3::new(a * (i as f64 + 0.5 * j as f64), a * 0.75f64.sqrt() * j as f64, 0.0);
                if x.length() > 1e-9 {
                    pts.push(x);
                }
            }
        }
        pts
    }

    /// Against the geometry: in an even sampling (neighbours at (2/√3)^½ ≈ 1.075 spacings) a
    /// death leaves its site farther than the seed radius (one spacing) from every other
    /// particle, so it is spared; in one 1.3 times as dense (0.943) not, unless its six
    /// neighbours die too (the next are 0.943·√3 away); a second particle near it covers it.
    #[test]
    fn a_dense_death_is_spared_where_it_would_open_a_hole() {
        let even = lattice((2.0 / 3f64.sqrt()).sqrt());
        let all = vec![true; even.len()];
        assert!(spared(&PointGrid::build(&even, 2.0), &all, even[0], 0, 1.0));
        let dense = lattice((2.0 / 3f64.sqrt() / 1.3).sqrt());
        let grid = PointGrid::build(&dense, 2.0);
        let mut kept = vec![true; dense.len()];
        assert!(!spared(&grid, &kept, dense[0], 0, 1.0));
        let near = |j: usize| j > 0 && dense[j].length() < 1.0;
        let first = (0..dense.len()).find(|&j| near(j)).expect("the lattice has neighbours");
        kept[first] = false;
        assert!(!spared(&grid, &kept, dense[0], 0, 1.0), "one neighbour of six dies");
        for (j, k) in kept.iter_mut().enumerate() {
            *k = !near(j);
        }
        assert_eq!(kept.iter().filter(|&&k| !k).count(), 6);
        assert!(spared(&grid, &kept, dense[0], 0, 1.0), "all six neighbours die");
        let mut pair = even.clone();
        pair.push(DVec3::new(0.2, 0.0, 0.0));
        let all = vec![true; pair.len()];
        assert!(!spared(&PointGrid::build(&pair, 2.0), &all, pair[0], 0, 1.0));
        // Two particles alone, just inside and just outside the seed radius.
        for (d, want) in [(0.99, false), (1.01, true)] {
            let two = [DVec3::ZERO, DVec3::new(0.0, d, 0.0)];
            let grid = PointGrid::build(&two, 2.0);
            assert_eq!(spared(&grid, &[true; 2], two[0], 0, 1.0), want, "{d} apart");
        }
    }

    /// Against one atom, whose surface is the sphere of `single_atom_radius`: from points up to
    /// 0.4 h_a off it on either side (all within the atom's reach), the first estimate is the
    /// projection's first clamped step exactly, stays on the point's ray, lands nearer the
    /// sphere than it started, and moves at most the projection's step bound (which clamps
    /// about half of them); a point where ∇F = 0 stays where it is.
    #[test]
    fn the_first_estimate_moves_towards_the_surface_along_the_gradient() {
        use crate::atoms::{AtomIndex, AtomStructure};
        use crate::field::FieldParams;
        let fp = FieldParams { h_a: 1.0, s_a: 1.0, iso: 0.5 };
        let atoms = Atoms { pos: vec![DVec3::ZERO], vel: vec![DVec3::ZERO] };
        let index = AtomIndex::build(&atoms, fp.h_a, AtomStructure::BruteForce);
        let field = Field::new(fp, &index);
        let k = StepConstants::new(&super::super::SurfaceParams::new(100, 0.1), &fp);
        let r = fp.single_atom_radius().expect("one atom reaches iso");
        let mut rng = Rng::new(11);
        let mut clamped = 0;
        for _ in 0..200 {
            let dir = unit_vector(rng.next_f64(), rng.next_f64());
            let off = (rng.next_f64() - 0.5) * 0.8 * fp.h_a;
            let x = dir * (r + off);
            let (f, g) = field.value_grad(x);
            let y = first_estimate(&field, &k, x, f, g);
            assert_eq!(y, field.project(x, k.project_max_step, 0.0, 1).0, "{x}");
            clamped += usize::from((y - x).length() >= k.project_max_step * (1.0 - 1e-12));
            assert!((y - x).length() <= k.project_max_step * (1.0 + 1e-12), "{x} → {y}");
            assert!(y.normalize().dot(dir) > 1.0 - 1e-9, "{x} → {y}: off its ray");
            assert!((y.length() - r).abs() < off.abs().max(1e-12), "{off}: {x} → {y}");
        }
        assert!((20..=180).contains(&clamped), "{clamped} of 200 clamped: the bound is not tested");
        let (f, g) = field.value_grad(DVec3::ZERO);
        assert_eq!(first_estimate(&field, &k, DVec3::ZERO, f, g), DVec3::ZERO);
    }

    /// One atom whose iso level is 0.995 of its peak: its surface is a sphere of about 0.041
    /// h_a, where |∇F| h_a / iso is about 0.25, under `FATE_MIN_GRADIENT`. A particle 0.02 h_a
    /// from the centre (0.021 h_a inside the surface) has an infinite first-order distance but
    /// a projection that converges there: not trapped. At the centre ∇F vanishes and nothing
    /// converges; 0.3 h_a out the first-order distance is finite but past the limit, and so is
    /// the projection's (the surface is 0.26 h_a back): trapped by both.
    #[test]
    fn a_shallow_surface_does_not_trap_the_particles_near_it() {
        use crate::atoms::{AtomIndex, AtomStructure};
        use crate::field::FieldParams;
        use crate::surface::params::CountMode;
        let atoms = Atoms { pos: vec![DVec3::ZERO], vel: vec![DVec3::ZERO] };
        let index = AtomIndex::build(&atoms, 1.0, AtomStructure::BruteForce);
        let unit = FieldParams { h_a: 1.0, s_a: 1.0, iso: 0.5 };
        let peak = Field::new(unit, &index).value_grad(DVec3::ZERO).0;
        let fp = FieldParams { iso: 0.995 * peak, ..unit };
        let field = Field::new(fp, &index);
        let p = super::super::SurfaceParams {
            count_mode: CountMode::Area,
            ..super::super::SurfaceParams::new(100, 0.1)
        };
        let k = StepConstants::new(&p, &fp);
        let r = fp.single_atom_radius().expect("one atom reaches iso");
        assert!((r - 0.0409).abs() < 1e-3, "{r}");
        let limit = FATE_OFF_SURFACE * fp.h_a;
        let near = DVec3::new(0.02, 0.0, 0.0);
        assert_eq!(surface_distance(&field, &k, near), f64::INFINITY);
        let d = fate_distance(&field, &k, near);
        assert!((d - (r - 0.02)).abs() < 1e-3 && d <= limit, "{d}");
        assert_eq!(fate_distance(&field, &k, DVec3::ZERO), f64::INFINITY);
        let far = DVec3::new(0.0, 0.3, 0.0);
        assert!(surface_distance(&field, &k, far) > limit);
        assert!(fate_distance(&field, &k, far) > limit, "{}", fate_distance(&field, &k, far));
        assert_eq!(fate_distance(&field, &k, DVec3::NAN), f64::INFINITY);
    }

    /// Against a greedy pass in parent order: the placed children are a subset of the greedy
    /// choice (the same where no conflict chain outlasts the rounds), and no two are nearer
    /// than the clearance.
    #[test]
    fn apart_places_what_a_greedy_pass_in_parent_order_places() {
        let mut rng = Rng::new(7);
        let r = 0.05;
        for &n in &[10, 200, 2000] {
            let spots: Vec<(usize, DVec3)> = (0..n)
                .map(|k| (3 * k + 1, DVec3::new(rng.next_f64(), rng.next_f64(), 0.0)))
                .collect();
            let keep = apart(&spots, r);
            let mut greedy: Vec<usize> = Vec::new();
            for a in 0..n {
                if greedy.iter().all(|&b| (spots[a].1 - spots[b].1).length() >= r) {
                    greedy.push(a);
                }
            }
            let placed: Vec<usize> = (0..n).filter(|&a| keep[a]).collect();
            assert!(placed.iter().all(|a| greedy.contains(a)), "n = {n}");
            for (x, &a) in placed.iter().enumerate() {
                for &b in &placed[..x] {
                    assert!((spots[a].1 - spots[b].1).length() >= r, "{a} and {b} are too near");
                }
            }
            assert!(
                placed.len() * 10 >= greedy.len() * 9,
                "n = {n}: {} of {}",
                placed.len(),
                greedy.len()
            );
            if n == 10 {
                assert_eq!(placed, greedy);
            }
        }
    }
}
