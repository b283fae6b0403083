//! Surface particles (§7.2.2, §7.3, §7.4): the CPU reference of every step of the chapter's
//! visualisation loop, one function per step, in f64.
//!
//! How it works: one [`SurfaceParticles::step`] runs the passes of Fig. 7-2 in order, one module
//! each, mirrored by name on the GPU (`metasurf_gpu::surface::<step>` and
//! `shaders/surface/<step>.wgsl`):
//! 1. [`repulsion`]: particle density σ (Eq. 5) and repulsion force (Eq. 6, spiky kernel), with an
//!    exact uniform-grid neighbour search;
//! 2. [`constrain`]: per particle the field terms, D_rep by Euler integration (Eq. 7),
//!    D = D_env + D_rep (Eq. 3, 8) and the constrained velocity of Eq. 2 with the feedback φ C;
//! 3. [`disperse`]: global dispersion (Eq. 9–12) with staggered per-particle timers, and the rescue
//!    of particles that have left the surface;
//! 4. [`integrate`]: the Euler position update (particles moved in step 3 start where they landed).
//!
//! [`params`] holds the user's settings and the constants derived from them, [`placement`] the
//! initial placement, [`fill_holes`] the hole filling and [`fate`] the births and deaths that
//! let the count follow the area (neither is in the chapter).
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
//! - A particle moved by dispersion or rescue lands on the surface of the field at the start of
//!   the step; left there it would lag the moving surface by one step. It takes the velocity of
//!   Eq. 2 at its new point with D = D_env (no repulsion yet) and is integrated like the others. In the `area` count mode
//!   the second resort is not taken: the [`fate`] pass removes such a particle instead, and seeds
//!   or splits particles where the surface lacks them.

pub mod constrain;
pub mod disperse;
pub mod fate;
pub mod fill_holes;
pub mod integrate;
pub mod params;
pub mod placement;
pub mod repulsion;

pub use constrain::{constrain, constrained_velocity, integrate_repulsion_velocity, Constrained};
pub use disperse::{border_point, stream};
pub use fate::FateStats;
pub use integrate::integrate;
pub use params::{
    CountMode, FateClock, StepConstants, SurfaceParams, FATE_CHILD_CLEARANCE, FATE_CHILD_DISTANCE,
    FATE_CHILD_ROUNDS, FATE_DIE_ABOVE, FATE_MIN_GRADIENT, FATE_OFF_SURFACE, FATE_PROBE_ESTIMATE,
    FATE_PROBE_EVERY, FATE_RATE, FATE_SEED_CELL, FATE_SEED_RADIUS, FATE_SPLIT_BELOW,
    FILL_MAX_FRACTION, MAX_SUBSTEPS, PROJECT_ITERATIONS, PROJECT_MAX_STEP, PROJECT_TOL,
};
pub use placement::initial_placement;
pub use repulsion::repulsion;

use crate::atoms::Atoms;
use crate::field::{Field, FieldParams};
use crate::rng::uniform;
use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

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
    /// Whether the last disperse pass moved each particle onto the surface (its `distance` is
    /// from before the move).
    pub moved: Vec<bool>,
    pub step_index: u32,
    /// Fate passes run so far (which atoms probe, see [`FATE_PROBE_EVERY`]).
    pub fate_index: u32,
    pub last: StepStats,
}

/// The staggered dispersion timers: particle i first compares after a random fraction of the
/// interval (stream [`stream::TIMER`]).
pub fn initial_timers(params: &SurfaceParams, seed: u32, n: usize) -> Vec<f64> {
    (0..n).map(|i| params.dispersion_interval * uniform(seed, stream::TIMER, i as u32)).collect()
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
        let timer = initial_timers(&params, seed, n);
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
            fate_index: 0,
            last: StepStats::default(),
        }
    }

    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// One step of the visualisation loop (Fig. 7-2) over the field of the current atoms, whose
    /// fastest moves `atom_travel` (world units) in `dt` (see [`StepConstants::step_bound`]).
    pub fn step(&mut self, field: &Field, dt: f64, atom_travel: f64) {
        let p = self.params.clone();
        let k = StepConstants::new(&p, &field.params);
        // 1. Repulsion density and force.
        (self.sigma, self.force) = repulsion(&self.pos, k.h_p, k.s_p);
        // 2. Constrained velocity.
        self.constrain_all(field, &p, &k, dt, true);
        // 3. Dispersion and rescue.
        self.last = self.disperse(field, &k, dt);
        // 4. Integration.
        integrate(&mut self.pos, &self.vel, dt, k.step_bound(atom_travel));
        self.step_index = self.step_index.wrapping_add(1);
    }

    /// A tracking substep ([`SurfaceParams::tracking_substeps`]): the constraint (Eq. 2) and
    /// the integration over `field`, for `dt`, with D_rep decaying and no repulsion impulse. No
    /// repulsion pass, no dispersion or rescue (the next whole step rescues), and the step
    /// index stays (it numbers whole steps).
    ///
    /// Holding the whole step's repulsion forces over the tracking substeps instead (the same
    /// impulse per scene step) left the r0.02 dam break less even: NN CV 0.17–0.19, against
    /// 0.11–0.16 without the impulse and 0.10–0.14 with whole substeps (lavapipe, 2026-12-18).
    pub fn track(&mut self, field: &Field, dt: f64, atom_travel: f64) {
        let p = self.params.clone();
        let k = StepConstants::new(&p, &field.params);
        self.constrain_all(field, &p, &k, dt, false);
        self.last = StepStats::default();
        integrate(&mut self.pos, &self.vel, dt, k.step_bound(atom_travel));
    }

    /// The constrained velocity of every particle (the constrain pass), with its D_rep, normal,
    /// curvature and distance; D_rep takes the repulsion forces' impulse where `repulsion`.
    fn constrain_all(
        &mut self,
        field: &Field,
        p: &SurfaceParams,
        k: &StepConstants,
        dt: f64,
        repulsion: bool,
    ) {
        let out: Vec<Constrained> = (0..self.len())
            .into_par_iter()
            .map(|i| {
                let force = if repulsion { self.force[i] } else { DVec3::ZERO };
                constrain(field, p, k, self.pos[i], self.d_rep[i], force, dt)
            })
            .collect();
        for (i, c) in out.into_iter().enumerate() {
            self.vel[i] = c.vel;
            self.d_rep[i] = c.d_rep;
            self.normal[i] = c.normal;
            self.curvature[i] = c.curvature;
            self.distance[i] = c.distance;
        }
    }
}
