// Cell arithmetic shared by the grids and the hashes.
fn cell_of(info: GridInfo, x: vec3f) -> vec3i {
    return vec3i(floor((x - info.origin) * info.inv_cell));
}

fn clamp_cell(info: GridInfo, c: vec3i) -> vec3i {
    return clamp(c, vec3i(0), vec3i(info.dims) - vec3i(1));
}

fn cell_index(info: GridInfo, c: vec3i) -> u32 {
    let u = vec3u(c);
    return u.x + info.dims.x * (u.y + info.dims.y * u.z);
}

// H of Eq. 4 with i32 arithmetic (exact while |11113 cx + 12979 cy + 13513 cz| < 2³¹).
fn hash_cell(info: GridInfo, c: vec3i) -> u32 {
    let b = i32(info.dims.x);
    let v = 11113 * c.x + 12979 * c.y + 13513 * c.z;
    return u32(((v % b) + b) % b);
}

// Squared distance from x to the box of cell c.
fn cell_dist2(info: GridInfo, c: vec3i, x: vec3f) -> f32 {
    let lo = vec3f(c) * info.cell + info.origin;
    let hi = lo + vec3f(info.cell);
    let d = clamp(x, lo, hi) - x;
    return dot(d, d);
}
