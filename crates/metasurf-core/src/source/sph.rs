//! An SPH fluid after Müller, Charypar and Gross 2003: the "atoms animated on the CPU" of the
//! chapter, parallel with rayon.
//!
//! How it works: each substep rebuilds an exact [`PointGrid`] of cell `h`, computes densities with
//! `W_poly6`, pressures `p = k (ρ − ρ0)` (negative pressure scaled by `negative_pressure`, 0 by
//! default, since it causes clumping under gravity), the symmetric pressure force with `∇W_spiky`,
//! viscosity with `∇²W_visc`, Monaghan's artificial viscosity on approaching pairs, gravity and
//! attractor wells, then advances by symplectic Euler. Solid walls (box or cylinder) clamp positions
//! into the container and reflect the outward velocity.
//!
//! Known limits, measured while building this: with Müller's viscosity alone a column at rest under
//! gravity never settles (it "boils" at ~1 m/s) even with tiny substeps; artificial viscosity
//! α ≥ 0.3 with the Courant number [`CFL`] makes it settle. A closed-form wall boundary (the wall as
//! fluid at rest beyond it: poly6 density Φ(s), the matching pressure push, wall viscosity) was
//! tried twice: it keeps the volume far better (an 8³ block in a tight box settles with its centre
//! of mass at 0.12 instead of 0.093; 0.17–0.19 would be physical) but never comes to rest
//! (v_rms ≈ 0.07 m/s versus 0.016), so walls are plain clamps and atoms pack tighter at walls. Note also that Müller's symmetric pressure term `(p_i + p_j) / 2ρ_j` yields
//! half of ∇p in the interior, so the effective sound speed is `√(k/2)`.
//! Substeps are adaptive: `Δt ≤ CFL · h / (√k + v_max)`.
//! The mass is chosen so that the initial lattice is exactly at rest density, so a fluid at rest
//! starts at rest.

use crate::atoms::Atoms;
use crate::grid::PointGrid;
use crate::kernels::{Poly6, Spiky, ViscosityLaplacian};
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Courant number of the substeps, `Δt ≤ CFL · h / (√k + v_max)`. 0.4 (a common choice) let a
/// resting column under gravity gain energy here; 0.25 keeps it at rest (0.15 too, at 1.7× the cost).
pub const CFL: f64 = 0.25;

/// Solid walls that hold the fluid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Container {
    /// No walls.
    Open,
    /// An axis-aligned box.
    Box { min: [f64; 3], max: [f64; 3] },
    /// A vertical (y-up) cylinder with a floor, open at the top unless `top` is given.
    Cylinder { centre: [f64; 2], radius: f64, bottom: f64, top: Option<f64> },
}

/// A harmonic well that pulls every atom for which it is the nearest well: `a = −strength (x − c)`.
/// The centre may oscillate: `c(t) = centre + axis · amplitude · sin²(π t / period)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Attractor {
    pub centre: [f64; 3],
    pub strength: f64,
    #[serde(default)]
    pub axis: [f64; 3],
    #[serde(default)]
    pub amplitude: f64,
    #[serde(default = "default_period")]
    pub period: f64,
}

fn default_period() -> f64 {
    1.0
}

impl Attractor {
    pub fn centre_at(&self, t: f64) -> DVec3 {
        let s = (std::f64::consts::PI * t / self.period).sin();
        DVec3::from(self.centre) + DVec3::from(self.axis) * (self.amplitude * s * s)
    }
}

/// The pull on an atom at `x` of its nearest well (`wells[k]`: the centre of `attractors[k]`
/// now; the first of equally near ones), zero without wells.
pub fn well_pull(attractors: &[Attractor], wells: &[DVec3], x: DVec3) -> DVec3 {
    wells
        .iter()
        .enumerate()
        .min_by(|(_, c1), (_, c2)| (x - **c1).length().total_cmp(&(x - **c2).length()))
        .map_or(DVec3::ZERO, |(k, c)| -(x - *c) * attractors[k].strength)
}

/// Physical constants of the fluid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphParams {
    /// Initial lattice spacing of the atoms.
    pub spacing: f64,
    /// Smoothing radius h as a multiple of `spacing`.
    #[serde(default = "default_smoothing")]
    pub smoothing: f64,
    #[serde(default = "default_rest_density")]
    pub rest_density: f64,
    /// Pressure stiffness k (m²/s²; the speed of sound is √k). The `muller` solver needs it
    /// (> 0); `pbf` has no equation of state and ignores it.
    #[serde(default)]
    pub stiffness: f64,
    /// Dynamic viscosity μ (`muller` only; `pbf` smooths velocities by XSPH instead).
    #[serde(default)]
    pub viscosity: f64,
    /// Monaghan's artificial viscosity α (damps compression waves; 0 disables it).
    #[serde(default = "default_artificial_viscosity")]
    pub artificial_viscosity: f64,
    /// Fraction of negative pressure kept (0: clamped, 1: Müller's full equation of state).
    #[serde(default)]
    pub negative_pressure: f64,
    #[serde(default)]
    pub gravity: [f64; 3],
    /// Velocity kept (and reflected) on hitting a wall.
    #[serde(default = "default_restitution")]
    pub restitution: f64,
    #[serde(default)]
    pub attractors: Vec<Attractor>,
}

fn default_smoothing() -> f64 {
    2.0
}
fn default_artificial_viscosity() -> f64 {
    0.5
}
fn default_rest_density() -> f64 {
    1000.0
}
fn default_restitution() -> f64 {
    0.3
}

impl SphParams {
    /// Water (ρ0 1000, h = 2 spacings) under gravity, with no equation of state, viscosity or
    /// wells: what the `pbf` solver needs (the `muller` solver needs a stiffness too).
    pub fn water(spacing: f64) -> Self {
        Self {
            spacing,
            smoothing: default_smoothing(),
            rest_density: default_rest_density(),
            stiffness: 0.0,
            viscosity: 0.0,
            artificial_viscosity: 0.0,
            negative_pressure: 0.0,
            gravity: [0.0, -9.81, 0.0],
            restitution: 0.0,
            attractors: vec![],
        }
    }

    pub fn h(&self) -> f64 {
        self.smoothing * self.spacing
    }
}

/// The SPH fluid state.
#[derive(Debug, Clone)]
pub struct SphFluid {
    pub params: SphParams,
    pub container: Container,
    pub atoms: Atoms,
    pub density: Vec<f64>,
    pub mass: f64,
    pub time: f64,
    pub substeps: u64,
}

impl SphFluid {
    pub fn new(params: SphParams, container: Container, atoms: Atoms) -> Self {
        let h = params.h();
        let poly = Poly6::new(h);
        // Density of an infinite cubic lattice of this spacing, per unit mass.
        let n = params.smoothing.ceil() as i32;
        let mut lattice = 0.0;
        for i in -n..=n {
            for j in -n..=n {
                for k in -n..=n {
                    let r = DVec3::new(i as f64, j as f64, k as f64) * params.spacing;
                    lattice += poly.value(r);
                }
            }
        }
        let mass = params.rest_density / lattice;
        let density = vec![params.rest_density; atoms.len()];
        Self { params, container, atoms, density, mass, time: 0.0, substeps: 0 }
    }

    /// Advances by `dt` in as many stable substeps as needed.
    pub fn step(&mut self, dt: f64) {
        let mut left = dt;
        while left > 1e-12 {
            let sub = self.stable_dt().min(left);
            let sub = if left - sub < 0.1 * sub { left } else { sub };
            self.substep(sub);
            left -= sub;
        }
    }

    fn stable_dt(&self) -> f64 {
        let h = self.params.h();
        let vmax = self.atoms.vel.par_iter().map(|v| v.length()).reduce(|| 0.0, f64::max);
        CFL * h / (self.params.stiffness.sqrt() + vmax)
    }

    /// Accelerations of all atoms (also updates densities).
    pub fn accelerations(&mut self) -> Vec<DVec3> {
        let p = &self.params;
        let h = p.h();
        let (poly, spiky, visc) = (Poly6::new(h), Spiky::new(h), ViscosityLaplacian::new(h));
        // Cells of h/2: a query tests 5³ half cells, ~40% fewer candidates than 3³ cells of h.
        let grid = PointGrid::build(&self.atoms.pos, 0.5 * h);
        let m = self.mass;
        let pos = &self.atoms.pos;
        let vel = &self.atoms.vel;
        self.density = pos
            .par_iter()
            .map(|&x| {
                let mut rho = 0.0;
                grid.for_each_within(x, h, |_, _, d2| rho += m * poly.value_r2(d2));
                rho
            })
            .collect();
        let rho = &self.density;
        let pressure: Vec<f64> = rho
            .iter()
            .map(|&r| {
                let pr = p.stiffness * (r - p.rest_density);
                if pr < 0.0 {
                    pr * p.negative_pressure
                } else {
                    pr
                }
            })
            .collect();
        let gravity = DVec3::from(p.gravity);
        let sound = p.stiffness.sqrt();
        let wells: Vec<DVec3> = p.attractors.iter().map(|a| a.centre_at(self.time)).collect();
        (0..pos.len())
            .into_par_iter()
            .map(|i| {
                let xi = pos[i];
                let mut f = DVec3::ZERO;
                grid.for_each_within(xi, h, |j, xj, d2| {
                    if j == i {
                        return;
                    }
                    let r = xi - xj;
                    let gw = spiky.gradient(r);
                    f -= gw * (m * (pressure[i] + pressure[j]) / (2.0 * rho[j]));
                    // Monaghan's artificial viscosity on approaching pairs.
                    let vr = (vel[i] - vel[j]).dot(r);
                    if vr < 0.0 {
                        let mu_ij = h * vr / (d2 + 0.01 * h * h);
                        let pi_ij =
                            -p.artificial_viscosity * sound * mu_ij / (0.5 * (rho[i] + rho[j]));
                        f -= gw * (m * rho[i] * pi_ij);
                    }
                    f += (vel[j] - vel[i])
                        * (p.viscosity * m / rho[j] * visc.laplacian_r(d2.sqrt()));
                });
                f / rho[i] + gravity + well_pull(&p.attractors, &wells, xi)
            })
            .collect()
    }

    fn substep(&mut self, dt: f64) {
        let acc = self.accelerations();
        let e = self.params.restitution;
        let container = self.container.clone();
        self.atoms.pos.par_iter_mut().zip(self.atoms.vel.par_iter_mut()).zip(acc).for_each(
            |((x, v), a)| {
                *v += a * dt;
                *x += *v * dt;
                resolve_walls(&container, x, v, e);
            },
        );
        self.time += dt;
        self.substeps += 1;
    }
}

/// Clamps a position into the container and reflects the outward velocity component.
pub fn resolve_walls(container: &Container, x: &mut DVec3, v: &mut DVec3, restitution: f64) {
    let clamp_axis = |x: &mut f64, v: &mut f64, lo: f64, hi: f64| {
        if *x < lo {
            *x = lo;
            if *v < 0.0 {
                *v *= -restitution;
            }
        } else if *x > hi {
            *x = hi;
            if *v > 0.0 {
                *v *= -restitution;
            }
        }
    };
    match container {
        Container::Open => {}
        Container::Box { min, max } => {
            clamp_axis(&mut x.x, &mut v.x, min[0], max[0]);
            clamp_axis(&mut x.y, &mut v.y, min[1], max[1]);
            clamp_axis(&mut x.z, &mut v.z, min[2], max[2]);
        }
        Container::Cylinder { centre, radius, bottom, top } => {
            clamp_axis(&mut x.y, &mut v.y, *bottom, top.unwrap_or(f64::INFINITY));
            let c = DVec3::new(centre[0], x.y, centre[1]);
            let d = *x - c;
            let r = d.length();
            if r > *radius {
                let n = d / r;
                *x = c + n * *radius;
                let vn = v.dot(n);
                if vn > 0.0 {
                    *v -= n * ((1.0 + restitution) * vn);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn block(n: usize, dx: f64) -> Atoms {
        let mut pos = Vec::new();
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    pos.push(
                        DVec3::new(i as f64, j as f64, k as f64) * dx + DVec3::splat(dx * 0.5),
                    );
                }
            }
        }
        let vel = vec![DVec3::ZERO; pos.len()];
        Atoms { pos, vel }
    }

    fn params() -> SphParams {
        SphParams {
            spacing: 0.05,
            smoothing: 2.0,
            rest_density: 1000.0,
            stiffness: 50.0,
            viscosity: 0.5,
            artificial_viscosity: 0.5,
            negative_pressure: 0.0,
            gravity: [0.0, -9.81, 0.0],
            restitution: 0.3,
            attractors: vec![],
        }
    }

    #[test]
    fn interior_of_the_lattice_is_at_rest_density() {
        let mut f = SphFluid::new(params(), Container::Open, block(9, 0.05));
        f.accelerations();
        let centre = 4 * 81 + 4 * 9 + 4;
        assert!((f.density[centre] - 1000.0).abs() < 1e-9);
    }

    #[test]
    fn fluid_in_a_box_settles_and_stays_inside() {
        let b = Container::Box { min: [0.0; 3], max: [0.4, 1.0, 0.4] };
        let mut f = SphFluid::new(params(), b, block(8, 0.05));
        let start_y: f64 = f.atoms.pos.iter().map(|p| p.y).sum::<f64>() / f.atoms.len() as f64;
        for _ in 0..400 {
            f.step(0.01);
        }
        let y: f64 = f.atoms.pos.iter().map(|p| p.y).sum::<f64>() / f.atoms.len() as f64;
        let vrms = (f.atoms.vel.iter().map(|v| v.length_squared()).sum::<f64>()
            / f.atoms.len() as f64)
            .sqrt();
        let hi = DVec3::new(0.4, 1.0, 0.4);
        assert!(f
            .atoms
            .pos
            .iter()
            .all(|p| p.is_finite() && p.cmpge(DVec3::ZERO).all() && p.cmple(hi).all()));
        // It sinks under gravity and comes to rest near the rest density. (Atoms at walls miss the
        // neighbours beyond the wall and pack tighter, so in this small block, where most atoms
        // touch a wall, the centre of mass sinks far more than compressibility alone explains.)
        assert!(y < start_y, "{y} vs {start_y}");
        let rho = f.density.iter().sum::<f64>() / f.density.len() as f64;
        assert!((rho - 1000.0).abs() < 100.0, "mean density {rho}");
        assert!(vrms < 0.1, "fluid should have settled, v_rms = {vrms}");
    }

    #[test]
    fn momentum_is_conserved_without_external_forces() {
        let mut p = params();
        p.gravity = [0.0; 3];
        let mut atoms = block(6, 0.05);
        for (i, v) in atoms.vel.iter_mut().enumerate() {
            *v = DVec3::new((i % 7) as f64 * 0.1 - 0.3, (i % 5) as f64 * 0.1 - 0.2, 0.05);
        }
        let mut f = SphFluid::new(p, Container::Open, atoms);
        let m0: DVec3 = f.atoms.vel.iter().sum();
        for _ in 0..20 {
            f.step(0.005);
        }
        let m1: DVec3 = f.atoms.vel.iter().sum();
        assert!((m1 - m0).length() < 1e-9 * f.atoms.len() as f64, "{m0} -> {m1}");
    }
}
