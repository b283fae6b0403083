// Uniform grid built on the GPU by a counting sort (used for atoms, cells ≥ h_a / 2, and for surface
// particles, cells ≥ h_p). Stages, in order:
//   cs_bounds   bounding box: a tree reduction per workgroup, then order-preserving integer
//               atomics across workgroups; and the cap + 1 cell counts zeroed (its threads are
//               the more of points and cells), inside the build's compute pass (a clear_buffer
//               would end the shared pass, a break that costs the GPU ~12 µs);
//   cs_setup    one thread: origin, cell size (≥ radius, grown until the grid fits `cap` cells),
//               dims; resets the bounds for the next build;
//   cs_count    per point: its cell, and its rank in the cell from atomicAdd;
//   (scan.wgsl: exclusive prefix sum of the counts = cell starts)
//   cs_scatter  per point: scratch[start + rank] = point (atomic ranks: any order in a cell);
//   cs_rank     per point: its stable rank = the number of points of its cell with a smaller
//               index (a scan of the cell's scratch slots), and at slot start + stable rank the
//               point (`sorted`), its position (`sorted_pos`, w = its index as bits) and, where
//               B.with_vel, its velocity (`sorted_vel`), so the order is deterministic and
//               equals a stable CPU counting sort.
#import params
#import grid

struct BuildParams {
    n: u32,
    cap: u32,
    radius: f32,
    with_vel: u32,
}

@group(0) @binding(0) var<uniform> B: BuildParams;
@group(0) @binding(1) var<storage, read> points: array<vec4f>;
@group(0) @binding(2) var<storage, read_write> info: GridInfo;
@group(0) @binding(3) var<storage, read_write> bounds: array<atomic<u32>, 6>;
@group(0) @binding(4) var<storage, read_write> cells: array<atomic<u32>>;
@group(0) @binding(5) var<storage, read_write> cell_rank: array<vec2u>;
@group(0) @binding(6) var<storage, read_write> sorted: array<u32>;
@group(0) @binding(7) var<storage, read_write> sorted_pos: array<vec4f>;
@group(0) @binding(8) var<storage, read> vel_in: array<vec4f>;
@group(0) @binding(9) var<storage, read_write> sorted_vel: array<vec4f>;
@group(0) @binding(10) var<storage, read_write> scratch: array<u32>;

var<workgroup> wlo: array<vec3f, 256>;
var<workgroup> whi: array<vec3f, 256>;

fn order_key(f: f32) -> u32 {
    let b = bitcast<u32>(f);
    return select(b | 0x80000000u, ~b, (b & 0x80000000u) != 0u);
}

fn order_value(k: u32) -> f32 {
    return bitcast<f32>(select(~k, k & 0x7fffffffu, (k & 0x80000000u) != 0u));
}

@compute @workgroup_size(256)
fn cs_bounds(th: Thread) {
    let i = thread_id(th);
    if (i <= B.cap) {
        atomicStore(&cells[i], 0u);
    }
    // The workgroups past the points only clear (a workgroup-uniform test: from its first
    // thread's index).
    if (linear_id(th.wid, th.nwg, 0u) >= B.n) {
        return;
    }
    // Tree reduction in workgroup memory, then one global atomic per axis and workgroup.
    var lo = vec3f(3.0e38);
    var hi = vec3f(-3.0e38);
    if (i < B.n) {
        let p = points[i].xyz;
        if (is_finite3(p)) {
            lo = p;
            hi = p;
        }
    }
    wlo[th.lid] = lo;
    whi[th.lid] = hi;
    workgroupBarrier();
    for (var off = 128u; off > 0u; off >>= 1u) {
        if (th.lid < off) {
            wlo[th.lid] = min(wlo[th.lid], wlo[th.lid + off]);
            whi[th.lid] = max(whi[th.lid], whi[th.lid + off]);
        }
        workgroupBarrier();
    }
    if (th.lid < 3u) {
        let v = wlo[0][th.lid];
        if (v < 3.0e38) {
            atomicMin(&bounds[th.lid], order_key(v));
        }
    } else if (th.lid < 6u) {
        let v = whi[0][th.lid - 3u];
        if (v > -3.0e38) {
            atomicMax(&bounds[th.lid], order_key(v));
        }
    }
}

@compute @workgroup_size(1)
fn cs_setup() {
    var lo = vec3f(0.0);
    var hi = vec3f(0.0);
    if (atomicLoad(&bounds[0]) <= atomicLoad(&bounds[3])) {
        lo = vec3f(order_value(atomicLoad(&bounds[0])), order_value(atomicLoad(&bounds[1])),
                   order_value(atomicLoad(&bounds[2])));
        hi = vec3f(order_value(atomicLoad(&bounds[3])), order_value(atomicLoad(&bounds[4])),
                   order_value(atomicLoad(&bounds[5])));
    }
    var cell = B.radius;
    var dims = vec3u(1u);
    for (var it = 0; it < 64; it++) {
        let d = floor((hi - lo) / cell) + vec3f(1.0);
        if (d.x * d.y * d.z <= f32(B.cap)) {
            dims = vec3u(d);
            break;
        }
        cell *= 1.2599211;
    }
    info.origin = lo;
    info.cell = cell;
    info.dims = dims;
    info.ncells = dims.x * dims.y * dims.z;
    info.hi = hi;
    info.inv_cell = 1.0 / cell;
    for (var a = 0u; a < 3u; a++) {
        atomicStore(&bounds[a], 0xffffffffu);
        atomicStore(&bounds[3u + a], 0u);
    }
}

fn point_cell(p: vec3f) -> u32 {
    if (!is_finite3(p)) {
        return 0u;
    }
    let g = info;
    return cell_index(g, clamp_cell(g, cell_of(g, p)));
}

@compute @workgroup_size(256)
fn cs_count(th: Thread) {
    let i = thread_id(th);
    if (i >= B.n) { return; }
    let c = point_cell(points[i].xyz);
    cell_rank[i] = vec2u(c, atomicAdd(&cells[c], 1u));
}

@compute @workgroup_size(256)
fn cs_scatter(th: Thread) {
    let i = thread_id(th);
    if (i >= B.n) { return; }
    let cr = cell_rank[i];
    scratch[atomicLoad(&cells[cr.x]) + cr.y] = i;
}

@compute @workgroup_size(256)
fn cs_rank(th: Thread) {
    let i = thread_id(th);
    if (i >= B.n) { return; }
    let c = cell_rank[i].x;
    let s = atomicLoad(&cells[c]);
    let e = atomicLoad(&cells[c + 1u]);
    var r = 0u;
    for (var k = s; k < e; k++) {
        r += select(0u, 1u, scratch[k] < i);
    }
    let slot = s + r;
    sorted[slot] = i;
    sorted_pos[slot] = vec4f(points[i].xyz, bitcast<f32>(i));
    if (B.with_vel != 0u) {
        sorted_vel[slot] = vel_in[i];
    }
}
