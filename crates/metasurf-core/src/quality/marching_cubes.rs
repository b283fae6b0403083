//! Marching cubes (Lorensen & Cline), the meshing baseline the chapter compares its points with
//! (§7.1, Fig. 7-1). The GPU version (`metasurf-gpu`, `render/mc.rs`) uses the same case table,
//! which this module computes, and [`polygonise`] is its CPU reference.
//!
//! How the table is made (instead of copying the classic 256 × 16 listing): for each of the 256
//! inside/outside patterns of a cube's corners, every face contributes the segments where the
//! isosurface cuts it. Walking a face's corners counter-clockwise seen from outside the cube, a
//! segment runs from an edge that enters a run of inside corners to the edge that leaves it. On an
//! ambiguous face (two inside corners on a diagonal) this separates the inside corners. The rule
//! depends only on the face's own four corners, so the two cubes sharing a face cut it the same
//! way and the mesh has no cracks. Each cut edge starts one segment and ends another, so the
//! segments chain into closed loops, and each loop is fanned into triangles. The triangles face
//! the outside (F < iso), i.e. along −∇F. Tests check this on every case and on analytic spheres.

use crate::quality::isosurface::{Mesh, ScalarGrid};
use glam::DVec3;
use std::sync::OnceLock;

/// Corner offsets; bit k of a case is set when corner k is inside (F > iso).
pub const CORNERS: [[usize; 3]; 8] =
    [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]];

/// The 12 edges as corner pairs; a vertex on edge (a, b) is interpolated from a towards b.
pub const EDGES: [[usize; 2]; 12] = [
    [0, 1],
    [1, 2],
    [3, 2],
    [0, 3],
    [4, 5],
    [5, 6],
    [7, 6],
    [4, 7],
    [0, 4],
    [1, 5],
    [2, 6],
    [3, 7],
];

/// The faces, corners counter-clockwise seen from outside the cube.
const FACES: [[usize; 4]; 6] =
    [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [3, 7, 6, 2], [0, 4, 7, 3], [1, 2, 6, 5]];

/// Most triangles any case produces (checked by a test).
pub const MAX_TRIANGLES: usize = 5;

/// One case: up to [`MAX_TRIANGLES`] triangles as edge indices, −1 after the last.
pub type Case = [i8; 3 * MAX_TRIANGLES + 1];

fn edge_of(a: usize, b: usize) -> usize {
    EDGES
        .iter()
        .position(|e| (e[0] == a && e[1] == b) || (e[0] == b && e[1] == a))
        .unwrap_or(usize::MAX)
}

/// A case's triangles and how many it needed (more than [`MAX_TRIANGLES`] would be cut off).
fn build_case(case: u8) -> (Case, usize) {
    let inside = |c: usize| case & (1 << c) != 0;
    // next[e] = the edge where the segment starting at edge e ends.
    let mut next = [usize::MAX; 12];
    for f in FACES {
        for k in 0..4 {
            if inside(f[k]) || !inside(f[(k + 1) % 4]) {
                continue; // not an entry edge
            }
            let mut j = (k + 1) % 4;
            while inside(f[(j + 1) % 4]) {
                j = (j + 1) % 4;
            }
            next[edge_of(f[k], f[(k + 1) % 4])] = edge_of(f[j], f[(j + 1) % 4]);
        }
    }
    let mut out: Case = [-1; 3 * MAX_TRIANGLES + 1];
    let mut used = [false; 12];
    let mut t = 0;
    for start in 0..12 {
        if next[start] == usize::MAX || used[start] {
            continue;
        }
        let mut polygon = vec![start];
        used[start] = true;
        let mut e = next[start];
        while e != start {
            used[e] = true;
            polygon.push(e);
            e = next[e];
        }
        for w in 1..polygon.len() - 1 {
            for v in [polygon[0], polygon[w], polygon[w + 1]] {
                if t < 3 * MAX_TRIANGLES {
                    out[t] = v as i8;
                }
                t += 1;
            }
        }
    }
    (out, t / 3)
}

/// The case table, built once.
pub fn table() -> &'static [Case; 256] {
    static TABLE: OnceLock<[Case; 256]> = OnceLock::new();
    TABLE.get_or_init(|| std::array::from_fn(|c| build_case(c as u8).0))
}

/// Triangles of a case.
pub fn triangle_count(case: u8) -> usize {
    table()[case as usize].iter().take_while(|&&e| e >= 0).count() / 3
}

/// Marching cubes of `grid` at `level`: vertices interpolated linearly along the cut edges.
pub fn polygonise(grid: &ScalarGrid, level: f64) -> Mesh {
    let [nx, ny, nz] = grid.dims;
    let table = table();
    let mut triangles = Vec::new();
    for k in 0..nz.saturating_sub(1) {
        for j in 0..ny.saturating_sub(1) {
            for i in 0..nx.saturating_sub(1) {
                let c = CORNERS.map(|o| grid.node(i + o[0], j + o[1], k + o[2]));
                let case = (0..8).fold(0u8, |m, q| m | (u8::from(c[q].1 > level) << q));
                let vertex = |e: i8| {
                    let [a, b] = EDGES[e as usize];
                    let t = (level - c[a].1) / (c[b].1 - c[a].1);
                    c[a].0 + (c[b].0 - c[a].0) * t
                };
                for tri in table[case as usize].chunks_exact(3).take_while(|t| t[0] >= 0) {
                    triangles.push([vertex(tri[0]), vertex(tri[1]), vertex(tri[2])]);
                }
            }
        }
    }
    Mesh { triangles }
}

/// The outward (towards F < iso) normal of a triangle, unnormalised.
pub fn triangle_normal(t: &[DVec3; 3]) -> DVec3 {
    (t[1] - t[0]).cross(t[2] - t[0])
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests: a failed call is a failed test
mod tests {
    use super::*;
    use std::collections::HashMap;

    #[test]
    fn faces_run_counter_clockwise_seen_from_outside() {
        let p =
            |c: usize| DVec3::new(CORNERS[c][0] as f64, CORNERS[c][1] as f64, CORNERS[c][2] as f64);
        for f in FACES {
            let centre = (p(f[0]) + p(f[1]) + p(f[2]) + p(f[3])) / 4.0;
            let outward = centre - DVec3::splat(0.5);
            let n = (p(f[1]) - p(f[0])).cross(p(f[2]) - p(f[1]));
            assert!(n.dot(outward) > 0.0, "face {f:?}");
        }
    }

    /// Every case: at most MAX_TRIANGLES, no triangles for empty or full cubes, a triangle only
    /// on cut edges, every cut edge used, and (with corner values ±1, so each vertex is an edge
    /// midpoint) the triangles face away from the inside corners and their open edges lie in the
    /// cube's faces only (the surface is closed inside the cube).
    #[test]
    fn every_case_is_a_closed_outward_surface_within_the_cube() {
        for case in 0..=255u8 {
            let t = &table()[case as usize];
            let n = triangle_count(case);
            assert_eq!(
                build_case(case).1,
                n,
                "case {case} needs more than {MAX_TRIANGLES} triangles"
            );
            assert!(t[3 * n..].iter().all(|&e| e == -1), "case {case}");
            let inside = |c: usize| case & (1 << c) != 0;
            let cut: Vec<usize> =
                (0..12).filter(|&e| inside(EDGES[e][0]) != inside(EDGES[e][1])).collect();
            let used: Vec<usize> = t[..3 * n].iter().map(|&e| e as usize).collect();
            for e in &used {
                assert!(cut.contains(e), "case {case} uses uncut edge {e}");
            }
            for e in &cut {
                assert!(used.contains(e), "case {case} misses cut edge {e}");
            }
            // Interior edges (between two cut edges not on one face) appear once each way.
            let mut directed: HashMap<(usize, usize), i32> = HashMap::new();
            for tri in used.chunks_exact(3) {
                for k in 0..3 {
                    *directed.entry((tri[k], tri[(k + 1) % 3])).or_default() += 1;
                    *directed.entry((tri[(k + 1) % 3], tri[k])).or_default() -= 1;
                }
            }
            let on_one_face = |a: usize, b: usize| {
                FACES.iter().any(|f| {
                    let has = |e: usize| EDGES[e].iter().all(|c| f.contains(c));
                    has(a) && has(b)
                })
            };
            for (&(a, b), &v) in &directed {
                if v != 0 {
                    assert!(on_one_face(a, b), "case {case}: open edge {a}-{b} inside the cube");
                }
            }
            // Orientation: values +1 inside, −1 outside; the gradient of the trilinear
            // interpolant points inside, and each triangle's normal must point against it.
            let value = |x: DVec3| {
                (0..8)
                    .map(|c| {
                        let o = CORNERS[c].map(|v| v as f64);
                        let w = (0..3)
                            .map(|a| if o[a] > 0.5 { x[a] } else { 1.0 - x[a] })
                            .product::<f64>();
                        w * if inside(c) { 1.0 } else { -1.0 }
                    })
                    .sum::<f64>()
            };
            let mid = |e: usize| {
                let [a, b] = EDGES[e];
                (DVec3::from(CORNERS[a].map(|v| v as f64))
                    + DVec3::from(CORNERS[b].map(|v| v as f64)))
                    / 2.0
            };
            for tri in used.chunks_exact(3) {
                let tr = [mid(tri[0]), mid(tri[1]), mid(tri[2])];
                let nrm = triangle_normal(&tr);
                let c = (tr[0] + tr[1] + tr[2]) / 3.0;
                let h = 1e-3;
                let outside_step = value(c + nrm.normalize() * h) - value(c - nrm.normalize() * h);
                assert!(outside_step <= 1e-12, "case {case}: triangle {tri:?} faces inwards");
            }
        }
    }

    /// One atom: a closed mesh (every edge shared by two triangles, once each way), vertices at
    /// the analytic radius to within the interpolation error, normals pointing away from the atom;
    /// and two atoms close enough to merge give one closed mesh too.
    #[test]
    fn spheres_are_closed_outward_and_at_the_right_radius() {
        use crate::atoms::Atoms;
        use crate::field::FieldParams;
        let field = FieldParams { h_a: 1.0, s_a: 1.0, iso: 0.5 };
        let r = field.single_atom_radius().unwrap();
        for (pos, cell) in [
            (vec![DVec3::new(0.013, -0.021, 0.007)], 0.05),
            (vec![DVec3::new(0.013, -0.021, 0.007)], 0.11),
            (vec![DVec3::ZERO, DVec3::new(0.7, 0.1, 0.0)], 0.07),
        ] {
            let one = pos.len() == 1;
            let atoms = Atoms { vel: vec![DVec3::ZERO; pos.len()], pos: pos.clone() };
            let grid = ScalarGrid::sample(&atoms, field, cell);
            let mesh = polygonise(&grid, field.iso);
            assert!(mesh.triangles.len() > 100);
            let key = |v: DVec3| (v * 1e6).round().as_i64vec3().to_array();
            let mut edges: HashMap<([i64; 3], [i64; 3]), i32> = HashMap::new();
            for t in &mesh.triangles {
                for k in 0..3 {
                    let (a, b) = (key(t[k]), key(t[(k + 1) % 3]));
                    if a != b {
                        *edges.entry((a, b)).or_default() += 1;
                        *edges.entry((b, a)).or_default() -= 1;
                    }
                }
                let c = (t[0] + t[1] + t[2]) / 3.0;
                let nearest =
                    pos.iter().min_by(|a, b| (c - **a).length().total_cmp(&(c - **b).length()));
                let outward = c - *nearest.unwrap();
                if triangle_normal(t).length() > 1e-12 {
                    assert!(triangle_normal(t).dot(outward) > 0.0, "cell {cell}: inward triangle");
                }
                if one {
                    for v in t {
                        let e = ((*v - pos[0]).length() - r).abs();
                        assert!(e < 0.05 * cell, "cell {cell}: vertex off the sphere by {e}");
                    }
                }
            }
            assert!(edges.values().all(|&v| v == 0), "cell {cell}: the mesh has open edges");
            if one {
                let area = mesh.area();
                let exact = 4.0 * std::f64::consts::PI * r * r;
                assert!((area / exact - 1.0).abs() < 0.02, "area {area} vs {exact}");
            }
        }
    }
}
