//! The spatial hash of fluid atoms (§7.2.3–7.2.5, Eq. 4), built on the CPU as the chapter does.
//!
//! How it works: a hash index table of `hs` buckets stores, per bucket, the first element and the
//! element count of a contiguous block in the attribute pools (atom positions and velocities).
//! Construction is a counting sort of (bucket, atom) pairs. Two constructions are offered:
//! - [`HashKind::Inverted`] (the chapter's): an atom is inserted into every grid cell its influence
//!   sphere overlaps, so a query reads exactly one bucket: the bucket of the query point's cell.
//! - [`HashKind::Traditional`] (Teschner et al. 2003): an atom is inserted once, into its own cell;
//!   a query visits every cell the query sphere overlaps.
//!
//! Collisions (two cells mapping to one bucket) must never drop or double-count an atom: an
//! inverted insertion de-duplicates the *buckets* (not the cells) of one atom, a traditional query
//! de-duplicates the buckets it reads, and the field evaluation rejects atoms outside the kernel
//! radius, so foreign atoms from a colliding cell contribute exactly zero.
//!
//! Differences from Listing 7-2, which works in 23-bit float arithmetic on Shader Model 3.0: cell
//! coordinates here are `i64` and the modulus is `rem_euclid`, so negative cells hash correctly
//! without the listing's `abs`, and the constant offset `c` (100 in the listing) is a parameter.

use crate::atoms::Atoms;
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

/// The three primes of Eq. 4.
pub const PRIMES: [i64; 3] = [11113, 12979, 13513];

/// Which construction of [`SpatialHash`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum HashKind {
    Inverted,
    Traditional,
}

/// The constants of Eq. 4.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HashParams {
    /// Grid cell size `s`.
    pub cell_size: f64,
    /// Offset `c` that breaks the symmetry around the origin.
    pub offset: f64,
    /// Hash size `hs` (number of buckets).
    pub buckets: u32,
}

impl HashParams {
    /// The chapter's advice (§7.5): cells of a third to a fifth of the atom diameter; we take
    /// `0.5 h_a` (a quarter of the diameter) and a prime bucket count about twice the number of
    /// cells in the atoms' bounding box, clamped to [1021, 2^22].
    pub fn for_atoms(atoms: &Atoms, h_a: f64, kind: HashKind) -> Self {
        let cell_size = match kind {
            HashKind::Inverted => 0.5 * h_a,
            HashKind::Traditional => h_a,
        };
        Self::with_cell_size(atoms, h_a, cell_size)
    }

    pub fn with_cell_size(atoms: &Atoms, h_a: f64, cell_size: f64) -> Self {
        let (lo, hi) = atoms.bounds().unwrap_or((DVec3::ZERO, DVec3::ZERO));
        let cells = ((hi - lo + DVec3::splat(2.0 * h_a)) / cell_size).ceil() + DVec3::ONE;
        let n = (cells.x * cells.y * cells.z * 2.0).clamp(1021.0, (1u64 << 22) as f64) as u64;
        Self { cell_size, offset: 100.0, buckets: next_prime(n) as u32 }
    }

    /// B(x) of Eq. 4: the integer grid cell of a point.
    #[inline]
    pub fn cell_of(&self, x: DVec3) -> [i64; 3] {
        let d = ((x + DVec3::splat(self.offset)) / self.cell_size).floor();
        [d.x as i64, d.y as i64, d.z as i64]
    }

    /// H of Eq. 4 for an integer cell.
    #[inline]
    pub fn hash_cell(&self, c: [i64; 3]) -> u32 {
        let v = PRIMES[0]
            .wrapping_mul(c[0])
            .wrapping_add(PRIMES[1].wrapping_mul(c[1]))
            .wrapping_add(PRIMES[2].wrapping_mul(c[2]));
        v.rem_euclid(self.buckets as i64) as u32
    }

    /// H(x, y, z) of Eq. 4 for a point.
    #[inline]
    pub fn hash_point(&self, x: DVec3) -> u32 {
        self.hash_cell(self.cell_of(x))
    }

    /// Squared distance from `x` to the box of cell `c`.
    #[inline]
    fn cell_dist2(&self, c: [i64; 3], x: DVec3) -> f64 {
        let lo = DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64) * self.cell_size
            - DVec3::splat(self.offset);
        let hi = lo + DVec3::splat(self.cell_size);
        (x.clamp(lo, hi) - x).length_squared()
    }

    /// The distinct buckets of every cell that a sphere overlaps, in increasing order.
    fn buckets_overlapping(&self, centre: DVec3, radius: f64, out: &mut Vec<u32>) {
        out.clear();
        let lo = self.cell_of(centre - DVec3::splat(radius));
        let hi = self.cell_of(centre + DVec3::splat(radius));
        let r2 = radius * radius;
        for cz in lo[2]..=hi[2] {
            for cy in lo[1]..=hi[1] {
                for cx in lo[0]..=hi[0] {
                    let c = [cx, cy, cz];
                    if self.cell_dist2(c, centre) < r2 {
                        out.push(self.hash_cell(c));
                    }
                }
            }
        }
        out.sort_unstable();
        out.dedup();
    }
}

/// Smallest prime ≥ n.
pub fn next_prime(n: u64) -> u64 {
    let is_prime =
        |k: u64| k >= 2 && (2..).take_while(|d| d * d <= k).all(|d| !k.is_multiple_of(d));
    (n.max(2)..).find(|&k| is_prime(k)).unwrap_or(2)
}

/// What building a hash cost, so that §7.2.5's trade-off can be measured.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct BuildStats {
    pub build_time: Duration,
    /// Elements in the attribute pools (one per insertion).
    pub pool_size: usize,
    pub occupied_buckets: usize,
    /// Mean element count over the occupied buckets.
    pub mean_bucket_len: f64,
}

/// Hash index table plus contiguous attribute pools.
#[derive(Debug, Clone)]
pub struct SpatialHash {
    pub kind: HashKind,
    pub params: HashParams,
    /// Atom influence radius h_a the inverted construction was built for.
    pub radius: f64,
    /// Per bucket: (first element, element count).
    pub index: Vec<[u32; 2]>,
    pub pool_pos: Vec<DVec3>,
    pub pool_vel: Vec<DVec3>,
    pub stats: BuildStats,
}

impl SpatialHash {
    pub fn build(atoms: &Atoms, radius: f64, kind: HashKind, params: HashParams) -> Self {
        let start = Instant::now();
        // (bucket, atom) pairs. Per atom the buckets are distinct, so no atom is counted twice.
        let pairs: Vec<(u32, u32)> = match kind {
            HashKind::Traditional => atoms
                .pos
                .par_iter()
                .enumerate()
                .map(|(j, &a)| (params.hash_point(a), j as u32))
                .collect(),
            HashKind::Inverted => atoms
                .pos
                .par_iter()
                .enumerate()
                .fold(
                    || (Vec::new(), Vec::new()),
                    |(mut acc, mut scratch), (j, &a)| {
                        params.buckets_overlapping(a, radius, &mut scratch);
                        acc.extend(scratch.iter().map(|&b| (b, j as u32)));
                        (acc, scratch)
                    },
                )
                .map(|(acc, _)| acc)
                .reduce(Vec::new, |mut a, mut b| {
                    a.append(&mut b);
                    a
                }),
        };
        // Counting sort by bucket.
        let mut index = vec![[0u32; 2]; params.buckets as usize];
        for &(b, _) in &pairs {
            index[b as usize][1] += 1;
        }
        let mut first = 0u32;
        for e in index.iter_mut() {
            e[0] = first;
            first += e[1];
        }
        let mut fill: Vec<u32> = index.iter().map(|e| e[0]).collect();
        let mut pool_pos = vec![DVec3::ZERO; pairs.len()];
        let mut pool_vel = vec![DVec3::ZERO; pairs.len()];
        for &(b, j) in &pairs {
            let slot = fill[b as usize] as usize;
            fill[b as usize] += 1;
            pool_pos[slot] = atoms.pos[j as usize];
            pool_vel[slot] = atoms.vel[j as usize];
        }
        let occupied = index.iter().filter(|e| e[1] > 0).count();
        let stats = BuildStats {
            build_time: start.elapsed(),
            pool_size: pairs.len(),
            occupied_buckets: occupied,
            mean_bucket_len: if occupied > 0 { pairs.len() as f64 / occupied as f64 } else { 0.0 },
        };
        Self { kind, params, radius, index, pool_pos, pool_vel, stats }
    }

    #[inline]
    fn for_bucket(&self, b: u32, f: &mut impl FnMut(DVec3, DVec3)) {
        let [first, count] = self.index[b as usize];
        for k in first as usize..(first + count) as usize {
            f(self.pool_pos[k], self.pool_vel[k]);
        }
    }

    /// Calls `f(position, velocity)` for every atom that may lie within `radius` of `x` (a superset;
    /// each atom at most once). For the inverted hash `radius` must not exceed the build radius.
    pub fn for_each_candidate(&self, x: DVec3, radius: f64, mut f: impl FnMut(DVec3, DVec3)) {
        match self.kind {
            HashKind::Inverted => {
                debug_assert!(radius <= self.radius * (1.0 + 1e-12));
                self.for_bucket(self.params.hash_point(x), &mut f);
            }
            HashKind::Traditional => {
                let mut buckets = Vec::with_capacity(32);
                self.params.buckets_overlapping(x, radius, &mut buckets);
                for b in buckets {
                    self.for_bucket(b, &mut f);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hash_follows_eq4_including_negative_cells() {
        let p = HashParams { cell_size: 0.5, offset: 100.0, buckets: 1021 };
        let x = DVec3::new(-150.3, 2.2, 0.7);
        let c = p.cell_of(x);
        // By hand: floor((−150.3 + 100) / 0.5) = −101, floor(102.2 / 0.5) = 204, floor(100.7 / 0.5)
        // = 201; 11113·(−101) + 12979·204 + 13513·201 = 4,241,416 ≡ 182 (mod 1021).
        assert_eq!(c, [-101, 204, 201]);
        assert_eq!(p.hash_point(x), 182);
        // A negative weighted sum: 35605·(−101) = −3,798,105 ≡ 15 (mod 1021), where a truncating
        // `%` (Listing 7-2 works around it with abs) would give −1006.
        assert_eq!(p.hash_point(DVec3::splat(-150.3)), 15);
    }

    #[test]
    fn next_prime_works() {
        assert_eq!(next_prime(1020), 1021);
        assert_eq!(next_prime(2), 2);
        assert_eq!(next_prime(24), 29);
    }

    #[test]
    fn pools_hold_each_atom_once_per_bucket() {
        let atoms = Atoms::random_in_box(300, DVec3::ZERO, DVec3::splat(2.0), 3);
        // A tiny table forces many collisions.
        let params = HashParams { cell_size: 0.15, offset: 100.0, buckets: 7 };
        let h = SpatialHash::build(&atoms, 0.4, HashKind::Inverted, params);
        for e in &h.index {
            let block = &h.pool_pos[e[0] as usize..(e[0] + e[1]) as usize];
            for (i, a) in block.iter().enumerate() {
                assert!(!block[i + 1..].contains(a), "atom duplicated in one bucket");
            }
        }
        assert_eq!(h.stats.pool_size, h.pool_pos.len());
        let t = SpatialHash::build(&atoms, 0.4, HashKind::Traditional, params);
        assert_eq!(t.stats.pool_size, 300);
    }
}
