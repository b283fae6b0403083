//! Free-form animated metaballs with no physics (the chapter allows any atom source): each ball
//! moves on its own Lissajous curve inside a box, like wax in a lava lamp.
//!
//! How it works: ball k has per-axis amplitude A_k, angular frequency ω_k and phase φ_k drawn from
//! the seed; `a_k(t) = c + A_k ⊙ sin(ω_k t + φ_k)` and the velocity is its exact derivative
//! `A_k ⊙ ω_k ⊙ cos(ω_k t + φ_k)`, so F^q·q̇ and D_env see the true motion.

use crate::atoms::Atoms;
use crate::rng::Rng;
use glam::DVec3;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetaballParams {
    pub count: usize,
    /// The box the balls' centres stay in.
    pub min: [f64; 3],
    pub max: [f64; 3],
    /// Range of the per-axis periods, seconds.
    pub period_min: f64,
    pub period_max: f64,
}

#[derive(Debug, Clone)]
pub struct Metaballs {
    pub params: MetaballParams,
    amp: Vec<DVec3>,
    omega: Vec<DVec3>,
    phase: Vec<DVec3>,
    pub atoms: Atoms,
    pub time: f64,
}

impl Metaballs {
    pub fn new(params: MetaballParams, seed: u32) -> Self {
        let mut rng = Rng::new(seed ^ 0x6d65_7461);
        let half = (DVec3::from(params.max) - DVec3::from(params.min)) * 0.5;
        let tau = std::f64::consts::TAU;
        let mut amp = Vec::new();
        let mut omega = Vec::new();
        let mut phase = Vec::new();
        for _ in 0..params.count {
            amp.push(half * (DVec3::splat(0.6) + 0.4 * rng.vec3()));
            let period = DVec3::splat(params.period_min)
                + (params.period_max - params.period_min) * rng.vec3();
            omega.push(DVec3::splat(tau) / period);
            phase.push(rng.vec3() * tau);
        }
        let mut m = Self { params, amp, omega, phase, atoms: Atoms::default(), time: 0.0 };
        m.set_time(0.0);
        m
    }

    pub fn set_time(&mut self, t: f64) {
        let c = (DVec3::from(self.params.max) + DVec3::from(self.params.min)) * 0.5;
        let n = self.amp.len();
        self.atoms.pos = (0..n)
            .map(|k| {
                let a = self.omega[k] * t + self.phase[k];
                c + self.amp[k] * DVec3::new(a.x.sin(), a.y.sin(), a.z.sin())
            })
            .collect();
        self.atoms.vel = (0..n)
            .map(|k| {
                let a = self.omega[k] * t + self.phase[k];
                self.amp[k] * self.omega[k] * DVec3::new(a.x.cos(), a.y.cos(), a.z.cos())
            })
            .collect();
        self.time = t;
    }

    pub fn step(&mut self, dt: f64) {
        self.set_time(self.time + dt);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn velocity_is_the_derivative_of_position() {
        let p = MetaballParams {
            count: 5,
            min: [-1.0; 3],
            max: [1.0; 3],
            period_min: 2.0,
            period_max: 5.0,
        };
        let mut m = Metaballs::new(p, 3);
        let e = 1e-6;
        m.set_time(1.0 - e);
        let before = m.atoms.pos.clone();
        m.set_time(1.0 + e);
        let after = m.atoms.pos.clone();
        m.set_time(1.0);
        for k in 0..5 {
            let fd = (after[k] - before[k]) / (2.0 * e);
            assert!((fd - m.atoms.vel[k]).length() < 1e-6, "{fd} vs {}", m.atoms.vel[k]);
            assert!(m.atoms.pos[k].abs().max_element() <= 1.0);
        }
    }
}
