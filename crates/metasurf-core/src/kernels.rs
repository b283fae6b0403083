//! SPH smoothing kernels of Müller et al. 2003, as the chapter uses them (§7.2.1, §7.3.1).
//!
//! How it works: each kernel is a small `Copy` struct holding its radius `h` and the normalisation
//! constant, so the hot loops do no divisions. The chapter writes every kernel "with h = 1"; here the
//! radius is a parameter and the constants carry the `h^-9` / `h^-6` factors, so the kernels stay
//! normalised (∫W = 1) at any radius. `r` is always the vector from the kernel centre to the point.

use glam::{DMat3, DVec3};
use std::f64::consts::PI;

/// `W_poly6(r, h) = 315 / (64 π h^9) (h² − |r|²)³` for |r| < h. Used for the atom density field F (Eq. 1)
/// and for SPH density.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Poly6 {
    pub h: f64,
    h2: f64,
    norm: f64,
}

impl Poly6 {
    pub fn new(h: f64) -> Self {
        Self { h, h2: h * h, norm: 315.0 / (64.0 * PI * h.powi(9)) }
    }

    /// The normalisation constant `315 / (64 π h^9)`.
    pub fn norm(&self) -> f64 {
        self.norm
    }

    /// W(r) for a squared distance.
    #[inline]
    pub fn value_r2(&self, r2: f64) -> f64 {
        if r2 >= self.h2 {
            return 0.0;
        }
        let d = self.h2 - r2;
        self.norm * d * d * d
    }

    #[inline]
    pub fn value(&self, r: DVec3) -> f64 {
        self.value_r2(r.length_squared())
    }

    /// ∇W(r) = −6 · norm · (h² − |r|²)² · r.
    #[inline]
    pub fn gradient(&self, r: DVec3) -> DVec3 {
        let r2 = r.length_squared();
        if r2 >= self.h2 {
            return DVec3::ZERO;
        }
        let d = self.h2 - r2;
        r * (-6.0 * self.norm * d * d)
    }

    /// The Hessian ∂²W/∂r_i∂r_j = norm · (−6 (h²−|r|²)² δ_ij + 24 (h²−|r|²) r_i r_j).
    #[inline]
    pub fn hessian(&self, r: DVec3) -> DMat3 {
        let r2 = r.length_squared();
        if r2 >= self.h2 {
            return DMat3::ZERO;
        }
        let d = self.h2 - r2;
        let outer = DMat3::from_cols(r * r.x, r * r.y, r * r.z);
        DMat3::from_diagonal(DVec3::splat(-6.0 * self.norm * d * d))
            + outer * (24.0 * self.norm * d)
    }

    /// The distance at which `s · W = level`, i.e. the radius of the isosurface of one isolated
    /// kernel scaled by `s`; `None` when even the centre value `s · W(0)` does not reach `level`.
    pub fn radius_of_level(&self, s: f64, level: f64) -> Option<f64> {
        if level <= 0.0 || s <= 0.0 {
            return None;
        }
        let d3 = level / (s * self.norm); // (h² − r²)³
        let d = d3.cbrt();
        if d >= self.h2 {
            return None;
        }
        Some((self.h2 - d).sqrt())
    }
}

/// `W_spiky(r, h) = 15 / (π h^6) (h − |r|)³` for |r| < h: the surface-particle repulsion kernel
/// (Eq. 5–6), whose gradient does not vanish at the centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spiky {
    pub h: f64,
    norm: f64,
}

impl Spiky {
    pub fn new(h: f64) -> Self {
        Self { h, norm: 15.0 / (PI * h.powi(6)) }
    }

    /// The normalisation constant `15 / (π h^6)`.
    pub fn norm(&self) -> f64 {
        self.norm
    }

    #[inline]
    pub fn value_r(&self, r: f64) -> f64 {
        if r >= self.h {
            return 0.0;
        }
        let d = self.h - r;
        self.norm * d * d * d
    }

    #[inline]
    pub fn value(&self, r: DVec3) -> f64 {
        self.value_r(r.length())
    }

    /// ∇W(r) = −3 · norm · (h − |r|)² · r/|r|; zero at r = 0, where the direction is undefined.
    #[inline]
    pub fn gradient(&self, r: DVec3) -> DVec3 {
        let len = r.length();
        if len >= self.h || len <= 0.0 {
            return DVec3::ZERO;
        }
        let d = self.h - len;
        r * (-3.0 * self.norm * d * d / len)
    }
}

/// Laplacian of the viscosity kernel of Müller et al. 2003: `∇²W_visc(r, h) = 45 / (π h^6) (h − |r|)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViscosityLaplacian {
    pub h: f64,
    norm: f64,
}

impl ViscosityLaplacian {
    pub fn new(h: f64) -> Self {
        Self { h, norm: 45.0 / (PI * h.powi(6)) }
    }

    #[inline]
    pub fn laplacian_r(&self, r: f64) -> f64 {
        if r >= self.h {
            0.0
        } else {
            self.norm * (self.h - r)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn central_grad(f: impl Fn(DVec3) -> f64, x: DVec3, e: f64) -> DVec3 {
        DVec3::new(
            (f(x + DVec3::X * e) - f(x - DVec3::X * e)) / (2.0 * e),
            (f(x + DVec3::Y * e) - f(x - DVec3::Y * e)) / (2.0 * e),
            (f(x + DVec3::Z * e) - f(x - DVec3::Z * e)) / (2.0 * e),
        )
    }

    /// Midpoint-rule integral of a radial function over the ball of radius h.
    fn integrate_radial(f: impl Fn(f64) -> f64, h: f64) -> f64 {
        let n = 20_000;
        let dr = h / n as f64;
        (0..n)
            .map(|i| {
                let r = (i as f64 + 0.5) * dr;
                4.0 * PI * r * r * f(r) * dr
            })
            .sum()
    }

    #[test]
    fn kernels_are_normalised_at_any_radius() {
        for h in [0.1, 1.0, 2.5] {
            let p = Poly6::new(h);
            let s = Spiky::new(h);
            assert!((integrate_radial(|r| p.value_r2(r * r), h) - 1.0).abs() < 1e-6);
            assert!((integrate_radial(|r| s.value_r(r), h) - 1.0).abs() < 1e-6);
        }
    }

    #[test]
    fn poly6_gradient_and_hessian_match_central_differences() {
        let k = Poly6::new(1.3);
        let e = 1e-5;
        for x in
            [DVec3::new(0.3, -0.2, 0.5), DVec3::new(-0.9, 0.1, 0.2), DVec3::new(0.01, 0.0, 0.0)]
        {
            let g = central_grad(|y| k.value(y), x, e);
            assert!(
                (g - k.gradient(x)).length() < 1e-7 * (1.0 + g.length()),
                "{g} vs {}",
                k.gradient(x)
            );
            let h = k.hessian(x);
            for (axis, col) in [(DVec3::X, h.x_axis), (DVec3::Y, h.y_axis), (DVec3::Z, h.z_axis)] {
                let fd = (k.gradient(x + axis * e) - k.gradient(x - axis * e)) / (2.0 * e);
                assert!((fd - col).length() < 1e-6 * (1.0 + fd.length()), "{fd} vs {col}");
            }
        }
    }

    #[test]
    fn spiky_gradient_matches_central_differences() {
        let k = Spiky::new(0.7);
        for x in [DVec3::new(0.3, -0.2, 0.1), DVec3::new(-0.1, 0.4, 0.2)] {
            let g = central_grad(|y| k.value(y), x, 1e-6);
            assert!((g - k.gradient(x)).length() < 1e-6 * (1.0 + g.length()));
        }
        assert_eq!(k.gradient(DVec3::ZERO), DVec3::ZERO);
    }

    #[test]
    fn radius_of_level_solves_the_kernel_equation() {
        let k = Poly6::new(0.8);
        let s = 0.01;
        let level = 0.25 * s * k.value_r2(0.0);
        let r = k.radius_of_level(s, level).expect("level is reachable");
        assert!((s * k.value_r2(r * r) - level).abs() < 1e-12 * level.max(1.0));
        assert!(k.radius_of_level(s, 2.0 * s * k.value_r2(0.0)).is_none());
    }
}
