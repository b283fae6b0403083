//! Fluid atoms (the metaballs) and the structures that look them up near a point.
//!
//! How it works: [`Atoms`] holds positions and velocities as plain arrays, whatever made them (SPH,
//! animated metaballs, a file). [`AtomStructure`] is the one choice of lookup, for the CPU and the
//! GPU alike: a uniform grid, the chapter's inverted hash ([`hash`]), the traditional hash, or
//! brute force. [`AtomIndex`] wraps a built structure behind one `for_each_candidate` call, so the
//! field code is written once and the structures can be compared exactly.

pub mod hash;

use crate::atoms::hash::{HashKind, HashParams, SpatialHash};
use crate::grid::PointGrid;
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

    /// The fastest atom's speed (0 with no atoms; not finite if a velocity is not).
    pub fn max_speed(&self) -> f64 {
        self.vel.iter().map(|v| v.length()).fold(0.0, f64::max)
    }

    /// Axis-aligned bounds of the positions.
    pub fn bounds(&self) -> Option<(DVec3, DVec3)> {
        let first = *self.pos.first()?;
        Some(self.pos.iter().fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p))))
    }

    /// A block of `n[0] × n[1] × n[2]` atoms at rest on a cubic lattice of `spacing`, the first
    /// at `spacing / 2` on every axis (a block standing in the corner of a box at the origin).
    pub fn lattice(n: [usize; 3], spacing: f64) -> Self {
        let mut pos = Vec::with_capacity(n[0] * n[1] * n[2]);
        for i in 0..n[0] {
            for j in 0..n[1] {
                for k in 0..n[2] {
                    let p = DVec3::new(i as f64, j as f64, k as f64) + DVec3::splat(0.5);
                    pos.push(p * spacing);
                }
            }
        }
        let vel = vec![DVec3::ZERO; pos.len()];
        Self { pos, vel }
    }

    /// `n` atoms uniformly at random in a box, with random velocities in [-1, 1]³ (for tests).
    pub fn random_in_box(n: usize, lo: DVec3, hi: DVec3, seed: u32) -> Self {
        let mut rng = Rng::new(seed);
        let pos = (0..n).map(|_| lo + (hi - lo) * rng.vec3()).collect();
        let vel = (0..n).map(|_| rng.vec3() * 2.0 - DVec3::ONE).collect();
        Self { pos, vel }
    }
}

/// Which structure looks the atoms up: one enum for the scene file (serde), the command line
/// (clap, behind the `clap` feature) and both solvers. The CPU reference builds every one; the
/// GPU builds `grid` itself each step and uploads the two hashes built on the CPU (no brute force).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum AtomStructure {
    /// A uniform grid with cells ≥ h_a (counting sort); a query reads the 27 cells around it.
    Grid,
    /// The chapter's inverted hash (one bucket read per query).
    #[default]
    #[serde(alias = "inverted")]
    #[cfg_attr(feature = "clap", value(alias = "inverted"))]
    InvertedHash,
    /// One insertion per atom; a query reads every cell its sphere overlaps.
    #[serde(alias = "traditional")]
    #[cfg_attr(feature = "clap", value(alias = "traditional"))]
    TraditionalHash,
    /// Every atom, for tests.
    BruteForce,
}

impl AtomStructure {
    pub const ALL: [AtomStructure; 4] =
        [Self::Grid, Self::InvertedHash, Self::TraditionalHash, Self::BruteForce];
    /// The structures the GPU solver builds (brute force is for CPU tests only).
    pub const GPU: [AtomStructure; 3] = [Self::Grid, Self::InvertedHash, Self::TraditionalHash];

    pub fn name(self) -> &'static str {
        match self {
            Self::Grid => "grid",
            Self::InvertedHash => "inverted-hash",
            Self::TraditionalHash => "traditional-hash",
            Self::BruteForce => "brute-force",
        }
    }

    /// The construction of [`SpatialHash`] this structure uses, for the two hashes.
    pub fn hash_kind(self) -> Option<HashKind> {
        match self {
            Self::InvertedHash => Some(HashKind::Inverted),
            Self::TraditionalHash => Some(HashKind::Traditional),
            Self::Grid | Self::BruteForce => None,
        }
    }
}

impl std::fmt::Display for AtomStructure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A built lookup structure over one frame's atoms.
#[derive(Debug, Clone)]
pub enum AtomIndex {
    /// A uniform grid of cells h_a over the positions, with the velocities by atom index.
    Grid {
        grid: PointGrid,
        vel: Vec<DVec3>,
    },
    Hash(SpatialHash),
    BruteForce(Atoms),
}

impl AtomIndex {
    /// Builds the structure for atoms of influence radius `h_a`, with default hash parameters.
    pub fn build(atoms: &Atoms, h_a: f64, structure: AtomStructure) -> Self {
        match (structure, structure.hash_kind()) {
            (_, Some(kind)) => Self::build_hash(atoms, h_a, kind, None),
            (AtomStructure::Grid, _) => {
                Self::Grid { grid: PointGrid::build(&atoms.pos, h_a), vel: atoms.vel.clone() }
            }
            _ => Self::BruteForce(atoms.clone()),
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
            Self::Grid { grid, vel } => grid.for_each_within(x, radius, |j, p, _| f(p, vel[j])),
            Self::Hash(h) => h.for_each_candidate(x, radius, f),
            Self::BruteForce(a) => a.pos.iter().zip(&a.vel).for_each(|(&p, &v)| f(p, v)),
        }
    }
}
