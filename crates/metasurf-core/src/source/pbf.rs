//! Position-based fluids (Macklin and Müller 2013, "Position Based Fluids"): the CPU reference of
//! the GPU fluid (`metasurf-gpu` `fluid/`), pass by pass and by the same names.
//!
//! Why this solver: the GPU fluid must stay stable at real-time step sizes (a few substeps per
//! 1/60 s frame) at any atom count. An equation-of-state solver like [`super::sph`] (Müller 2003)
//! needs `Δt ≤ CFL · h / c` with a sound speed high enough to keep the fluid nearly incompressible,
//! i.e. tens of substeps per frame, and it boils at rest without artificial viscosity. PBF solves
//! the density constraint `C_i = ρ_i / ρ0 − 1 = 0` by a few Jacobi iterations of position
//! corrections per substep, so the substep is bounded by how far an atom may travel (≲ h/2), not
//! by a sound speed; every pass is a gather over the neighbours, which maps to one GPU thread per
//! atom. DFSPH would keep the density error lower per iteration but needs two solvers and a
//! reduction (the average error) per iteration, i.e. a GPU→CPU wait or indirect dispatches.
//!
//! One substep `Δt`, passes in order (the GPU's `fluid.*` passes):
//! 1. `predict`: `v ← v + Δt a` (gravity, attractor wells), `x* = x + Δt v`, clamped into the
//!    container.
//! 2. `neighbours`: the pairs with `|x*_i − x*_j| < h`, fixed for the substep (the paper keeps its
//!    neighbour lists over the iterations as well).
//! 3. `iterations` times:
//!    - `lambda`: `ρ_i = Σ_j m W(x*_i − x*_j) + ρ_wall(x*_i)` (poly6), `C_i = max(ρ_i/ρ0 − 1, 0)`
//!      (only compression: a free surface must not pull atoms into clumps),
//!      `λ_i = −C_i / (Σ_k |∇_k C_i|² + ε)` with the spiky gradient (the paper's Eq. 9–11);
//!    - `delta`: `Δx_i = (m/ρ0) Σ_j (λ_i + λ_j + s_corr) ∇W(x*_i − x*_j) + λ_i ∇ρ_wall/ρ0`
//!      (Eq. 12–14, the tensile term `s_corr = −k λ₁ (W(r)/W(Δq))^n`, where the paper's `k` is
//!      scaled by `λ₁`, the λ of a unit violation in the lattice, so that it has λ's units), applied
//!      to every atom at once (Jacobi) and clamped into the container.
//! 4. `update`: `v = (x* − x)/Δt`, then XSPH viscosity `v_i += c Σ_j (m/ρ0) (v_j − v_i) W_ij`
//!    (Eq. 17, with `m/ρ0` so that `c` is the fraction of the relative velocity removed per
//!    substep), `x = x*`.
//!
//! Walls neither leak nor pack atoms: the clamp keeps every atom inside, and each wall adds the
//! density of fluid at rest filling the half-space beyond it, `ρ_wall = ρ0 Φ(s)` at distance `s`
//! (`Φ` is the fraction of the poly6 kernel's mass beyond a plane, [`wall_fraction`]), so an atom
//! at a wall is as dense as one inside and the constraint pushes it off the wall until it is at
//! rest density. Curved walls (the cylinder) are taken as their tangent plane.
//!
//! Not implemented from the paper: vorticity confinement (Eq. 15–16; it adds energy, and the
//! quality bars here are about a fluid that comes to rest).

use super::sph::{resolve_walls, well_pull, Container, SphParams};
use crate::atoms::Atoms;
use crate::grid::PointGrid;
use crate::kernels::{Poly6, Spiky};
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The solver's own parameters (`[sph.pbf]`); the fluid's are [`SphParams`] (spacing, smoothing,
/// rest density, gravity, attractors).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PbfParams {
    /// Jacobi iterations of the density constraint per substep.
    #[serde(default = "default_iterations")]
    pub iterations: u32,
    /// The longest substep, seconds; a step of `dt` takes at least `ceil(dt / substep)` equal
    /// substeps, more where the atoms are fast ([`Self::cfl`]).
    #[serde(default = "default_substep")]
    pub substep: f64,
    /// The CFL number: a step takes enough substeps that its fastest atom moves at most
    /// `cfl · h` in one ([`PbfParams::substeps_for`]). With 1/120 s substeps whatever the
    /// speed, the 1.33M-atom dam break (h = 12 mm; its bulk at 4–5 m/s, 0.5–0.6 h a substep,
    /// its fastest atoms twice that) packed atoms at the walls to 25× the rest density, filled
    /// 270,000 neighbour lists and threw atoms off at up to 270 m/s from 0.2 s on; at 1/240 s
    /// the densest was 2.8 ρ0 and the fastest 35 m/s, at 1/480 s (0.8 h a substep at 4.5 m/s)
    /// 1.67 ρ0 and 7 m/s (GPU fluid on an H100, 2026-12-23).
    #[serde(default = "default_cfl")]
    pub cfl: f64,
    /// The depth number: the substep is also at most `depth_cfl · spacing / √(g H)`, where H is
    /// the fluid's depth ([`fluid_depth`]; on the GPU `fluid.depth`, [`fluid_depth_in_cells`])
    /// and √(g H) the speed of its gravity waves; the fluid shortens `substep` to it at the
    /// start and at every step ([`DepthFollow::follow`]; 0 turns it off). A resting column N
    /// atoms deep, held by 4 Jacobi iterations, erupts past about 1.16 (`examples/column_depth.rs`,
    /// CPU reference, 6 × N × 6 atoms in a box, 0.4 s: spacing 0.01 m, N = 40–180; spacing
    /// 0.006 m, N = 87 and 133): it stood at 0.93–1.10 and erupted at 1.17–1.64 (one stood at
    /// 2.10: chaotic past the edge); the compression that the iterations leave at its foot grows
    /// with the depth and comes back as speed. 8 and 16 iterations move the edge to about
    /// 1.2–1.5 and 1.5–1.8, dearer than shorter substeps. The scenes at scale agree (`simulate`,
    /// 0.01 s steps, full size): `dam-break-large` (87 atoms deep) opened cavities inside its
    /// fluid with substeps of 0.005 s (1.6) and none with 1/300 s (1.1); `dam-break-1m` (133
    /// deep) tore at 0.3 s with 1/300 s (1.6; holes 7.2 %, H200). 1.0 keeps a margin below 1.16.
    #[serde(default = "default_depth_cfl")]
    pub depth_cfl: f64,
    /// ε of λ as a fraction of `Σ|∇C|²` of an atom in the rest lattice (the paper's CFM term).
    #[serde(default = "default_relaxation")]
    pub relaxation: f64,
    /// XSPH viscosity c. The paper's 0.01 leaves a pool at rest jittering at 0.02 m/s (4
    /// iterations, substeps of 1/120 s; 8 iterations or 1/240 s substeps do not lower it). On
    /// the 12 × 6 × 12 pool of the tests, v_rms over 2–2.5 s from the lattice and from three
    /// starts moved by 1e-6 m (the jitter is chaotic): c = 0.3 gives 0.0093–0.0127 m/s (the GPU
    /// 0.0148), 0.5 0.0088–0.0101, 0.7 0.0052–0.0059 (the GPU 0.0064). 0.7 slows a dam break's
    /// bulk flow little (16 × 20 × 10 atoms: the front at 0.3 s 1.5 % behind 0.3's, v_rms at
    /// 0.8 s 8 % lower; CPU reference, 2026-12-18). Above about 1.2 (c times the neighbours'
    /// kernel sum, 0.8 in the lattice, past 1) it would overshoot.
    #[serde(default = "default_xsph")]
    pub xsph: f64,
    /// Tensile correction k (0 disables it), Δq as a fraction of h, and the exponent n.
    #[serde(default = "default_tensile_k")]
    pub tensile_k: f64,
    #[serde(default = "default_tensile_dq")]
    pub tensile_dq: f64,
    #[serde(default = "default_tensile_n")]
    pub tensile_n: i32,
}

fn default_iterations() -> u32 {
    4
}
fn default_substep() -> f64 {
    1.0 / 120.0
}
fn default_cfl() -> f64 {
    0.8
}
fn default_depth_cfl() -> f64 {
    1.0
}
fn default_relaxation() -> f64 {
    0.01
}
fn default_xsph() -> f64 {
    0.7
}
fn default_tensile_k() -> f64 {
    0.01
}
fn default_tensile_dq() -> f64 {
    0.2
}
fn default_tensile_n() -> i32 {
    4
}

/// How far the fluid's depth may move from the one its substep was set for before the substep
/// follows it, as a ratio either way ([`DepthFollow::follow`]).
pub const DEPTH_BAND: f64 = 1.25;

/// The most substeps a PBF step takes ([`PbfParams::substeps_for`]).
pub const MAX_SUBSTEPS: u32 = 64;

/// [`PbfParams::depth_substep`] of a `longest` substep and a depth number `depth_cfl`.
fn depth_limited(longest: f64, depth_cfl: f64, depth: f64, spacing: f64, g: f64) -> f64 {
    let wave = (g * depth).sqrt();
    if depth_cfl > 0.0 && wave > 0.0 && wave.is_finite() {
        let least = longest / f64::from(MAX_SUBSTEPS);
        longest.min(depth_cfl * spacing / wave).max(least)
    } else {
        longest
    }
}

/// The depth rule as the fluid plays, the same for the CPU fluid and the GPU's (which copies
/// it): the longest substep asked for (the scene's `substep`), and the depth the substep in
/// place was set for (0 before the first), for a fluid `spacing` apart under gravity `g`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthFollow {
    pub longest: f64,
    pub used: f64,
    pub spacing: f64,
    pub g: f64,
}

impl DepthFollow {
    /// Sets `pbf.substep` to [`Self::longest`] shortened for fluid `depth` m deep
    /// ([`PbfParams::depth_substep`]), where the depth has left [`DEPTH_BAND`] of [`Self::used`]
    /// (or none is used yet); a depth that is not finite or negative leaves it. The band keeps
    /// the substep from following the measure's noise: a resting column 87 atoms deep
    /// (`a_deep_resting_column_does_not_erupt_at_the_depth_substep`) read 0.87–1.05 m as its
    /// atoms shuffled between [`fluid_depth`]'s patches, and a substep that followed it, going
    /// from 3 to 4 a step and back, pumped its sloshing from under a spacing to 4.6 spacings
    /// over the top. Within the band the depth number stays under `depth_cfl · √1.25` (1.12 at
    /// the default, under the 1.16 where columns erupted).
    pub fn follow(&mut self, pbf: &mut PbfParams, depth: f64) {
        if !(depth.is_finite() && depth >= 0.0) {
            return;
        }
        let u = self.used;
        if u > 0.0 && depth <= DEPTH_BAND * u && depth * DEPTH_BAND >= u {
            return;
        }
        pbf.substep = depth_limited(self.longest, pbf.depth_cfl, depth, self.spacing, self.g);
        self.used = depth;
    }
}

impl PbfParams {
    /// The longest substep for fluid `depth` m deep at `spacing` under gravity of magnitude `g`:
    /// `substep`, or `depth_cfl · spacing / √(g · depth)` where that is shorter (see
    /// [`Self::depth_cfl`]; no depth, no gravity or a depth number of 0 leave `substep`), but
    /// never below `substep /` [`MAX_SUBSTEPS`], so that a step of `substep` still takes at most
    /// that many.
    pub fn depth_substep(&self, depth: f64, spacing: f64, g: f64) -> f64 {
        depth_limited(self.substep, self.depth_cfl, depth, spacing, g)
    }

    /// The fewest equal substeps of a step of `dt`: `ceil(dt / substep)`, at least 1.
    pub fn substeps_of(&self, dt: f64) -> u32 {
        ((dt / self.substep) * (1.0 - 1e-9)).ceil().max(1.0) as u32
    }

    /// The equal substeps of a step of `dt` for atoms up to `v_max` fast (m/s) with smoothing
    /// radius `h`: [`Self::substeps_of`], or more so that none moves more than `cfl · h` in
    /// one, at most [`MAX_SUBSTEPS`] (a speed that is not finite counts as none).
    pub fn substeps_for(&self, dt: f64, v_max: f64, h: f64) -> u32 {
        let least = self.substeps_of(dt);
        let k = (v_max * dt / (self.cfl * h) * (1.0 - 1e-9)).ceil();
        if k.is_finite() && k > f64::from(least) {
            (k as u32).min(MAX_SUBSTEPS).max(least)
        } else {
            least
        }
    }
}

impl Default for PbfParams {
    fn default() -> Self {
        Self {
            iterations: default_iterations(),
            substep: default_substep(),
            cfl: default_cfl(),
            depth_cfl: default_depth_cfl(),
            relaxation: default_relaxation(),
            xsph: default_xsph(),
            tensile_k: default_tensile_k(),
            tensile_dq: default_tensile_dq(),
            tensile_n: default_tensile_n(),
        }
    }
}

/// The depth of the fluid of atoms at `pos` (`spacing` apart) along `gravity`, in metres: the
/// most fluid stacked without a gap over one patch of the plane across gravity, each atom taken
/// as `spacing³` of fluid and the patches `2 spacing` square (a lattice column N atoms high is N
/// spacings deep). Atoms more than 2 spacings above the next one below start a new stack: a drop
/// falling onto a pool does not weigh on it yet. 0 without gravity or atoms.
pub fn fluid_depth(pos: &[DVec3], gravity: DVec3, spacing: f64) -> f64 {
    let Some(down) = gravity.try_normalize() else { return 0.0 };
    if !(spacing > 0.0) {
        return 0.0;
    }
    let (u, v) = down.any_orthonormal_pair();
    let side = 2.0 * spacing;
    let mut columns: std::collections::HashMap<(i64, i64), Vec<f64>> = Default::default();
    for p in pos.iter().filter(|p| p.is_finite()) {
        let key = ((p.dot(u) / side).floor() as i64, (p.dot(v) / side).floor() as i64);
        columns.entry(key).or_default().push(-p.dot(down));
    }
    let mut most = 0usize;
    for heights in columns.values_mut() {
        heights.sort_unstable_by(f64::total_cmp);
        let (mut run, mut below) = (0, f64::NEG_INFINITY);
        for &y in heights.iter() {
            run = if y - below > 2.0 * spacing { 1 } else { run + 1 };
            below = y;
            most = most.max(run);
        }
    }
    most as f64 * spacing.powi(3) / (side * side)
}

/// The fluid's depth from the counts of a uniform grid over its atoms (the CPU twin of the GPU
/// fluid's `fluid.depth`, which reads its neighbour grid so): along the grid axis nearest to
/// `gravity`, the tallest run of cells with atoms in one column of the grid, in cells, times the
/// `cell`; two empty cells in a row end a run (a gap of two cells, two spacings at the grid's
/// least cell of h/2 and the default smoothing of 2), one does not. `starts` holds each cell's
/// first atom in cell order (x fastest, then y, then z), and one more entry, the end. 0 without
/// gravity.
///
/// Against [`fluid_depth`], which stacks each atom's spacing³ over patches 2 spacings square: a
/// run's height does not depend on how the atoms sit in the cells (a lattice whose rows lie on
/// the cells' faces fills some cells twice and leaves others empty; counted per patch it read
/// up to 1.56× deep), a cell counts as full however few atoms it holds, and the top cell's
/// fraction counts whole: so the depth reads a cell or two deeper, or more where a loose spray
/// stands over the fluid without a gap of two cells (the GPU tests measure it).
pub fn fluid_depth_in_cells(starts: &[u32], dims: [u32; 3], cell: f64, gravity: DVec3) -> f64 {
    let g = gravity.abs();
    if !(g.max_element() > 0.0 && g.max_element().is_finite()) {
        return 0.0;
    }
    let a = if g.x >= g.y && g.x >= g.z {
        0
    } else if g.z > g.y {
        2
    } else {
        1
    };
    let (b, c) = ((a + 1) % 3, (a + 2) % 3);
    let full = |k: [u32; 3]| {
        let i = (k[0] + dims[0] * (k[1] + dims[1] * k[2])) as usize;
        matches!((starts.get(i), starts.get(i + 1)), (Some(&s), Some(&e)) if e > s)
    };
    let mut best = 0u32;
    for p in 0..dims[b] * dims[c] {
        let (mut run, mut empty) = (0u32, 0u32);
        for l in 0..dims[a] {
            let mut q = [0u32; 3];
            q[a] = l;
            q[b] = p % dims[b];
            q[c] = p / dims[b];
            if full(q) {
                // The empty cell just passed (if one) stays in the run.
                run = if run > 0 { run + empty + 1 } else { 1 };
                empty = 0;
            } else {
                empty += 1;
                if empty >= 2 {
                    run = 0;
                }
            }
            best = best.max(run);
        }
    }
    f64::from(best) * cell
}

/// The fraction of the poly6 kernel's mass (radius h) beyond a plane at distance `s` from its
/// centre: `Φ(s) = 315/256 ∫_{s/h}^1 (1 − t²)⁴ dt` (the disc integral of `(h² − r²)³` over each
/// slice is `π (h² − x²)⁴ / 4`); Φ(0) = 1/2, Φ(h) = 0, and 1/2 + Φ(−s)... is not needed: atoms
/// are clamped inside, `s ≥ 0`.
pub fn wall_fraction(s: f64, h: f64) -> f64 {
    let a = (s / h).clamp(0.0, 1.0);
    let g = |t: f64| {
        let t2 = t * t;
        t * (1.0 + t2 * (-4.0 / 3.0 + t2 * (6.0 / 5.0 + t2 * (-4.0 / 7.0 + t2 / 9.0))))
    };
    315.0 / 256.0 * (g(1.0) - g(a))
}

/// dΦ/ds = −315 / (256 h) (1 − (s/h)²)⁴ (zero at and past h).
pub fn wall_fraction_slope(s: f64, h: f64) -> f64 {
    let a = (s / h).clamp(0.0, 1.0);
    let u = 1.0 - a * a;
    -315.0 / (256.0 * h) * u * u * u * u
}

/// The walls of `container` within `h` of `x`: (distance s ≥ 0, inward unit normal).
pub fn walls_near(container: &Container, x: DVec3, h: f64, mut f: impl FnMut(f64, DVec3)) {
    let mut plane = |s: f64, n: DVec3| {
        if s < h {
            f(s.max(0.0), n);
        }
    };
    match container {
        Container::Open => {}
        Container::Box { min, max } => {
            for k in 0..3 {
                let e = DVec3::AXES[k];
                plane(x[k] - min[k], e);
                plane(max[k] - x[k], -e);
            }
        }
        Container::Cylinder { centre, radius, bottom, top } => {
            plane(x.y - bottom, DVec3::Y);
            if let Some(t) = top {
                plane(t - x.y, -DVec3::Y);
            }
            let d = DVec3::new(x.x - centre[0], 0.0, x.z - centre[1]);
            let r = d.length();
            if r > 0.0 {
                plane(radius - r, -d / r);
            }
        }
    }
}

/// The density the walls add at `x` over ρ0, and its gradient.
pub fn wall_density(container: &Container, x: DVec3, h: f64) -> (f64, DVec3) {
    let (mut phi, mut grad) = (0.0, DVec3::ZERO);
    walls_near(container, x, h, |s, n| {
        phi += wall_fraction(s, h);
        // d/dx Φ(s(x)) = Φ'(s) ∇s = Φ'(s) n.
        grad += n * wall_fraction_slope(s, h);
    });
    (phi, grad)
}

/// The constants every pass reads, derived once from the parameters (the GPU's `FluidParams`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PbfConstants {
    pub h: f64,
    pub mass: f64,
    pub rest_density: f64,
    /// m / ρ0.
    pub volume: f64,
    /// ε of λ.
    pub epsilon: f64,
    /// k λ₁ of s_corr, and 1 / W(Δq).
    pub tensile: f64,
    pub inv_w_dq: f64,
    pub tensile_n: i32,
    pub xsph: f64,
}

impl PbfConstants {
    pub fn new(fluid: &SphParams, pbf: &PbfParams) -> Self {
        let h = fluid.h();
        let (poly, spiky) = (Poly6::new(h), Spiky::new(h));
        // The rest lattice around one atom: its density per unit mass and Σ|∇W|².
        let n = fluid.smoothing.ceil() as i32;
        let (mut w_sum, mut g2_sum) = (0.0, 0.0);
        for i in -n..=n {
            for j in -n..=n {
                for k in -n..=n {
                    let r = DVec3::new(i as f64, j as f64, k as f64) * fluid.spacing;
                    w_sum += poly.value(r);
                    g2_sum += spiky.gradient(r).length_squared();
                }
            }
        }
        let mass = fluid.rest_density / w_sum;
        let volume = mass / fluid.rest_density;
        // Σ_k |∇_k C|² of a lattice atom (its own gradient sums to zero by symmetry).
        let grad2 = volume * volume * g2_sum;
        let dq = pbf.tensile_dq * h;
        Self {
            h,
            mass,
            rest_density: fluid.rest_density,
            volume,
            epsilon: pbf.relaxation * grad2,
            tensile: pbf.tensile_k / grad2,
            inv_w_dq: 1.0 / poly.value_r2(dq * dq),
            tensile_n: pbf.tensile_n,
            xsph: pbf.xsph,
        }
    }
}

/// The PBF fluid state.
#[derive(Debug, Clone)]
pub struct PbfFluid {
    pub params: SphParams,
    pub pbf: PbfParams,
    pub container: Container,
    pub atoms: Atoms,
    /// ρ of each atom at the last `lambda` pass (walls included).
    pub density: Vec<f64>,
    pub constants: PbfConstants,
    pub time: f64,
    pub substeps: u64,
    /// The longest substep asked for and the depth `pbf.substep` was set for
    /// ([`Self::follow_depth`]).
    pub depth_rule: DepthFollow,
}

impl PbfFluid {
    /// The fluid of `atoms`, its `pbf.substep` shortened for their depth
    /// ([`PbfParams::depth_substep`] over [`fluid_depth`]; the GPU fluid copies it).
    pub fn new(params: SphParams, pbf: PbfParams, container: Container, atoms: Atoms) -> Self {
        let constants = PbfConstants::new(&params, &pbf);
        let density = vec![params.rest_density; atoms.len()];
        let depth_rule = DepthFollow {
            longest: pbf.substep,
            used: 0.0,
            spacing: params.spacing,
            g: DVec3::from(params.gravity).length(),
        };
        let mut f = Self {
            params,
            pbf,
            container,
            atoms,
            density,
            constants,
            time: 0.0,
            substeps: 0,
            depth_rule,
        };
        f.follow_depth(f.depth());
        f
    }

    /// The fluid's depth now ([`fluid_depth`] of its atoms along its gravity).
    pub fn depth(&self) -> f64 {
        fluid_depth(&self.atoms.pos, DVec3::from(self.params.gravity), self.params.spacing)
    }

    /// Sets `pbf.substep` for fluid `depth` m deep ([`DepthFollow::follow`]).
    pub fn follow_depth(&mut self, depth: f64) {
        self.depth_rule.follow(&mut self.pbf, depth);
    }

    /// The substeps that a step of `dt` takes now ([`PbfParams::substeps_for`] at the atoms'
    /// largest speed).
    pub fn substeps_of(&self, dt: f64) -> u32 {
        self.pbf.substeps_for(dt, self.atoms.max_speed(), self.constants.h)
    }

    /// Advances by `dt` in [`Self::substeps_of`] equal substeps, their longest first set for
    /// the fluid's depth now ([`Self::follow_depth`]): a fluid that piles up takes shorter
    /// substeps as it does, one that spreads longer ones.
    pub fn step(&mut self, dt: f64) {
        self.follow_depth(self.depth());
        let n = self.substeps_of(dt);
        for _ in 0..n {
            self.substep(dt / n as f64);
        }
    }

    /// One substep: every pass in order.
    pub fn substep(&mut self, dt: f64) {
        let pred = self.predict(dt);
        let nbrs = neighbours(&pred, self.constants.h);
        let mut cur = pred;
        for _ in 0..self.pbf.iterations {
            let (rho, lambda) = self.lambda(&cur, &nbrs);
            cur = self.delta(&cur, &nbrs, &lambda);
            self.density = rho;
        }
        let (pos, vel) = self.update(&cur, &nbrs, dt);
        self.atoms.pos = pos;
        self.atoms.vel = vel;
        self.time += dt;
        self.substeps += 1;
    }

    /// Pass `predict`: updates the velocities by the external forces and returns x*, clamped.
    pub fn predict(&mut self, dt: f64) -> Vec<DVec3> {
        let p = &self.params;
        let wells: Vec<DVec3> = p.attractors.iter().map(|a| a.centre_at(self.time)).collect();
        let (container, gravity) = (&self.container, DVec3::from(p.gravity));
        (self.atoms.pos.par_iter(), self.atoms.vel.par_iter_mut())
            .into_par_iter()
            .map(|(&x, v)| {
                *v += (gravity + well_pull(&p.attractors, &wells, x)) * dt;
                clamped(container, x + *v * dt)
            })
            .collect()
    }

    /// Pass `lambda`: the density (walls included) and λ of every atom at positions `cur`.
    pub fn lambda(&self, cur: &[DVec3], nbrs: &[Vec<u32>]) -> (Vec<f64>, Vec<f64>) {
        let k = &self.constants;
        let (poly, spiky) = (Poly6::new(k.h), Spiky::new(k.h));
        (0..cur.len())
            .into_par_iter()
            .map(|i| {
                let xi = cur[i];
                let (wall, wall_grad) = wall_density(&self.container, xi, k.h);
                let mut w = poly.value_r2(0.0);
                let mut own = wall_grad;
                let mut g2 = 0.0;
                for &j in &nbrs[i] {
                    let r = xi - cur[j as usize];
                    w += poly.value(r);
                    let g = spiky.gradient(r) * k.volume;
                    own += g;
                    g2 += g.length_squared();
                }
                let rho = k.mass * w + k.rest_density * wall;
                let c = (rho / k.rest_density - 1.0).max(0.0);
                let lambda = -c / (g2 + own.length_squared() + k.epsilon);
                (rho, lambda)
            })
            .unzip()
    }

    /// Pass `delta`: the positions after one Jacobi correction, clamped into the container.
    pub fn delta(&self, cur: &[DVec3], nbrs: &[Vec<u32>], lambda: &[f64]) -> Vec<DVec3> {
        let k = &self.constants;
        let (poly, spiky) = (Poly6::new(k.h), Spiky::new(k.h));
        (0..cur.len())
            .into_par_iter()
            .map(|i| {
                let xi = cur[i];
                let (_, wall_grad) = wall_density(&self.container, xi, k.h);
                let mut d = wall_grad * lambda[i];
                for &j in &nbrs[i] {
                    let r = xi - cur[j as usize];
                    let s_corr = -k.tensile * (poly.value(r) * k.inv_w_dq).powi(k.tensile_n);
                    d += spiky.gradient(r) * (k.volume * (lambda[i] + lambda[j as usize] + s_corr));
                }
                clamped(&self.container, xi + d)
            })
            .collect()
    }

    /// Pass `update`: velocities from the positions' change plus XSPH, and the new positions.
    pub fn update(&self, cur: &[DVec3], nbrs: &[Vec<u32>], dt: f64) -> (Vec<DVec3>, Vec<DVec3>) {
        let k = &self.constants;
        let poly = Poly6::new(k.h);
        let old = &self.atoms.pos;
        let v = |i: usize| (cur[i] - old[i]) / dt;
        let vel = (0..cur.len())
            .into_par_iter()
            .map(|i| {
                let vi = v(i);
                let mut dv = DVec3::ZERO;
                for &j in &nbrs[i] {
                    let j = j as usize;
                    dv += (v(j) - vi) * (k.volume * poly.value(cur[i] - cur[j]));
                }
                vi + dv * k.xsph
            })
            .collect();
        (cur.to_vec(), vel)
    }
}

/// Pass `neighbours`: for each atom, the others within `h` at positions `pred`, ascending.
pub fn neighbours(pred: &[DVec3], h: f64) -> Vec<Vec<u32>> {
    let grid = PointGrid::build(pred, 0.5 * h);
    (0..pred.len())
        .into_par_iter()
        .map(|i| {
            let mut n = Vec::new();
            grid.for_each_within(pred[i], h, |j, _, _| {
                if j != i {
                    n.push(j as u32);
                }
            });
            n.sort_unstable();
            n
        })
        .collect()
}

fn clamped(container: &Container, mut x: DVec3) -> DVec3 {
    let mut v = DVec3::ZERO;
    resolve_walls(container, &mut x, &mut v, 0.0);
    x
}

/// Density statistics over the atoms: (mean compression, largest compression), as fractions of
/// ρ0 (`max(ρ/ρ0 − 1, 0)`; a free surface's thinner atoms do not hide compression elsewhere).
pub fn compression(density: &[f64], rest_density: f64) -> (f64, f64) {
    let c: Vec<f64> = density.iter().map(|&r| (r / rest_density - 1.0).max(0.0)).collect();
    let mean = c.iter().sum::<f64>() / c.len().max(1) as f64;
    (mean, c.iter().copied().fold(0.0, f64::max))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_atoms_take_substeps_of_at_most_cfl_h() {
        let p = PbfParams::default();
        let (dt, h) = (1.0 / 60.0, 0.012);
        // Slow atoms: the longest substep's two.
        assert_eq!(p.substeps_for(dt, 0.0, h), 2);
        assert_eq!(p.substeps_for(dt, 0.5, h), 2);
        // 4.5 m/s: 4.5 · (1/60) / (0.8 · 0.012) = 7.8, so 8 substeps, each moving 0.78 h.
        assert_eq!(p.substeps_for(dt, 4.5, h), 8);
        for v in [1.0, 2.0, 4.5, 10.0, 30.0] {
            let k = p.substeps_for(dt, v, h);
            assert!(v * dt / f64::from(k) <= p.cfl * h * (1.0 + 1e-9), "{v} m/s: {k}");
            assert!(
                k == 2 || v * dt / f64::from(k - 1) > p.cfl * h,
                "{v} m/s: {k} is not the least"
            );
        }
        // Capped, and a speed that is not finite counts as none.
        assert_eq!(p.substeps_for(dt, 1e6, h), MAX_SUBSTEPS);
        assert_eq!(p.substeps_for(dt, f64::NAN, h), 2);
        assert_eq!(p.substeps_for(dt, f64::INFINITY, h), 2);
    }

    fn params() -> SphParams {
        SphParams::water(0.05)
    }

    fn block(n: [usize; 3], dx: f64) -> Atoms {
        Atoms::lattice(n, dx)
    }

    #[test]
    fn the_wall_fraction_is_the_kernel_mass_beyond_the_plane() {
        let h = 0.1;
        let poly = Poly6::new(h);
        // Planes on cell faces of the sum below (d = h/30), so it is second-order.
        for s in [0.0, 4.0 * h / 30.0, 0.5 * h, 0.8 * h, h] {
            // Riemann sum of W over the half-space x > s.
            let n = 60;
            let d = 2.0 * h / n as f64;
            let mut sum = 0.0;
            for i in 0..n {
                for j in 0..n {
                    for k in 0..n {
                        let p = DVec3::new(i as f64, j as f64, k as f64) * d
                            + DVec3::splat(-h + 0.5 * d);
                        if p.x > s {
                            sum += poly.value(p) * d * d * d;
                        }
                    }
                }
            }
            let phi = wall_fraction(s, h);
            assert!((phi - sum).abs() < 3e-3, "s {s}: {phi} vs {sum}");
            let e = 1e-6;
            let slope = (wall_fraction(s + e, h) - wall_fraction((s - e).max(0.0), h))
                / (s + e - (s - e).max(0.0));
            if s > 0.0 && s < h {
                assert!((slope - wall_fraction_slope(s, h)).abs() < 1e-4 / h, "slope at {s}");
            }
        }
        assert!((wall_fraction(0.0, h) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn the_lattice_interior_is_at_rest_density_and_at_rest() {
        let mut f =
            PbfFluid::new(params(), PbfParams::default(), Container::Open, block([9; 3], 0.05));
        let nbrs = neighbours(&f.atoms.pos, f.constants.h);
        let (rho, lambda) = f.lambda(&f.atoms.pos, &nbrs);
        let centre = 4 * 81 + 4 * 9 + 4;
        assert!((rho[centre] - 1000.0).abs() < 1e-9, "{}", rho[centre]);
        assert!(lambda[centre].abs() < 1e-15, "{}", lambda[centre]);
        f.params.gravity = [0.0; 3];
        f.step(0.01);
        assert!(f.atoms.vel[centre].length() < 1e-9);
    }

    #[test]
    fn momentum_is_conserved_without_external_forces_or_walls() {
        let mut p = params();
        p.gravity = [0.0; 3];
        let mut atoms = block([6; 3], 0.05);
        for (i, v) in atoms.vel.iter_mut().enumerate() {
            *v = DVec3::new((i % 7) as f64 * 0.1 - 0.3, (i % 5) as f64 * 0.1 - 0.2, 0.05);
        }
        // Compressed, so the constraint acts.
        for x in &mut atoms.pos {
            *x *= 0.9;
        }
        let mut f = PbfFluid::new(p, PbfParams::default(), Container::Open, atoms);
        let m0: DVec3 = f.atoms.vel.iter().sum();
        for _ in 0..10 {
            f.step(0.005);
        }
        let m1: DVec3 = f.atoms.vel.iter().sum();
        assert!((m1 - m0).length() < 1e-9 * f.atoms.len() as f64, "{m0} -> {m1}");
    }

    /// A pool at rest in a box, from the lattice: 12 × 6 × 12 atoms; v_rms averaged over
    /// 2–2.5 s (it fluctuates by ±30 % from one 0.1 s to the next).
    #[test]
    fn a_resting_pool_comes_to_rest_at_rest_density_inside_its_box() {
        let b = Container::Box { min: [0.0; 3], max: [0.6, 1.0, 0.6] };
        let mut f = PbfFluid::new(params(), PbfParams::default(), b, block([12, 6, 12], 0.05));
        let n = f.atoms.len() as f64;
        let mut vrms = 0.0;
        for s in 0..250 {
            f.step(0.01);
            if s >= 200 {
                vrms +=
                    (f.atoms.vel.iter().map(|v| v.length_squared()).sum::<f64>() / n).sqrt() / 50.0;
            }
        }
        let (mean, max) = compression(&f.density, 1000.0);
        let y: f64 = f.atoms.pos.iter().map(|p| p.y).sum::<f64>() / n;
        let hi = DVec3::new(0.6, 1.0, 0.6);
        assert!(f
            .atoms
            .pos
            .iter()
            .all(|p| p.is_finite() && p.cmpge(DVec3::ZERO).all() && p.cmple(hi).all()));
        eprintln!("v_rms {vrms:.4} compression mean {mean:.4} max {max:.4} centre y {y:.4}");
        assert!(vrms <= 0.01, "v_rms {vrms}");
        assert!(mean <= 0.01, "mean compression {mean}");
    }

    #[test]
    fn the_depth_is_the_fluid_stacked_over_a_patch() {
        let g = DVec3::new(0.0, -9.81, 0.0);
        // A lattice column 6 × 40 × 6 at 0.01 m: 40 spacings deep, whatever its width.
        let column = block([6, 40, 6], 0.01);
        assert!((fluid_depth(&column.pos, g, 0.01) - 0.40).abs() < 1e-12);
        // Sideways gravity measures across it.
        assert!((fluid_depth(&column.pos, DVec3::new(9.81, 0.0, 0.0), 0.01) - 0.06).abs() < 1e-12);
        // A block of 14 layers above a pool of 10, 20 spacings apart: the block's 14; resting
        // on it (one spacing apart, as in the lattice), 24.
        for (gap, depth) in [(0.3, 0.14), (0.1, 0.24)] {
            let mut stacked = block([8, 10, 8], 0.01);
            for p in block([8, 14, 8], 0.01).pos {
                stacked.pos.push(p + DVec3::new(0.0, gap, 0.0));
            }
            assert!((fluid_depth(&stacked.pos, g, 0.01) - depth).abs() < 1e-12, "{gap}");
        }
        assert_eq!(fluid_depth(&column.pos, DVec3::ZERO, 0.01), 0.0);
        assert_eq!(fluid_depth(&[], g, 0.01), 0.0);
    }

    #[test]
    fn deep_fluid_takes_shorter_substeps() {
        let p = PbfParams::default();
        // dam-break-1m: 0.8 m at 0.006 m, √(g H) = 2.80 m/s: 0.006 / 2.80 = 1/467 s.
        let s = p.depth_substep(0.8, 0.006, 9.81);
        assert!((s - 0.006 / (9.81f64 * 0.8).sqrt()).abs() < 1e-15 && s < 1.0 / 400.0, "{s}");
        // Shallow fluid keeps the longest substep; no gravity or a depth number of 0 too.
        assert_eq!(p.depth_substep(0.05, 0.05, 9.81), p.substep);
        assert_eq!(p.depth_substep(0.8, 0.006, 0.0), p.substep);
        let off = PbfParams { depth_cfl: 0.0, ..PbfParams::default() };
        assert_eq!(off.depth_substep(0.8, 0.006, 9.81), off.substep);
        // An ocean at a micrometre: at most MAX_SUBSTEPS to the longest substep.
        assert_eq!(p.depth_substep(1e4, 1e-6, 9.81), p.substep / f64::from(MAX_SUBSTEPS));
        // The fluid takes it at its start.
        let f = PbfFluid::new(
            SphParams::water(0.01),
            p.clone(),
            Container::Open,
            block([6, 87, 6], 0.01),
        );
        assert!(
            (f.pbf.substep - 0.01 / (9.81f64 * 0.87).sqrt()).abs() < 1e-12,
            "{}",
            f.pbf.substep
        );
    }

    /// A column 87 atoms deep at rest in a box, 0.4 s: with the depth number its top stays
    /// within a spacing of where it started; with 1/120 s substeps (2 of 0.005 s a step, a depth
    /// number of 1.46) it erupts, atoms thrown up by tens of spacings (CPU, 2026-12-24).
    #[test]
    fn a_deep_resting_column_does_not_erupt_at_the_depth_substep() {
        let rise = |pbf: PbfParams| {
            let (dx, n) = (0.01, 87);
            let b = Container::Box { min: [0.0; 3], max: [0.06, 2.0 * n as f64 * dx, 0.06] };
            let mut f = PbfFluid::new(SphParams::water(dx), pbf, b, block([6, n, 6], dx));
            let mut top: f64 = 0.0;
            for _ in 0..40 {
                f.step(0.01);
                top = top.max(f.atoms.pos.iter().map(|p| p.y).fold(0.0, f64::max));
            }
            (top - (n as f64 - 0.5) * dx) / dx
        };
        let with = rise(PbfParams::default());
        let without = rise(PbfParams { depth_cfl: 0.0, ..PbfParams::default() });
        eprintln!(
            "rise of the top: {with:.2} spacings with the depth number, {without:.2} without"
        );
        assert!(with < 1.0, "{with}");
        assert!(without > 10.0, "{without}");
    }
}
