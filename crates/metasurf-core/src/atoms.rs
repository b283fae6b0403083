//! Fluid atoms (the metaballs) and the three ways to look them up near a point.
//!
//! How it works: [`Atoms`] holds positions and velocities as plain arrays, whatever made them (SPH,
//! animated metaballs, a file). [`AtomIndex`] wraps one lookup structure, the chapter's inverted
//! hash, the traditional hash, or brute force, behind one `for_each_candidate` call, so the field
//! code is written once and the three can be compared exactly.

use crate::hash::{HashKind, HashParams, SpatialHash};
use crate::rng::Rng;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Positions `a_j` and velocities `ȧ_j` of the fluid atoms.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Atoms {
    pub pos: Vec<DVec3>,
    pub vel: Vec<DVec3>,
}

impl Atoms {
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Axis-aligned bounds of the positions.
    pub fn bounds(&self) -> Option<(DVec3, DVec3)> {
        let first = *self.pos.first()?;
        Some(self.pos.iter().fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p))))
    }

    /// `n` atoms uniformly at random in a box, with random velocities in [-1, 1]³ (for tests).
    pub fn random_in_box(n: usize, lo: DVec3, hi: DVec3, seed: u32) -> Self {
        let mut rng = Rng::new(seed);
        let pos = (0..n).map(|_| lo + (hi - lo) * rng.vec3()).collect();
        let vel = (0..n).map(|_| rng.vec3() * 2.0 - DVec3::ONE).collect();
        Self { pos, vel }
    }
}

/// Which lookup structure the field evaluation uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AtomLookup {
    /// The chapter's inverted hash (one bucket read per query).
    #[default]
    Inverted,
    /// One insertion per atom; a query reads every cell its sphere overlaps.
    Traditional,
    /// Every atom, for tests.
    BruteForce,
}

/// A built lookup structure over one frame's atoms.
#[derive(Debug, Clone)]
pub enum AtomIndex {
    Hash(SpatialHash),
    BruteForce(Atoms),
}

impl AtomIndex {
    /// Builds the structure for atoms of influence radius `h_a`, with default hash parameters.
    pub fn build(atoms: &Atoms, h_a: f64, lookup: AtomLookup) -> Self {
        match lookup {
            AtomLookup::Inverted => Self::build_hash(atoms, h_a, HashKind::Inverted, None),
            AtomLookup::Traditional => Self::build_hash(atoms, h_a, HashKind::Traditional, None),
            AtomLookup::BruteForce => Self::BruteForce(atoms.clone()),
        }
    }

    pub fn build_hash(atoms: &Atoms, h_a: f64, kind: HashKind, params: Option<HashParams>) -> Self {
        let params = params.unwrap_or_else(|| HashParams::for_atoms(atoms, h_a, kind));
        Self::Hash(SpatialHash::build(atoms, h_a, kind, params))
    }

    /// Calls `f(a_j, ȧ_j)` for a superset of the atoms within `radius` of `x`, each at most once.
    #[inline]
    pub fn for_each_candidate(&self, x: DVec3, radius: f64, mut f: impl FnMut(DVec3, DVec3)) {
        match self {
            Self::Hash(h) => h.for_each_candidate(x, radius, f),
            Self::BruteForce(a) => a.pos.iter().zip(&a.vel).for_each(|(&p, &v)| f(p, v)),
        }
    }
}
