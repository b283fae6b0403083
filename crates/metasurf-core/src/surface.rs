//! Surface particles (§7.2.2, §7.3, §7.4): the CPU reference of every step of the chapter's
//! visualisation loop, one function per step, in f64.
//!
//! How it works: one [`SurfaceParticles::step`] runs the passes of Fig. 7-2 in order, and the GPU
//! passes will mirror them by name:
//! 1. [`repulsion`]: particle density σ (Eq. 5) and repulsion force (Eq. 6, spiky kernel), with an
//!    exact uniform-grid neighbour search;
//! 2. [`constrain`]: per particle the field terms, D_rep by Euler integration (Eq. 7),
//!    D = D_env + D_rep (Eq. 3, 8) and the constrained velocity of Eq. 2 with the feedback φ C;
//! 3. [`disperse`]: global dispersion (Eq. 9–12) with staggered per-particle timers, and the rescue
//!    of particles that have left the surface;
//! 4. [`integrate`]: the Euler position update of the particles that did not move in step 3.
//!
//! Where the chapter is silent or its listings disagree with its equations:
//! - Eq. 7 alone never dissipates the repulsion energy, so particles would oscillate forever; we
//!   multiply D_rep by `(1 − damping Δt)` after each Euler step (`damping = 0` gives Eq. 7 exactly).
//! - Listing 7-1's last line, `newvelocity = terms / dot(gradient, gradient) * gradient`, drops
//!   the leading `D_i` of Eq. 2; Eq. 2 is implemented.
//! - Listing 7-3 uses `e1²/h²` for the density and `5 · density` for the force, not the spiky
//!   kernel of Eq. 5–6; Eq. 5–6 are implemented.
//! - Eq. 11 as printed is garbled (`|a − k| < a = a > k/2`); it reads `|Δσ − k| < Δσ ⇔ Δσ > k/2`.
//! - Where |∇F| vanishes Eq. 2 divides by zero: the denominator is `max(|∇F|², ε²)` with
//!   `ε = 1e-3 · iso / h_a`, and a step moves at most `max_step · h_a`, so nothing blows up.
//! - A particle that has left the surface (`|C| / |∇F| > rescue_distance · h_a`, e.g. deep inside
//!   the fluid after the initial placement, or stranded by an atom that flew off) is *rescued*:
//!   projected back by Newton steps from where it is, or, where those fail (∇F ≈ 0 deep inside),
//!   moved like a dispersed particle to the border of a random particle that is on the surface.
//!   This runs with or without dispersion, so no particle is ever lost.

use crate::atoms::Atoms;
use crate::field::{curvature_scalar, tangent_frame, Field, FieldParams};
use crate::grid::PointGrid;
use crate::kernels::Spiky;
use crate::rng::{index, pcg_hash, uniform};
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Parameters of the surface-particle system.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceParams {
    /// Number of surface particles n.
    pub count: usize,
    /// Target particle spacing d (world units): `h_p` and the splat radius derive from it.
    pub spacing: f64,
    /// h_p = `h_p_factor` · d.
    #[serde(default = "defaults::h_p_factor")]
    pub h_p_factor: f64,
    /// Repulsion strength k_rep in 1/s²; s_p = k_rep · h_p⁵, so that forces scale with h_p.
    #[serde(default = "defaults::repulsion")]
    pub repulsion: f64,
    /// Damping of D_rep in 1/s (0 = Eq. 7 exactly).
    #[serde(default = "defaults::damping")]
    pub damping: f64,
    /// Feedback φ of Eq. 2 in 1/s: C decays as exp(−φ t).
    #[serde(default = "defaults::feedback")]
    pub feedback: f64,
    /// Global dispersion (§7.4) on or off.
    #[serde(default = "defaults::yes")]
    pub dispersion: bool,
    /// Each particle compares itself with a random particle every `dispersion_interval` seconds.
    #[serde(default = "defaults::dispersion_interval")]
    pub dispersion_interval: f64,
    /// Multiplies the threshold T of Eq. 12 (the chapter suggests > 1 when many move at once).
    #[serde(default = "defaults::one")]
    pub threshold_scale: f64,
    /// Splat radius = `splat_factor` · d.
    #[serde(default = "defaults::one")]
    pub splat_factor: f64,
    /// Largest displacement per step, in units of h_a.
    #[serde(default = "defaults::max_step")]
    pub max_step: f64,
    /// Distance from the surface (units of h_a) beyond which a particle is rescued.
    #[serde(default = "defaults::rescue_distance")]
    pub rescue_distance: f64,
    /// Hole filling (not in the chapter; 0 = off): every `fill_interval` seconds, points of the
    /// true isosurface with no particle within the splat radius each receive the particle of
    /// highest σ. This gives particles to surface parts that have none, such as newly split-off
    /// droplets, which dispersion cannot reach (the chapter's §7.7 names this weakness).
    #[serde(default)]
    pub fill_interval: f64,
}

mod defaults {
    pub fn h_p_factor() -> f64 {
        2.0
    }
    pub fn repulsion() -> f64 {
        40.0
    }
    pub fn damping() -> f64 {
        20.0
    }
    pub fn feedback() -> f64 {
        40.0
    }
    pub fn yes() -> bool {
        true
    }
    pub fn dispersion_interval() -> f64 {
        0.1
    }
    pub fn one() -> f64 {
        1.0
    }
    pub fn max_step() -> f64 {
        0.25
    }
    pub fn rescue_distance() -> f64 {
        0.5
    }
}

/// Convergence tolerance of the projections of rescue and dispersion, in units of h_a (loose
/// enough for f32 on the GPU, where positions carry about 1e-7 relative error).
pub const PROJECT_TOL: f64 = 1e-4;

/// At most this fraction of the particles moves in one hole-filling pass.
pub const FILL_MAX_FRACTION: f64 = 0.02;

impl SurfaceParams {
    /// `count` particles of spacing `spacing`, every other setting at its default.
    pub fn new(count: usize, spacing: f64) -> Self {
        Self {
            count,
            spacing,
            h_p_factor: defaults::h_p_factor(),
            repulsion: defaults::repulsion(),
            damping: defaults::damping(),
            feedback: defaults::feedback(),
            dispersion: defaults::yes(),
            dispersion_interval: defaults::dispersion_interval(),
            threshold_scale: defaults::one(),
            splat_factor: defaults::one(),
            max_step: defaults::max_step(),
            rescue_distance: defaults::rescue_distance(),
            fill_interval: 0.0,
        }
    }

    pub fn h_p(&self) -> f64 {
        self.h_p_factor * self.spacing
    }

    /// s_p of Eq. 5.
    pub fn s_p(&self) -> f64 {
        self.repulsion * self.h_p().powi(5)
    }

    pub fn splat_radius(&self) -> f64 {
        self.splat_factor * self.spacing
    }

    /// σ (Eq. 5) of a particle in an even sampling: a flat hexagonal lattice with one particle
    /// per spacing² of area (nearest neighbours at spacing·(2/√3)^½), self included. The
    /// renderer's adaptive splat size compares each particle's σ with this.
    pub fn even_sigma(&self) -> f64 {
        let a = self.spacing * (2.0 / 3f64.sqrt()).sqrt();
        let h = self.h_p();
        let kernel = Spiky::new(h);
        let k = (h / a).ceil() as i64 + 2;
        let mut sigma = 0.0;
        for i in -k..=k {
            for j in -k..=k {
                let x = a * (i as f64 + 0.5 * j as f64);
                let y = a * (0.5 * 3f64.sqrt() * j as f64);
                sigma += kernel.value_r((x * x + y * y).sqrt());
            }
        }
        self.s_p() * sigma
    }

    /// T of Eq. 12: ½ s_p W_p(0, h_p), times `threshold_scale`.
    pub fn dispersion_threshold(&self) -> f64 {
        0.5 * self.s_p() * Spiky::new(self.h_p()).value_r(0.0) * self.threshold_scale
    }

    /// The same system with another particle count: the spacing scales by √(n_old / n_new) so the
    /// particles still cover the same area.
    pub fn with_count(&self, count: usize) -> Self {
        let mut p = self.clone();
        p.spacing = self.spacing * (self.count as f64 / count.max(1) as f64).sqrt();
        p.count = count;
        p
    }
}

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

/// Eq. 7 with damping: `D_rep ← (D_rep + f Δt) · max(0, 1 − damping Δt)`.
#[inline]
pub fn integrate_repulsion_velocity(d_rep: DVec3, force: DVec3, dt: f64, damping: f64) -> DVec3 {
    (d_rep + force * dt) * (1.0 - damping * dt).max(0.0)
}

/// The constrained velocity of Eq. 2:
/// `ṗ = D − (F^x·D + F^q·q̇ + φ C) / max(F^x·F^x, ε²) · F^x`.
#[inline]
pub fn constrained_velocity(
    grad: DVec3,
    fq_qdot: f64,
    c: f64,
    d: DVec3,
    phi: f64,
    eps: f64,
) -> DVec3 {
    let g2 = grad.length_squared().max(eps * eps);
    d - grad * ((grad.dot(d) + fq_qdot + phi * c) / g2)
}

/// Per-step counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct StepStats {
    /// Particles moved by dispersion this step.
    pub dispersed: usize,
    /// Off-surface particles moved back to the surface this step.
    pub rescued: usize,
    /// Particles whose post-move projection did not converge (they are still integrated normally).
    pub unprojected: usize,
}

/// The state of all surface particles.
#[derive(Debug, Clone)]
pub struct SurfaceParticles {
    pub params: SurfaceParams,
    pub seed: u32,
    pub pos: Vec<DVec3>,
    /// The constrained velocity ṗ of the last step.
    pub vel: Vec<DVec3>,
    pub d_rep: Vec<DVec3>,
    /// σ at each particle (Eq. 5), from the last repulsion pass.
    pub sigma: Vec<f64>,
    pub force: Vec<DVec3>,
    /// Outward unit normal −∇F/|∇F| (zero where ∇F vanishes).
    pub normal: Vec<DVec3>,
    /// The curvature scalar of §7.6 along a splat-sized tangent.
    pub curvature: Vec<f64>,
    /// |C| / |∇F| (world units; infinite where ∇F = 0) from the last constrain pass.
    pub distance: Vec<f64>,
    /// Seconds until each particle's next dispersion comparison.
    pub timer: Vec<f64>,
    pub moved: Vec<bool>,
    pub step_index: u32,
    pub last: StepStats,
}

/// Output of [`constrain`] for one particle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Constrained {
    pub vel: DVec3,
    pub d_rep: DVec3,
    pub normal: DVec3,
    pub curvature: f64,
    pub distance: f64,
}

/// The constrain pass (Listings 7-1, 7-2, Eq. 2, 3, 7, 8) for one particle.
pub fn constrain(
    field: &Field,
    params: &SurfaceParams,
    x: DVec3,
    d_rep: DVec3,
    force: DVec3,
    dt: f64,
) -> Constrained {
    let s = field.sample(x);
    let iso = field.params.iso;
    let eps = 1e-3 * iso / field.params.h_a;
    let d_rep = integrate_repulsion_velocity(d_rep, force, dt, params.damping);
    let c = s.f - iso;
    let vel = constrained_velocity(s.grad, s.fq_qdot, c, s.d_env + d_rep, params.feedback, eps);
    let g = s.grad.length();
    let (normal, distance, curvature) = if g > 0.0 {
        let n = -s.grad / g;
        let t = tangent_frame(n).0 * params.splat_radius();
        (n, c.abs() / g, curvature_scalar(s.grad, s.hess, t))
    } else {
        (DVec3::ZERO, f64::INFINITY, 0.0)
    };
    Constrained { vel, d_rep, normal, curvature, distance }
}

/// Where a moved particle lands: a random point on the border of the influence sphere of particle
/// `q` (distance h_p), in q's tangent plane, then brought back onto the surface.
pub fn border_point(field: &Field, q: DVec3, normal_q: DVec3, h_p: f64, u: f64) -> (DVec3, bool) {
    let (t1, t2) = if normal_q.length_squared() > 0.0 {
        tangent_frame(normal_q)
    } else {
        (DVec3::X, DVec3::Y)
    };
    let a = std::f64::consts::TAU * u;
    let x = q + (t1 * a.cos() + t2 * a.sin()) * h_p;
    let h_a = field.params.h_a;
    field.project(x, 0.25 * h_a, PROJECT_TOL * h_a, 12)
}

/// RNG streams, so every decision is a pure function of (seed, particle, step).
mod stream {
    pub const COMPARE: u32 = 1;
    pub const ANGLE: u32 = 2;
    pub const TIMER: u32 = 3;
    pub const RESCUE: u32 = 4;
}

impl SurfaceParticles {
    /// Places the particles on spheres of the single-atom iso radius around the atoms (§7.4); if one
    /// atom alone does not reach the iso level, on spheres of radius h_a / 2.
    pub fn new(params: SurfaceParams, field: FieldParams, atoms: &Atoms, seed: u32) -> Self {
        let radius = field.single_atom_radius().unwrap_or(0.5 * field.h_a);
        let pos = initial_placement(atoms, params.count, radius);
        Self::from_positions(params, pos, seed)
    }

    pub fn from_positions(params: SurfaceParams, pos: Vec<DVec3>, seed: u32) -> Self {
        let n = pos.len();
        // Staggered timers: particle i first compares after a random fraction of the interval.
        let timer = (0..n)
            .map(|i| params.dispersion_interval * uniform(seed, stream::TIMER, i as u32))
            .collect();
        Self {
            params,
            seed,
            pos,
            vel: vec![DVec3::ZERO; n],
            d_rep: vec![DVec3::ZERO; n],
            sigma: vec![0.0; n],
            force: vec![DVec3::ZERO; n],
            normal: vec![DVec3::ZERO; n],
            curvature: vec![0.0; n],
            distance: vec![f64::INFINITY; n],
            timer,
            moved: vec![false; n],
            step_index: 0,
            last: StepStats::default(),
        }
    }

    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// One step of the visualisation loop (Fig. 7-2) over the field of the current atoms.
    pub fn step(&mut self, field: &Field, dt: f64) {
        let p = self.params.clone();
        // 1. Repulsion density and force.
        (self.sigma, self.force) = repulsion(&self.pos, p.h_p(), p.s_p());
        // 2. Constrained velocity.
        let out: Vec<Constrained> = (0..self.len())
            .into_par_iter()
            .map(|i| constrain(field, &p, self.pos[i], self.d_rep[i], self.force[i], dt))
            .collect();
        for (i, c) in out.into_iter().enumerate() {
            self.vel[i] = c.vel;
            self.d_rep[i] = c.d_rep;
            self.normal[i] = c.normal;
            self.curvature[i] = c.curvature;
            self.distance[i] = c.distance;
        }
        // 3. Dispersion and rescue.
        self.last = self.disperse(field, dt);
        // 4. Integration.
        integrate(&mut self.pos, &self.vel, &self.moved, dt, p.max_step * field.params.h_a);
        self.step_index = self.step_index.wrapping_add(1);
    }

    /// Whether particle `i` was on the surface at the last constrain pass.
    fn on_surface(&self, i: usize, h_a: f64) -> bool {
        self.distance[i] <= self.params.rescue_distance * h_a
    }

    /// The dispersion pass (Listing 7-4, Eq. 9–12) plus rescue. Decisions use σ from this step's
    /// repulsion pass for all particles, as the GPU pass will; moved particles get D_rep = 0 and
    /// skip this step's integration.
    pub fn disperse(&mut self, field: &Field, dt: f64) -> StepStats {
        let p = &self.params;
        let n = self.len();
        let h_a = field.params.h_a;
        let h_p = p.h_p();
        let threshold = p.dispersion_threshold();
        let step = self.step_index;
        let seed = self.seed;
        let this = &*self;
        #[derive(Clone, Copy)]
        enum Move {
            Stay,
            Disperse(DVec3, bool),
            Rescue(DVec3, bool),
        }
        let moves: Vec<(Move, f64)> = (0..n)
            .into_par_iter()
            .map(|i| {
                let mut timer = this.timer[i] - dt;
                let fire = timer <= 0.0;
                if fire {
                    timer += p.dispersion_interval;
                }
                // A random particle index for (stream, attempt), fresh for each particle and step.
                let pick = |s: u32, attempt: u32| {
                    let key =
                        seed ^ pcg_hash(step ^ pcg_hash(s.wrapping_mul(64).wrapping_add(attempt)));
                    (index(key, i as u32, s, n as u32) as usize).min(n - 1)
                };
                let angle = uniform(seed ^ stream::ANGLE, i as u32, step);
                if !this.on_surface(i, h_a) {
                    // Rescue, first locally: Newton steps from where the particle is.
                    let (x, ok) = field.project(this.pos[i], 0.25 * h_a, PROJECT_TOL * h_a, 12);
                    if ok {
                        return (Move::Rescue(x, true), timer);
                    }
                    // Else up to 8 tries to find a particle that is on the surface.
                    for attempt in 0..8 {
                        let q = pick(stream::RESCUE, attempt);
                        if q != i && this.on_surface(q, h_a) {
                            let (x, ok) =
                                border_point(field, this.pos[q], this.normal[q], h_p, angle);
                            return (Move::Rescue(x, ok), timer);
                        }
                    }
                    return (Move::Stay, timer);
                }
                if p.dispersion && fire {
                    let q = pick(stream::COMPARE, 0);
                    if q != i
                        && this.on_surface(q, h_a)
                        && this.sigma[i] - this.sigma[q] > threshold
                    {
                        let (x, ok) = border_point(field, this.pos[q], this.normal[q], h_p, angle);
                        return (Move::Disperse(x, ok), timer);
                    }
                }
                (Move::Stay, timer)
            })
            .collect();
        let mut stats = StepStats::default();
        for (i, (m, timer)) in moves.into_iter().enumerate() {
            self.timer[i] = timer;
            self.moved[i] = false;
            let (x, ok) = match m {
                Move::Stay => continue,
                Move::Disperse(x, ok) => {
                    stats.dispersed += 1;
                    (x, ok)
                }
                Move::Rescue(x, ok) => {
                    stats.rescued += 1;
                    (x, ok)
                }
            };
            if !x.is_finite() {
                continue;
            }
            stats.unprojected += usize::from(!ok);
            self.pos[i] = x;
            self.d_rep[i] = DVec3::ZERO;
            self.vel[i] = DVec3::ZERO;
            self.moved[i] = true;
        }
        stats
    }
}

impl SurfaceParticles {
    /// Hole filling: moves the densest on-surface particles onto `uncovered` surface points (each
    /// already on F = iso), skipping points within the splat radius of one already filled, at
    /// most [`FILL_MAX_FRACTION`] of the particles. Returns how many moved.
    pub fn fill_holes(&mut self, uncovered: &[DVec3], h_a: f64) -> usize {
        let max = ((self.len() as f64 * FILL_MAX_FRACTION) as usize).max(1);
        let r2 = self.params.splat_radius().powi(2);
        let mut placed: Vec<DVec3> = Vec::new();
        // Spread the choice over the list (reference points come in mesh order, i.e. clustered).
        let stride = (uncovered.len() / max).max(1);
        for k in 0..stride {
            for x in uncovered.iter().skip(k).step_by(stride) {
                if placed.len() >= max {
                    break;
                }
                if placed.iter().all(|p| (*p - *x).length_squared() >= r2) {
                    placed.push(*x);
                }
            }
        }
        let mut donors: Vec<usize> = (0..self.len()).filter(|&i| self.on_surface(i, h_a)).collect();
        donors.sort_by(|&a, &b| self.sigma[b].total_cmp(&self.sigma[a]));
        let moves = placed.len().min(donors.len());
        for (x, &i) in placed.iter().zip(&donors).take(moves) {
            self.pos[i] = *x;
            self.d_rep[i] = DVec3::ZERO;
            self.vel[i] = DVec3::ZERO;
        }
        moves
    }
}

/// The Euler position update `p ← p + ṗ Δt` of the particles not moved by dispersion; a step is
/// at most `max_step` long (same direction).
pub fn integrate(pos: &mut [DVec3], vel: &[DVec3], moved: &[bool], dt: f64, max_step: f64) {
    pos.par_iter_mut().zip(vel).zip(moved).for_each(|((x, v), &m)| {
        if m {
            return;
        }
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
