//! The atom density field F (Eq. 1) and every derivative the surface particles need.
//!
//! How it works: `F(x) = s_a Σ_j W_poly6(x − a_j, h_a)`; the drawn surface is `F = iso`, so the
//! constraint works on `C(x) = F(x) − iso`. One pass over the candidate atoms of an [`AtomIndex`]
//! accumulates F, ∇F (F^x), the Hessian (for curvature, §7.6), `F^q·q̇ = Σ_j ∂F/∂a_j · ȧ_j` and the
//! environment velocity D_env of Eq. 3.
//!
//! Where Listing 7-1 disagrees with the equations, the equations are implemented:
//! - the listing writes `atomradius - |r|*|r|` where `h_a² − |r|²` is meant;
//! - it accumulates `vel_env_weight * fluid_atom_vel`, i.e. the running sum of weights, where Eq. 3
//!   weights each atom velocity by its own `w_j = |F^{a_j}|`;
//! - it omits the scale `s_a` from F and ∇F (Eq. 1 has it) and uses `F` where the constraint needs
//!   `C = F − iso` (the listing's surface is implicitly at 0);
//! - Eq. 3 sums from `j = 0`, the rest of the chapter indexes atoms from 1: the sum is over all atoms.

use crate::atoms::AtomIndex;
use crate::kernels::Poly6;
use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};

/// The constants of Eq. 1 and the iso level.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FieldParams {
    /// Atom kernel radius h_a.
    pub h_a: f64,
    /// Atom scale s_a.
    pub s_a: f64,
    /// The iso level: the surface is F = iso.
    pub iso: f64,
}

impl FieldParams {
    pub fn kernel(&self) -> Poly6 {
        Poly6::new(self.h_a)
    }

    /// Radius of the isosurface around one isolated atom, `None` if one atom is below iso.
    pub fn single_atom_radius(&self) -> Option<f64> {
        self.kernel().radius_of_level(self.s_a, self.iso)
    }
}

/// Everything one evaluation at a point yields.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldSample {
    /// F(x).
    pub f: f64,
    /// ∇F(x) = F^x.
    pub grad: DVec3,
    /// Hessian of F.
    pub hess: DMat3,
    /// F^q · q̇ = Σ_j ∂F/∂a_j · ȧ_j = −s_a Σ_j ∇W(x − a_j) · ȧ_j.
    pub fq_qdot: f64,
    /// D_env of Eq. 3 (zero when no atom is within h_a).
    pub d_env: DVec3,
    /// Σ_j w_j of Eq. 3.
    pub env_weight: f64,
    /// Atoms within h_a.
    pub neighbours: u32,
}

impl Default for FieldSample {
    fn default() -> Self {
        Self {
            f: 0.0,
            grad: DVec3::ZERO,
            hess: DMat3::ZERO,
            fq_qdot: 0.0,
            d_env: DVec3::ZERO,
            env_weight: 0.0,
            neighbours: 0,
        }
    }
}

/// The field of one frame's atoms.
#[derive(Debug, Clone, Copy)]
pub struct Field<'a> {
    pub params: FieldParams,
    pub index: &'a AtomIndex,
    kernel: Poly6,
}

impl<'a> Field<'a> {
    pub fn new(params: FieldParams, index: &'a AtomIndex) -> Self {
        Self { params, index, kernel: params.kernel() }
    }

    /// C(x) = F(x) − iso.
    #[inline]
    pub fn constraint(&self, x: DVec3) -> f64 {
        self.value_grad(x).0 - self.params.iso
    }

    /// F and ∇F only (the cheap evaluation used by metrics and projection).
    #[inline]
    pub fn value_grad(&self, x: DVec3) -> (f64, DVec3) {
        let h2 = self.kernel.h * self.kernel.h;
        let (mut f, mut g) = (0.0, DVec3::ZERO);
        self.index.for_each_candidate(x, self.kernel.h, |a, _| {
            let r = x - a;
            let r2 = r.length_squared();
            if r2 < h2 {
                f += self.kernel.value_r2(r2);
                g += self.kernel.gradient(r);
            }
        });
        (self.params.s_a * f, self.params.s_a * g)
    }

    /// The full evaluation of Listing 7-1 (with the corrections listed in the module docs).
    pub fn sample(&self, x: DVec3) -> FieldSample {
        let s_a = self.params.s_a;
        let h2 = self.kernel.h * self.kernel.h;
        let mut out = FieldSample::default(); // zero Hessian (glam's own default is the identity)
        let mut env = DVec3::ZERO;
        self.index.for_each_candidate(x, self.kernel.h, |a, v| {
            let r = x - a;
            let r2 = r.length_squared();
            if r2 >= h2 {
                return;
            }
            let grad_w = self.kernel.gradient(r);
            out.f += self.kernel.value_r2(r2);
            out.grad += grad_w;
            out.hess += self.kernel.hessian(r);
            // ∂W(x − a_j)/∂a_j = −∇W: the listing's `gradient_term`.
            out.fq_qdot -= grad_w.dot(v);
            let w = grad_w.length(); // w_j = |F^{a_j}| with s_a omitted (Eq. 3).
            env += v * w;
            out.env_weight += w;
            out.neighbours += 1;
        });
        out.f *= s_a;
        out.grad *= s_a;
        out.hess *= s_a;
        out.fq_qdot *= s_a;
        out.d_env = if out.env_weight > 0.0 { env / out.env_weight } else { DVec3::ZERO };
        out
    }

    /// The Newton step of [`Self::project`] from a point where F = `f` and ∇F = `g`:
    /// `−C ∇F / |∇F|²`, shortened to `max_step`; zero where ∇F vanishes.
    pub fn newton_step(&self, f: f64, g: DVec3, max_step: f64) -> DVec3 {
        let g2 = g.length_squared();
        if g2 <= f64::MIN_POSITIVE {
            return DVec3::ZERO;
        }
        let step = g * (-(f - self.params.iso) / g2);
        let len = step.length();
        if len > max_step {
            step * (max_step / len)
        } else {
            step
        }
    }

    /// Moves `x` onto the surface C = 0 by damped Newton steps along ∇F,
    /// `x ← x − C ∇F / |∇F|²`, each step at most `max_step` long. Returns the point and whether it
    /// converged to |C|/|∇F| < `tol`. Where |∇F| vanishes it stops rather than jump.
    pub fn project(
        &self,
        mut x: DVec3,
        max_step: f64,
        tol: f64,
        iterations: usize,
    ) -> (DVec3, bool) {
        for _ in 0..iterations {
            let (f, g) = self.value_grad(x);
            let c = f - self.params.iso;
            let g2 = g.length_squared();
            if g2 <= f64::MIN_POSITIVE {
                return (x, false);
            }
            let dist = c.abs() / g2.sqrt();
            if dist < tol {
                return (x, true);
            }
            x += self.newton_step(f, g, max_step);
        }
        let (f, g) = self.value_grad(x);
        let ok = g.length() > 0.0 && (f - self.params.iso).abs() / g.length() < tol;
        (x, ok)
    }
}

/// The curvature scalar of §7.6: the change of the unit normal `n = −∇F/|∇F|` along a tangent
/// vector `t`, projected onto `t`: `t · (∂n/∂x) t`. With `∂n/∂x = −(I − n nᵀ) H / |∇F|` this is
/// `−tᵀ (I − n nᵀ) H t / |∇F|`; for a tangent `t` it equals `−tᵀ H t / |∇F|`. On a sphere of radius
/// R with the outward normal it is `|t|² / R` for every tangent. The chapter leaves the choice of
/// tangent open; we use the first vector of [`tangent_frame`] scaled to the splat radius.
pub fn curvature_scalar(grad: DVec3, hess: DMat3, t: DVec3) -> f64 {
    let g = grad.length();
    if g <= f64::MIN_POSITIVE {
        return 0.0;
    }
    let n = -grad / g;
    let t_tan = t - n * n.dot(t);
    -t_tan.dot(hess * t_tan) / g
}

/// A right-handed orthonormal tangent basis for a unit normal (Duff et al. 2017, branchless).
pub fn tangent_frame(n: DVec3) -> (DVec3, DVec3) {
    let sign = 1f64.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        DVec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        DVec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}
