// Atom lookup through the chapter's inverted hash, built on the CPU (Listing 7-2): every atom sits
// in the bucket of every cell its sphere overlaps, so a query reads one bucket, its own cell's.
@group(1) @binding(0) var<storage, read> atom_info: GridInfo;      // origin = −c, dims.x = hs
@group(1) @binding(1) var<storage, read> atom_index: array<u32>;   // per bucket: first, count
@group(1) @binding(2) var<storage, read> atom_pos: array<vec4f>;   // attribute pools
@group(1) @binding(3) var<storage, read> atom_vel: array<vec4f>;

struct AtomQuery {
    lo: vec3i,
    hi: vec3i,
    hx: i32,    // unused here (the grid's row end)
}

fn atom_query(x: vec3f, r: f32) -> AtomQuery {
    let c = cell_of(atom_info, x);
    return AtomQuery(c, c, c.x);
}

fn atom_block(q: AtomQuery, c: vec3i, x: vec3f, r: f32) -> vec2u {
    let b = hash_cell(atom_info, c);
    let first = atom_index[2u * b];
    return vec2u(first, first + atom_index[2u * b + 1u]);
}
