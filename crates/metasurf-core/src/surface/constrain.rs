//! The constrain pass (Listings 7-1, 7-2; Eq. 2, 3, 7, 8): per particle the field terms, D_rep by
//! damped Euler integration, D = D_env + D_rep and the constrained velocity of Eq. 2 with the
//! feedback φ C, plus the normal, the curvature scalar of §7.6 and the distance to the surface.
//! Mirrored on the GPU by `metasurf_gpu::surface::constrain` (`shaders/surface/constrain.wgsl`).

use super::{StepConstants, SurfaceParams};
use crate::field::{curvature_scalar, tangent_frame, Field};
use glam::DVec3;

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

/// The first-order distance |C| / |∇F| to the surface from a point where C = F − iso is `c` and
/// |∇F| is `g`: infinite where |∇F| vanishes or is below `k.min_gradient` (the area mode counts
/// such a plateau of F at the iso level as off the surface). The constrain and fate passes
/// measure it alike.
#[inline]
pub fn surface_distance_from(c: f64, g: f64, k: &StepConstants) -> f64 {
    if g > 0.0 && g >= k.min_gradient {
        c.abs() / g
    } else {
        f64::INFINITY
    }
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
    k: &StepConstants,
    x: DVec3,
    d_rep: DVec3,
    force: DVec3,
    dt: f64,
) -> Constrained {
    let s = field.sample(x);
    let d_rep = integrate_repulsion_velocity(d_rep, force, dt, params.damping);
    let c = s.f - k.iso;
    let vel = constrained_velocity(s.grad, s.fq_qdot, c, s.d_env + d_rep, params.feedback, k.eps);
    let g = s.grad.length();
    let distance = surface_distance_from(c, g, k);
    let (normal, curvature) = if g > 0.0 && g >= k.min_gradient {
        let n = -s.grad / g;
        let t = tangent_frame(n).0 * k.splat_radius;
        (n, curvature_scalar(s.grad, s.hess, t))
    } else if g > 0.0 {
        (-s.grad / g, 0.0)
    } else {
        (DVec3::ZERO, 0.0)
    };
    Constrained { vel, d_rep, normal, curvature, distance }
}
