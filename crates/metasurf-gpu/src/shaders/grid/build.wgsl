// Uniform grid built on the GPU by a counting sort (used for atoms, cells ≥ h_a / 2, and for
// surface particles, cells ≥ h_p). Stages, in order:
//   cs_bounds   bounding box: a tree reduction per workgroup, then order-preserving integer
//               atomics across workgroups; and the cell counts that the last build wrote
//               zeroed (its threads stride over them; those past them are zero already), inside
//               the build's compute pass (a clear_buffer would end the shared pass, a break that
//               costs the GPU ~12 µs);
//   cs_setup    one thread: the grid of the bounds (`grid_of_bounds`: origin, cell size ≥
//               radius, grown until the grid fits `cap` cells, dims) and the scan's lengths and
//               dispatch sizes for its ncells + 1 cells (`scan_args`); resets the bounds for the
//               next build. (A version where every thread of cs_count worked the grid out
//               itself, saving this dispatch, made the particle grid at 1M particles slower on
//               an H200, 0.20 → 0.25 ms, 2026-12-24; six atomic loads of the same words per
//               thread the likely cause.)
//   cs_count    per point: its cell, and its rank in the cell from atomicAdd; thread 0 notes
//               the cells that the build writes (ncells + 1), for the next build to zero;
//   (scan.wgsl, dispatched indirectly: exclusive prefix sum of the ncells + 1 counts, not of the
//               cap + 1 that the buffer holds = cell starts)
//   cs_scatter  per point: scratch[start + rank] = point (atomic ranks: any order in a cell);
//   cs_rank     per point: its stable rank = the number of points of its cell with a smaller
//               index (a scan of the cell's scratch slots), and at slot start + stable rank the
//               point (`sorted`), its position (`sorted_pos`, w = its index as bits) and, where
//               B.with_vel, its velocity (`sorted_vel`), so the order is deterministic and
//               equals a stable CPU counting sort.
// The builds of the bounds alone (GridBuild::encode_bounds) run cs_bounds and cs_setup.
#import params
#import grid

struct BuildParams {
    n: u32,
    cap: u32,
    radius: f32,
    with_vel: u32,
    levels: u32,     // the scan's levels: entries of scan_args
    _p0: u32,
    _p1: u32,
    _p2: u32,
}

@group(0) @binding(0) var<uniform> B: BuildParams;
@group(0) @binding(1) var<storage, read> points: array<vec4f>;
@group(0) @binding(2) var<storage, read_write> info: GridInfo;
// [0, 6): the bounds' order keys (min, max); [6]: the cells the last full build wrote (ncells
// + 1), which the next zeroes.
@group(0) @binding(3) var<storage, read_write> bounds: array<atomic<u32>, 8>;
@group(0) @binding(4) var<storage, read_write> cells: array<atomic<u32>>;
@group(0) @binding(5) var<storage, read_write> cell_rank: array<vec2u>;
@group(0) @binding(6) var<storage, read_write> sorted: array<u32>;
@group(0) @binding(7) var<storage, read_write> sorted_pos: array<vec4f>;
@group(0) @binding(8) var<storage, read> vel_in: array<vec4f>;
@group(0) @binding(9) var<storage, read_write> sorted_vel: array<vec4f>;
@group(0) @binding(10) var<storage, read_write> scratch: array<u32>;
// Per scan level k: [k] its blocks' dispatch (workgroups x, y, z) and its length in w
// (scan.wgsl reads it); [levels + k] the dispatch that adds the level's offsets back (k below
// the top).
@group(0) @binding(11) var<storage, read_write> scan_args: array<vec4u>;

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
    let written = min(atomicLoad(&bounds[6]), B.cap + 1u);
    let stride = th.nwg.x * th.nwg.y * WG;
    for (var c = i; c < written; c += stride) {
        atomicStore(&cells[c], 0u);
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

// The grid of the bounds: origin, cell (≥ radius, grown until the grid fits `cap` cells), dims.
fn grid_of_bounds() -> GridInfo {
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
    var g: GridInfo;
    g.origin = lo;
    g.cell = cell;
    g.dims = dims;
    g.ncells = dims.x * dims.y * dims.z;
    g.hi = hi;
    g.inv_cell = 1.0 / cell;
    return g;
}

fn reset_bounds() {
    for (var a = 0u; a < 3u; a++) {
        atomicStore(&bounds[a], 0xffffffffu);
        atomicStore(&bounds[3u + a], 0u);
    }
}

// Workgroups for `blocks` scan blocks, split over x and y past 65535 as device/pipeline.rs's
// `groups` splits a dispatch.
fn scan_groups(blocks: u32) -> vec3u {
    if (blocks <= 65535u) {
        return vec3u(blocks, 1u, 1u);
    }
    let y = (blocks + 65534u) / 65535u;
    return vec3u((blocks + y - 1u) / y, y, 1u);
}

@compute @workgroup_size(1)
fn cs_setup() {
    let g = grid_of_bounds();
    info = g;
    // The scan over the ncells + 1 counts: each level's length and workgroups (one per
    // SCAN_BLOCK elements); the next build zeroes what this one writes. A level above one
    // that fits one block has nothing to do, nor has the add below it: their dispatches get
    // no workgroups.
    var len = g.ncells + 1u;
    for (var k = 0u; k < B.levels; k++) {
        let blocks = max((len + SCAN_BLOCK - 1u) / SCAN_BLOCK, 1u);
        let live = k == 0u || len > 1u;
        scan_args[k] = vec4u(select(vec3u(0u, 1u, 1u), scan_groups(blocks), live), len);
        if (k > 0u) {
            scan_args[B.levels + k - 1u] =
                vec4u(select(vec3u(0u, 1u, 1u), scan_args[k - 1u].xyz, live), 0u);
        }
        len = blocks;
    }
    reset_bounds();
}

fn point_cell(g: GridInfo, p: vec3f) -> u32 {
    if (!is_finite3(p)) {
        return 0u;
    }
    return cell_index(g, clamp_cell(g, cell_of(g, p)));
}

@compute @workgroup_size(256)
fn cs_count(th: Thread) {
    let i = thread_id(th);
    let g = info;
    if (i == 0u) {
        atomicStore(&bounds[6], g.ncells + 1u);
    }
    if (i >= B.n) { return; }
    let c = point_cell(g, points[i].xyz);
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
