// Atom lookup through the chapter's inverted hash, built on the CPU (Listing 7-2): every atom sits
// in the bucket of every cell its sphere overlaps, so a query reads one bucket, its own cell's.
#import atom_bindings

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
