//! An exact uniform-grid neighbour search over points (surface particles, SPH atoms, samples).
//!
//! How it works: points are binned into cubic cells over their bounding box by a counting sort
//! (count per cell, exclusive prefix sum, scatter), the layout the GPU compute grid will use. A
//! radius query visits every cell the query box overlaps and tests distances, so nothing is lost.
//! The cell count is capped; past the cap the cells grow, which keeps queries exact but slower.

use glam::DVec3;

const MAX_CELLS: f64 = 16.0e6;

#[derive(Debug, Clone)]
pub struct PointGrid {
    lo: DVec3,
    cell: f64,
    dims: [usize; 3],
    /// Exclusive prefix sum of per-cell counts; `starts[c]..starts[c + 1]` indexes `sorted`.
    starts: Vec<u32>,
    /// Point indices sorted by cell.
    sorted: Vec<u32>,
    /// The points in the same (cell) order, so a query reads contiguous memory.
    sorted_points: Vec<DVec3>,
    points: Vec<DVec3>,
}

impl PointGrid {
    pub fn build(points: &[DVec3], cell: f64) -> Self {
        assert!(cell > 0.0 && cell.is_finite(), "grid cell size must be positive");
        // Bounds over the finite points (the others land in clamped cells and are never within
        // a finite radius); a span that overflows is capped, so the loop below ends.
        let (mut lo, mut hi) = (DVec3::ZERO, DVec3::ZERO);
        let mut finite = points.iter().filter(|p| p.is_finite());
        if let Some(&p) = finite.next() {
            (lo, hi) = finite.fold((p, p), |(l, h), &q| (l.min(q), h.max(q)));
        }
        let span = (hi - lo).min(DVec3::splat(f64::MAX));
        let mut cell = cell;
        let mut ext = (span / cell).floor() + DVec3::ONE;
        while !(ext.x * ext.y * ext.z <= MAX_CELLS) {
            cell *= 1.5;
            ext = (span / cell).floor() + DVec3::ONE;
        }
        let dims = [ext.x as usize, ext.y as usize, ext.z as usize];
        let mut grid = Self {
            lo,
            cell,
            dims,
            starts: vec![0; dims[0] * dims[1] * dims[2] + 1],
            sorted: vec![0; points.len()],
            sorted_points: Vec::new(),
            points: points.to_vec(),
        };
        let keys: Vec<usize> = points.iter().map(|&p| grid.flat(grid.cell_of(p))).collect();
        for &k in &keys {
            grid.starts[k + 1] += 1;
        }
        for c in 0..grid.starts.len() - 1 {
            grid.starts[c + 1] += grid.starts[c];
        }
        let mut fill = grid.starts.clone();
        for (i, &k) in keys.iter().enumerate() {
            grid.sorted[fill[k] as usize] = i as u32;
            fill[k] += 1;
        }
        grid.sorted_points = grid.sorted.iter().map(|&j| points[j as usize]).collect();
        grid
    }

    pub fn points(&self) -> &[DVec3] {
        &self.points
    }

    #[inline]
    fn cell_of(&self, p: DVec3) -> [usize; 3] {
        let c = ((p - self.lo) / self.cell).floor();
        [
            (c.x.max(0.0) as usize).min(self.dims[0] - 1),
            (c.y.max(0.0) as usize).min(self.dims[1] - 1),
            (c.z.max(0.0) as usize).min(self.dims[2] - 1),
        ]
    }

    #[inline]
    fn flat(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }

    /// Calls `f(j, p_j, |x − p_j|²)` for every point with `|x − p_j| < radius`.
    #[inline]
    pub fn for_each_within(&self, x: DVec3, radius: f64, mut f: impl FnMut(usize, DVec3, f64)) {
        if self.points.is_empty() {
            return;
        }
        let lo = self.cell_of(x - DVec3::splat(radius));
        let hi = self.cell_of(x + DVec3::splat(radius));
        let r2 = radius * radius;
        for cz in lo[2]..=hi[2] {
            for cy in lo[1]..=hi[1] {
                let row = (cz * self.dims[1] + cy) * self.dims[0];
                let (a, b) = (self.starts[row + lo[0]], self.starts[row + hi[0] + 1]);
                for k in a as usize..b as usize {
                    let p = self.sorted_points[k];
                    let d2 = (p - x).length_squared();
                    if d2 < r2 {
                        f(self.sorted[k] as usize, p, d2);
                    }
                }
            }
        }
    }

    /// The nearest point to `x` other than `exclude`, with its distance.
    pub fn nearest(&self, x: DVec3, exclude: Option<usize>) -> Option<(usize, f64)> {
        let n_other =
            self.points.len() - usize::from(exclude.is_some_and(|e| e < self.points.len()));
        if n_other == 0 {
            return None;
        }
        if !x.is_finite() {
            return None;
        }
        // Past this radius every finite point is within reach: the rings stop there, so that
        // distances that overflow (or points that are not finite) cannot make them grow forever.
        let far = self.lo
            + self.cell * DVec3::new(self.dims[0] as f64, self.dims[1] as f64, self.dims[2] as f64);
        let reach = (x - self.lo).abs().max((x - far).abs()).length();
        let mut radius = self.cell;
        loop {
            let mut best: Option<(usize, f64)> = None;
            self.for_each_within(x, radius, |j, _, d2| {
                if Some(j) != exclude && best.is_none_or(|(_, b)| d2 < b) {
                    best = Some((j, d2));
                }
            });
            if let Some((j, d2)) = best {
                return Some((j, d2.sqrt()));
            }
            if !(radius <= reach && radius < f64::MAX) {
                // Only points at overflowing or undefined distances are left.
                let j = (0..self.points.len()).find(|&j| Some(j) != exclude)?;
                return Some((j, (self.points[j] - x).length()));
            }
            radius *= 2.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn points_far_apart_or_not_finite_neither_hang_nor_panic() {
        // Squared distances overflow to infinity: the ring search must still end.
        let pts = vec![DVec3::splat(1e154), DVec3::splat(-1e154), DVec3::ZERO];
        let grid = PointGrid::build(&pts, 0.1);
        let (j, d) = grid.nearest(pts[0], Some(0)).expect("two others");
        assert!(j != 0 && d.is_infinite(), "{j} {d}");
        // Non-finite points and a span that overflows: a grid over the finite ones.
        let pts = vec![DVec3::splat(f64::NAN), DVec3::splat(f64::MAX), DVec3::splat(-f64::MAX)];
        let grid = PointGrid::build(&pts, 1.0);
        assert!(grid.nearest(pts[0], None).is_none());
        let mut seen = 0;
        grid.for_each_within(DVec3::ZERO, 1.0, |_, _, _| seen += 1);
        assert_eq!(seen, 0);
        assert_eq!(grid.nearest(pts[1], Some(1)).map(|(j, _)| j), Some(0));
    }

    #[test]
    fn radius_query_and_nearest_match_brute_force() {
        let mut rng = Rng::new(11);
        let pts: Vec<DVec3> = (0..2000).map(|_| rng.vec3() * 3.0 - DVec3::ONE).collect();
        let grid = PointGrid::build(&pts, 0.2);
        for q in 0..200 {
            let x = rng.vec3() * 3.4 - DVec3::splat(1.2);
            let r = 0.05 + 0.4 * rng.next_f64();
            let mut got = Vec::new();
            grid.for_each_within(x, r, |j, _, _| got.push(j));
            got.sort_unstable();
            let want: Vec<usize> = (0..pts.len()).filter(|&j| (pts[j] - x).length() < r).collect();
            assert_eq!(got, want, "query {q}");
            let (j, d) = grid.nearest(x, Some(q)).expect("points exist");
            let best = (0..pts.len())
                .filter(|&k| k != q)
                .map(|k| (pts[k] - x).length())
                .fold(f64::INFINITY, f64::min);
            assert_eq!(d, best);
            assert_ne!(j, q);
        }
    }
}
