// Atom lookup through the GPU-built uniform grid (cells ≥ h_a / 2, atoms.rs: ATOM_CELL): a query
// visits the rows of cells (same y, z) that the box [x − r, x + r] overlaps, 5 × 5 of them for
// r = h_a at most. Cells of one row are contiguous in the sorted pools, so the query collapses
// x: one block per row, and of each row only the cells within √(r² − d²) of x in x, d the row's
// distance from x in y and z; a row farther than r holds none. That visits about 10.5 h_a³ of
// cells around a sphere of 4.2 h_a³, where cells of h_a, 3 per axis, visited 27 h_a³.
#import atom_bindings

struct AtomQuery {
    lo: vec3i,
    hi: vec3i,  // hi.x = lo.x: the x loop runs once per row
    hx: i32,    // the box's last cell in x
}

fn atom_query(x: vec3f, r: f32) -> AtomQuery {
    let lo = clamp_cell(atom_info, cell_of(atom_info, x - vec3f(r)));
    let hi = clamp_cell(atom_info, cell_of(atom_info, x + vec3f(r)));
    return AtomQuery(lo, vec3i(lo.x, hi.y, hi.z), hi.x);
}

// The pool range of row c (c.x = the box's first cell) within r of x. The reach is widened by a
// part in 10⁴ so that no rounding loses an atom at r.
fn atom_block(q: AtomQuery, c: vec3i, x: vec3f, r: f32) -> vec2u {
    let o = atom_info.origin;
    let d2 = cell_dist2(atom_info, vec3i(0, c.y, c.z), vec3f(o.x, x.yz));
    let reach2 = r * r * 1.0002 - d2;
    if (reach2 < 0.0) {
        return vec2u(0u, 0u);
    }
    let dx = sqrt(reach2);
    let lx = max(cell_of(atom_info, x - vec3f(dx, 0.0, 0.0)).x, c.x);
    let hx = min(cell_of(atom_info, x + vec3f(dx, 0.0, 0.0)).x, q.hx);
    if (hx < lx) {
        return vec2u(0u, 0u);
    }
    let i = cell_index(atom_info, vec3i(lx, c.y, c.z));
    return vec2u(atom_index[i], atom_index[i + u32(hx - lx) + 1u]);
}
