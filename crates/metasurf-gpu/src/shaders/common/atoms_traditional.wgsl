// Atom lookup through the traditional hash (one insertion per atom, built on the CPU): a query
// reads the bucket of every cell its sphere overlaps, each distinct bucket once.
#import atom_bindings

struct AtomQuery {
    lo: vec3i,
    hi: vec3i,
    hx: i32,    // unused here (the grid's row end)
}

fn atom_query(x: vec3f, r: f32) -> AtomQuery {
    let hi = cell_of(atom_info, x + vec3f(r));
    return AtomQuery(cell_of(atom_info, x - vec3f(r)), hi, hi.x);
}

fn atom_block(q: AtomQuery, c: vec3i, x: vec3f, r: f32) -> vec2u {
    let r2 = r * r;
    if (cell_dist2(atom_info, c, x) >= r2) {
        return vec2u(0u);
    }
    let b = hash_cell(atom_info, c);
    // Skip a bucket that an earlier overlapping cell of this query already read (collisions).
    for (var z = q.lo.z; z <= c.z; z++) {
        for (var y = q.lo.y; y <= q.hi.y; y++) {
            for (var xx = q.lo.x; xx <= q.hi.x; xx++) {
                let e = vec3i(xx, y, z);
                if (z == c.z && (y > c.y || (y == c.y && xx >= c.x))) {
                    continue;
                }
                if (cell_dist2(atom_info, e, x) < r2 && hash_cell(atom_info, e) == b) {
                    return vec2u(0u);
                }
            }
        }
    }
    let first = atom_index[2u * b];
    return vec2u(first, first + atom_index[2u * b + 1u]);
}
