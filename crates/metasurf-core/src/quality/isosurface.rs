//! Reference points on the true isosurface F = iso, sampled uniformly by area, for the hole metric.
//!
//! How it works: F is sampled on a grid of spacing `cell` over the atoms' bounds (gathered with an
//! exact [`PointGrid`] over the atoms); marching tetrahedra (six tetrahedra per cube, along the main
//! diagonal, which needs no case table and has no ambiguous cases) gives a triangle mesh whose
//! total area estimates the surface area. Points are drawn on the mesh by area with stratified
//! uniform numbers and then projected onto the exact surface by Newton steps, so the
//! discretisation moves them only along the normal.

use crate::atoms::Atoms;
use crate::field::{Field, FieldParams};
use crate::grid::PointGrid;
use crate::rng::uniform;
use glam::DVec3;
use rayon::prelude::*;

/// A triangle soup.
#[derive(Debug, Clone, Default)]
pub struct Mesh {
    pub triangles: Vec<[DVec3; 3]>,
}

impl Mesh {
    pub fn area(&self) -> f64 {
        self.triangles.iter().map(triangle_area).sum()
    }
}

fn triangle_area(t: &[DVec3; 3]) -> f64 {
    0.5 * (t[1] - t[0]).cross(t[2] - t[0]).length()
}

/// F sampled on the nodes of a regular grid.
#[derive(Debug, Clone)]
pub struct ScalarGrid {
    pub origin: DVec3,
    pub cell: f64,
    pub dims: [usize; 3],
    pub values: Vec<f64>,
}

/// The most nodes a [`ScalarGrid`] samples (1 GiB of values): past it the cell grows.
pub const MAX_GRID_NODES: f64 = 128.0e6;

/// The nodes a [`ScalarGrid`] over `atoms` at `cell` would have (before the cap), for checking
/// an input before it is sampled.
pub fn grid_nodes(atoms: &Atoms, field: FieldParams, cell: f64) -> f64 {
    grid_dims(atoms, field, cell).1.iter().product()
}

fn grid_dims(atoms: &Atoms, field: FieldParams, cell: f64) -> (DVec3, [f64; 3]) {
    let (lo, hi) = atoms.bounds().unwrap_or((DVec3::ZERO, DVec3::ZERO));
    let pad = DVec3::splat(field.h_a + cell);
    let ext = ((hi - lo + 2.0 * pad) / cell).ceil() + DVec3::ONE;
    (lo - pad, [ext.x, ext.y, ext.z])
}

impl ScalarGrid {
    /// Samples F over the atoms' bounds grown by h_a (F is zero beyond), at `cell`, or coarser
    /// where that would take more than [`MAX_GRID_NODES`] (callers that take input check
    /// [`grid_nodes`] first and refuse such input).
    pub fn sample(atoms: &Atoms, field: FieldParams, cell: f64) -> Self {
        let mut cell = cell;
        let (mut origin, mut ext) = grid_dims(atoms, field, cell);
        while !(ext.iter().product::<f64>() <= MAX_GRID_NODES) && cell < f64::MAX {
            cell *= 1.25;
            (origin, ext) = grid_dims(atoms, field, cell);
        }
        if !(ext.iter().product::<f64>() <= MAX_GRID_NODES) {
            // Bounds that are not finite (validated input never has them): one empty node.
            return Self { origin: DVec3::ZERO, cell: 1.0, dims: [1, 1, 1], values: vec![0.0] };
        }
        let dims = [ext[0] as usize, ext[1] as usize, ext[2] as usize];
        let grid = PointGrid::build(&atoms.pos, field.h_a);
        let kernel = field.kernel();
        let values = (0..dims[0] * dims[1] * dims[2])
            .into_par_iter()
            .map(|n| {
                let (i, j, k) = (n % dims[0], (n / dims[0]) % dims[1], n / (dims[0] * dims[1]));
                let x = origin + DVec3::new(i as f64, j as f64, k as f64) * cell;
                let mut f = 0.0;
                grid.for_each_within(x, field.h_a, |_, _, d2| f += kernel.value_r2(d2));
                field.s_a * f
            })
            .collect();
        Self { origin, cell, dims, values }
    }

    pub fn node(&self, i: usize, j: usize, k: usize) -> (DVec3, f64) {
        let x = self.origin + DVec3::new(i as f64, j as f64, k as f64) * self.cell;
        (x, self.values[(k * self.dims[1] + j) * self.dims[0] + i])
    }

    /// Marching tetrahedra at `level`.
    pub fn triangulate(&self, level: f64) -> Mesh {
        const CORNERS: [[usize; 3]; 8] = [
            [0, 0, 0],
            [1, 0, 0],
            [1, 1, 0],
            [0, 1, 0],
            [0, 0, 1],
            [1, 0, 1],
            [1, 1, 1],
            [0, 1, 1],
        ];
        // Six tetrahedra sharing the diagonal 0–6.
        const TETS: [[usize; 4]; 6] =
            [[0, 6, 1, 2], [0, 6, 2, 3], [0, 6, 3, 7], [0, 6, 7, 4], [0, 6, 4, 5], [0, 6, 5, 1]];
        let [nx, ny, nz] = self.dims;
        let triangles = (0..nz.saturating_sub(1))
            .into_par_iter()
            .flat_map_iter(|k| {
                let mut out = Vec::new();
                for j in 0..ny - 1 {
                    for i in 0..nx - 1 {
                        let c = CORNERS.map(|o| self.node(i + o[0], j + o[1], k + o[2]));
                        let inside = c.iter().filter(|v| v.1 > level).count();
                        if inside == 0 || inside == 8 {
                            continue;
                        }
                        for t in TETS {
                            tetrahedron(t.map(|v| c[v]), level, &mut out);
                        }
                    }
                }
                out
            })
            .collect();
        Mesh { triangles }
    }
}

/// The 0–2 triangles where one tetrahedron crosses `level`.
fn tetrahedron(v: [(DVec3, f64); 4], level: f64, out: &mut Vec<[DVec3; 3]>) {
    let cut = |a: (DVec3, f64), b: (DVec3, f64)| {
        let t = (level - a.1) / (b.1 - a.1);
        a.0 + (b.0 - a.0) * t
    };
    type Corners<'a> = Vec<&'a (DVec3, f64)>;
    let (ins, outs): (Corners, Corners) = v.iter().partition(|x| x.1 > level);
    match (ins.len(), outs.len()) {
        (1, 3) | (3, 1) => {
            let (one, three) = if ins.len() == 1 { (ins[0], &outs) } else { (outs[0], &ins) };
            out.push([cut(*one, *three[0]), cut(*one, *three[1]), cut(*one, *three[2])]);
        }
        (2, 2) => {
            let (a, b, c, d) = (*ins[0], *ins[1], *outs[0], *outs[1]);
            let (p0, p1, p2, p3) = (cut(a, c), cut(a, d), cut(b, d), cut(b, c));
            out.push([p0, p1, p2]);
            out.push([p0, p2, p3]);
        }
        _ => {}
    }
}

/// The area of the isosurface F = iso, from its marching-tetrahedra mesh at grid spacing `cell`.
pub fn area(atoms: &Atoms, field: FieldParams, cell: f64) -> f64 {
    ScalarGrid::sample(atoms, field, cell).triangulate(field.iso).area()
}

/// Reference points on the isosurface, with the mesh area they were drawn from.
#[derive(Debug, Clone)]
pub struct ReferenceSamples {
    pub points: Vec<DVec3>,
    pub area: f64,
    /// Samples whose projection onto the exact surface did not converge (dropped).
    pub dropped: usize,
}

/// Draws `n` points uniformly by area on the isosurface of the field.
pub fn reference_samples(
    field: &Field,
    atoms: &Atoms,
    cell: f64,
    n: usize,
    seed: u32,
) -> ReferenceSamples {
    let grid = ScalarGrid::sample(atoms, field.params, cell);
    let mesh = grid.triangulate(field.params.iso);
    let mut cumulative = Vec::with_capacity(mesh.triangles.len());
    let mut total = 0.0;
    for t in &mesh.triangles {
        total += triangle_area(t);
        cumulative.push(total);
    }
    if mesh.triangles.is_empty() || total <= 0.0 {
        return ReferenceSamples { points: Vec::new(), area: 0.0, dropped: 0 };
    }
    let h_a = field.params.h_a;
    let results: Vec<Option<DVec3>> = (0..n as u32)
        .into_par_iter()
        .map(|s| {
            let u = (s as f64 + uniform(seed, 1, s)) / n as f64 * total;
            let t = cumulative.partition_point(|&c| c < u).min(mesh.triangles.len() - 1);
            let tri = mesh.triangles[t];
            let (mut a, mut b) = (uniform(seed, 2, s), uniform(seed, 3, s));
            if a + b > 1.0 {
                (a, b) = (1.0 - a, 1.0 - b);
            }
            let x = tri[0] + (tri[1] - tri[0]) * a + (tri[2] - tri[0]) * b;
            let (y, ok) = field.project(x, 0.5 * cell, 1e-7 * h_a, 20);
            ok.then_some(y)
        })
        .collect();
    let dropped = results.iter().filter(|r| r.is_none()).count();
    ReferenceSamples { points: results.into_iter().flatten().collect(), area: total, dropped }
}
