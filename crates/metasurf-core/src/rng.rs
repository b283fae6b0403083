//! Counter-based random numbers: a pure function of (seed, stream, counter).
//!
//! How it works: the PCG hash of Jarzynski and Olano (2020, "Hash Functions for GPU Rendering") is
//! applied to a combination of the inputs. Being stateless it gives the same number to every
//! particle in any order, in parallel, and can be ported line for line to WGSL for the GPU passes,
//! which is why it is written here by hand instead of taken from `rand`: no crate serves both sides.

use glam::DVec3;

/// The PCG hash (one 32-bit round of a PCG step plus output permutation).
#[inline]
pub fn pcg_hash(v: u32) -> u32 {
    let state = v.wrapping_mul(747_796_405).wrapping_add(2_891_336_453);
    let word = ((state >> ((state >> 28) + 4)) ^ state).wrapping_mul(277_803_737);
    (word >> 22) ^ word
}

/// The 32 random bits for (seed, stream, counter).
#[inline]
pub fn bits(seed: u32, stream: u32, counter: u32) -> u32 {
    pcg_hash(seed ^ pcg_hash(stream ^ pcg_hash(counter)))
}

/// A uniform number in [0, 1) for (seed, stream, counter).
#[inline]
pub fn uniform(seed: u32, stream: u32, counter: u32) -> f64 {
    bits(seed, stream, counter) as f64 * (1.0 / 4_294_967_296.0)
}

/// A uniform index in 0..n for (seed, stream, counter): `⌊bits · n / 2³²⌋`, in integers, so the
/// GPU (shaders/common/rng.wgsl) picks the same index bit for bit.
#[inline]
pub fn index(seed: u32, stream: u32, counter: u32, n: u32) -> u32 {
    ((bits(seed, stream, counter) as u64 * n as u64) >> 32) as u32
}

/// A small sequential generator on top of [`uniform`], for scene set-up and tests.
#[derive(Debug, Clone)]
pub struct Rng {
    seed: u32,
    counter: u32,
}

impl Rng {
    pub fn new(seed: u32) -> Self {
        Self { seed, counter: 0 }
    }

    pub fn next_f64(&mut self) -> f64 {
        self.counter = self.counter.wrapping_add(1);
        uniform(self.seed, 0x9e37_79b9, self.counter)
    }

    pub fn vec3(&mut self) -> DVec3 {
        DVec3::new(self.next_f64(), self.next_f64(), self.next_f64())
    }

    /// Index in 0..n.
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next_f64() * n as f64) as usize).min(n.saturating_sub(1))
    }
}

/// A uniformly distributed unit vector from two uniforms in [0, 1).
pub fn unit_vector(u: f64, v: f64) -> DVec3 {
    let z = 1.0 - 2.0 * u;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = std::f64::consts::TAU * v;
    DVec3::new(r * phi.cos(), r * phi.sin(), z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_is_in_range_and_roughly_flat() {
        let n = 100_000;
        let mut bins = [0usize; 10];
        for i in 0..n {
            let u = uniform(7, 3, i);
            assert!((0.0..1.0).contains(&u));
            bins[(u * 10.0) as usize] += 1;
        }
        for b in bins {
            assert!((b as f64 - n as f64 / 10.0).abs() < 0.05 * n as f64 / 10.0, "{bins:?}");
        }
    }
}
