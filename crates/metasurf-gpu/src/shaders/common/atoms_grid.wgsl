// Atom lookup through the GPU-built uniform grid (cells ≥ h_a): a query visits the cells that the
// box [x − r, x + r] overlaps (at most 3 per axis, usually 2). Cells of one row (same y, z) are
// contiguous in the sorted pools, so the query collapses x: one block per row, from the first
// cell's start to the last cell's end.
#import atom_bindings

struct AtomQuery {
    lo: vec3i,
    hi: vec3i,  // hi.x = lo.x: the x loop runs once per row
    hx: i32,    // the row's last cell
}

fn atom_query(x: vec3f, r: f32) -> AtomQuery {
    let lo = clamp_cell(atom_info, cell_of(atom_info, x - vec3f(r)));
    let hi = clamp_cell(atom_info, cell_of(atom_info, x + vec3f(r)));
    return AtomQuery(lo, vec3i(lo.x, hi.y, hi.z), hi.x);
}

fn atom_block(q: AtomQuery, c: vec3i, x: vec3f, r: f32) -> vec2u {
    let i = cell_index(atom_info, c);
    return vec2u(atom_index[i], atom_index[i + u32(q.hx - c.x) + 1u]);
}
