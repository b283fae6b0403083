// GPU marching cubes of F (the baseline of §7.1), in the stages of render/mc.rs:
//   cs_setup     one thread: the vertex grid over the atoms' bounds grown by h_a (F = 0 beyond),
//                M.res cells along the longest axis, from the atom grid's GridInfo (GPU-built);
//   cs_field     per grid vertex: F (common/field.wgsl over the atom grid);
//   cs_classify  per cell: its case (bit k = corner k inside, F > iso; metasurf-core's corner
//                order) and the case's triangle count; cells past the grid count 0;
//   (scan.wgsl: exclusive prefix sum of the counts = each cell's first triangle)
//   cs_generate  per cell with triangles: vertices interpolated linearly along the cut edges
//                (from the edge's first corner, as marching_cubes::polygonise does), normals
//                −∇F / |∇F| evaluated at each vertex; at most M.cap_tris triangles are written;
//   cs_args      one thread: the indirect draw's vertex count, and the total for read-back.
#import params
#import grid
#import atoms
#import field

struct McParams {
    res: u32,
    cap_cells: u32,
    cap_tris: u32,
    _pad: u32,
}

@group(0) @binding(0) var<uniform> P: SimParams;
@group(0) @binding(1) var<uniform> M: McParams;
@group(0) @binding(2) var<storage, read_write> info: GridInfo;   // dims = vertices per axis
@group(0) @binding(3) var<storage, read_write> values: array<f32>;
@group(0) @binding(4) var<storage, read_write> counts: array<u32>;  // cap_cells + 1
@group(0) @binding(5) var<storage, read> cases: array<i32>;        // 256 × 16 edge indices
@group(0) @binding(6) var<storage, read_write> verts: array<vec4f>; // (position, normal) pairs
@group(0) @binding(7) var<storage, read_write> args: array<u32>;    // draw args, then the total

const CORNER: array<vec3u, 8> = array<vec3u, 8>(
    vec3u(0u, 0u, 0u), vec3u(1u, 0u, 0u), vec3u(1u, 1u, 0u), vec3u(0u, 1u, 0u),
    vec3u(0u, 0u, 1u), vec3u(1u, 0u, 1u), vec3u(1u, 1u, 1u), vec3u(0u, 1u, 1u));
const EDGE: array<vec2u, 12> = array<vec2u, 12>(
    vec2u(0u, 1u), vec2u(1u, 2u), vec2u(3u, 2u), vec2u(0u, 3u), vec2u(4u, 5u), vec2u(5u, 6u),
    vec2u(7u, 6u), vec2u(4u, 7u), vec2u(0u, 4u), vec2u(1u, 5u), vec2u(2u, 6u), vec2u(3u, 7u));

@compute @workgroup_size(1)
fn cs_setup() {
    var lo = atom_info.origin - vec3f(P.h_a);
    let ext = atom_info.hi + vec3f(P.h_a) - lo;
    let cell = max(max(ext.x, ext.y), max(ext.z, 1e-20)) / f32(M.res);
    var dims = min(vec3u(ceil(ext / cell)), vec3u(M.res)) + vec3u(1u);
    if (P.m == 0u) {
        dims = vec3u(1u);
    }
    let cells = dims - vec3u(1u);
    info = GridInfo(lo, cell, dims, cells.x * cells.y * cells.z, lo + vec3f(dims - vec3u(1u)) * cell,
                    1.0 / cell);
}

fn vertex_index(v: vec3u) -> u32 {
    return v.x + info.dims.x * (v.y + info.dims.y * v.z);
}

fn vertex_pos(v: vec3u) -> vec3f {
    return info.origin + vec3f(v) * info.cell;
}

@compute @workgroup_size(256)
fn cs_field(th: Thread) {
    let q = thread_id(th);
    let d = info.dims;
    if (q >= d.x * d.y * d.z) { return; }
    let v = vec3u(q % d.x, (q / d.x) % d.y, q / (d.x * d.y));
    values[q] = field_value(vertex_pos(v));
}

fn cell_coords(c: u32) -> vec3u {
    let d = info.dims - vec3u(1u);
    return vec3u(c % d.x, (c / d.x) % d.y, c / (d.x * d.y));
}

fn cell_case(base: vec3u) -> u32 {
    var cube = 0u;
    for (var k = 0u; k < 8u; k++) {
        if (values[vertex_index(base + CORNER[k])] > P.iso) {
            cube |= 1u << k;
        }
    }
    return cube;
}

fn case_triangles(cube: u32) -> u32 {
    var n = 0u;
    while (n < 5u && cases[cube * 16u + 3u * n] >= 0) {
        n++;
    }
    return n;
}

@compute @workgroup_size(256)
fn cs_classify(th: Thread) {
    let c = thread_id(th);
    if (c > M.cap_cells) { return; }
    if (c >= info.ncells) {
        counts[c] = 0u;  // includes the sentinel counts[cap_cells]: the scan makes it the total
        return;
    }
    counts[c] = case_triangles(cell_case(cell_coords(c)));
}

@compute @workgroup_size(256)
fn cs_generate(th: Thread) {
    let c = thread_id(th);
    if (c >= info.ncells) { return; }
    let first = counts[c];
    let n = counts[c + 1u] - first;
    if (n == 0u) { return; }
    let base = cell_coords(c);
    let cube = cell_case(base);
    for (var t = 0u; t < n; t++) {
        let slot = first + t;
        if (slot >= M.cap_tris) { return; }
        for (var k = 0u; k < 3u; k++) {
            let e = EDGE[u32(cases[cube * 16u + 3u * t + k])];
            let ia = base + CORNER[e.x];
            let ib = base + CORNER[e.y];
            let fa = values[vertex_index(ia)];
            let fb = values[vertex_index(ib)];
            let s = (P.iso - fa) / (fb - fa);
            let pa = vertex_pos(ia);
            let x = pa + (vertex_pos(ib) - pa) * s;
            let g = field_value_grad(x).yzw;
            let out = 2u * (3u * slot + k);
            verts[out] = vec4f(x, 1.0);
            verts[out + 1u] = vec4f(-g / max(length(g), 1e-20), 0.0);
        }
    }
}

@compute @workgroup_size(1)
fn cs_args() {
    let total = counts[M.cap_cells];
    args[0] = 3u * min(total, M.cap_tris);
    args[1] = 1u;
    args[2] = 0u;
    args[3] = 0u;
    args[4] = total;
}
