//! The dispersion pass (Listing 7-4, Eq. 9–12) with staggered per-particle timers, and the rescue
//! of particles that have left the surface. Mirrored on the GPU by
//! `metasurf_gpu::surface::disperse` (`shaders/surface/disperse.wgsl`).

use super::{constrained_velocity, CountMode, StepConstants, StepStats, SurfaceParticles};
use crate::field::{tangent_frame, Field};
use crate::rng::{index, pcg_hash, uniform};
use glam::DVec3;
use rayon::prelude::*;

/// Where a moved particle lands: a random point on the border of the influence sphere of particle
/// `q` (distance h_p), in q's tangent plane, then brought back onto the surface.
pub fn border_point(
    field: &Field,
    k: &StepConstants,
    q: DVec3,
    normal_q: DVec3,
    u: f64,
) -> (DVec3, bool) {
    let (t1, t2) = if normal_q.length_squared() > 0.0 {
        tangent_frame(normal_q)
    } else {
        (DVec3::X, DVec3::Y)
    };
    let a = std::f64::consts::TAU * u;
    let x = q + (t1 * a.cos() + t2 * a.sin()) * k.h_p;
    project(field, k, x)
}

/// Newton projection onto F = iso with the step's projection constants.
pub fn project(field: &Field, k: &StepConstants, x: DVec3) -> (DVec3, bool) {
    field.project(x, k.project_max_step, k.project_tol, k.project_iterations as usize)
}

/// RNG streams, so every decision is a pure function of (seed, particle, step).
pub mod stream {
    pub const COMPARE: u32 = 1;
    pub const ANGLE: u32 = 2;
    pub const TIMER: u32 = 3;
    pub const RESCUE: u32 = 4;
}

impl SurfaceParticles {
    /// Whether particle `i` was on the surface at the last constrain pass.
    pub(crate) fn on_surface(&self, i: usize, k: &StepConstants) -> bool {
        self.distance[i] <= k.rescue_distance
    }

    /// The dispersion pass (Listing 7-4, Eq. 9–12) plus rescue. Decisions use σ from this step's
    /// repulsion pass for all particles, as the GPU pass will; moved particles get D_rep = 0 and
    /// the velocity of Eq. 2 at their new point with D = D_env.
    pub fn disperse(&mut self, field: &Field, k: &StepConstants, dt: f64) -> StepStats {
        let p = &self.params;
        let n = self.len();
        let threshold = k.threshold;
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
                if !this.on_surface(i, k) {
                    // In the area mode a particle at ∇F ≈ 0 (a plateau of F, an infinite
                    // distance) is not rescued: the fate pass removes it unless its projection
                    // converges near (`fate::fate_distance`). Rescuing those by that projection
                    // here too took the appear-by-id test sequence's adherence at 0.28 s to
                    // 0.0103 h_a, past issue 10's bar (lavapipe, 2026-12-24).
                    if p.count_mode == CountMode::Area && this.distance[i].is_infinite() {
                        return (Move::Stay, timer);
                    }
                    // Rescue, first locally: Newton steps from where the particle is.
                    let (x, ok) = project(field, k, this.pos[i]);
                    if ok {
                        return (Move::Rescue(x, true), timer);
                    }
                    // In the area mode the fate pass removes it instead.
                    if p.count_mode == CountMode::Area {
                        return (Move::Stay, timer);
                    }
                    // Else up to 8 tries to find a particle that is on the surface.
                    for attempt in 0..8 {
                        let q = pick(stream::RESCUE, attempt);
                        if q != i && this.on_surface(q, k) {
                            let (x, ok) =
                                border_point(field, k, this.pos[q], this.normal[q], angle);
                            return (Move::Rescue(x, ok), timer);
                        }
                    }
                    return (Move::Stay, timer);
                }
                if p.dispersion && fire {
                    let q = pick(stream::COMPARE, 0);
                    if q != i && this.on_surface(q, k) && this.sigma[i] - this.sigma[q] > threshold
                    {
                        let (x, ok) = border_point(field, k, this.pos[q], this.normal[q], angle);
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
            // The surface's own velocity at the new point (Eq. 2 with D = D_env), so the
            // integration keeps it on the moving surface.
            let s = field.sample(x);
            let c = s.f - k.iso;
            let v = constrained_velocity(s.grad, s.fq_qdot, c, s.d_env, p.feedback, k.eps);
            self.pos[i] = x;
            self.d_rep[i] = DVec3::ZERO;
            self.vel[i] = if v.is_finite() { v } else { DVec3::ZERO };
            self.moved[i] = true;
        }
        stats
    }
}
