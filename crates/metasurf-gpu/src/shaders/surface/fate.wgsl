// The fate pass (not in the chapter), as metasurf_core::surface::fate: particles split where the
// sampling is thin, die where it is dense or where they are trapped off the surface, and atoms'
// probes seed particles on surface that has none near. Entry points, in order (surface/fate.rs):
// cs_flags (per particle), cs_probe and cs_seed (per atom), the prefix sum of `offsets`
// (grid/scan.wgsl), cs_scatter (per particle), cs_scatter_seeds (per atom), cs_finish (one thread).
// `offsets` holds one flag per slot, survivors [0, cap), children [cap, 2 cap) (both by position in
// the particle grid's cell order), seeds [2 cap, 2 cap + atoms), then a zero; after the scan each
// flag's exclusive sum is the new index and the last entry the total. The particle grid must be
// built over the current positions. Unlike the CPU twin, which keeps the particles' index order,
// the survivors (and children) come out in cell order, for memory locality in the later passes.
#import params
#import grid
#import rng
#import atoms
#import field

// gpu_data.rs: FateParams.
struct FateParams {
    cap: u32,         // particle capacity (the budget)
    m: u32,           // atoms this frame
    table_len: u32,   // probe table length, a power of two
    slots: u32,       // 2 cap + atom slots: the index of the total in `offsets`
    sigma_even: f32,  // σ of the even sampling at the spacing
    rate_dt: f32,     // FATE_RATE · Δt
    split_below: f32, // FATE_SPLIT_BELOW
    spacing: f32,     // a child's distance from its parent
    _p0: u32,
    die_above: f32,   // FATE_DIE_ABOVE
    off_surface: f32, // FATE_OFF_SURFACE (units of h_a)
    _p2: u32,
}

@group(0) @binding(0) var<uniform> P: SimParams;
@group(0) @binding(1) var<uniform> F: FateParams;
@group(0) @binding(2) var<storage, read> pinfo: GridInfo;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read> sorted_pos: array<vec4f>;
@group(0) @binding(5) var<storage, read> atoms_in: array<vec4f>;
@group(0) @binding(6) var<storage, read> pos: array<vec4f>;
@group(0) @binding(7) var<storage, read> normal: array<vec4f>;
@group(0) @binding(8) var<storage, read> force_sigma: array<vec4f>;
@group(0) @binding(9) var<storage, read> d_rep: array<vec4f>;
@group(0) @binding(10) var<storage, read> vel: array<vec4f>;
@group(0) @binding(11) var<storage, read> target_pos: array<vec4f>;
@group(0) @binding(12) var<storage, read> distance: array<f32>;
@group(0) @binding(13) var<storage, read> timer: array<f32>;
// Per particle: 0 stay, 1 dies (dense), 2 dies (trapped), 3 splits.
@group(0) @binding(14) var<storage, read_write> code: array<u32>;
@group(0) @binding(15) var<storage, read_write> child: array<vec4f>;
// Per atom: the probe point, w = 1 where it is kept (converged, near the atom, uncovered).
@group(0) @binding(16) var<storage, read_write> probe: array<vec4f>;
@group(0) @binding(17) var<storage, read_write> table: array<atomic<u32>>;
@group(0) @binding(18) var<storage, read_write> offsets: array<u32>;
@group(0) @binding(19) var<storage, read_write> out_pos: array<vec4f>;
@group(0) @binding(20) var<storage, read_write> out_normal: array<vec4f>;
@group(0) @binding(21) var<storage, read_write> out_force_sigma: array<vec4f>;
@group(0) @binding(22) var<storage, read_write> out_d_rep: array<vec4f>;
@group(0) @binding(23) var<storage, read_write> out_vel: array<vec4f>;
@group(0) @binding(24) var<storage, read_write> out_target: array<vec4f>;
@group(0) @binding(25) var<storage, read_write> out_distance: array<f32>;
@group(0) @binding(26) var<storage, read_write> out_timer: array<f32>;
// [split, seeded, died dense, died trapped, dropped] summed over all steps.
@group(0) @binding(27) var<storage, read_write> fstats: array<atomic<u32>, 8>;
// [0]: the particle count after the pass.
@group(0) @binding(28) var<storage, read_write> count: array<u32>;
// The particle grid's cell order (a permutation of 0..n): the order in which cs_flags and
// cs_scatter take particles, so neighbouring threads read neighbouring atoms and the survivors
// are stored in cell order, near their neighbours in memory.
@group(0) @binding(29) var<storage, read> order: array<u32>;

const STREAM_FATE: u32 = 5u;
const STREAM_SPLIT_ANGLE: u32 = 6u;
const STREAM_PROBE_U: u32 = 7u;
const STREAM_PROBE_V: u32 = 8u;
const STREAM_BIRTH_TIMER: u32 = 9u;

// The tangential part of the repulsion force (away from the neighbours), else a random tangent.
fn split_direction(i: u32) -> vec3f {
    let n = normal[i].xyz;
    let f = force_sigma[i].xyz;
    let t = f - n * dot(f, n);
    let lt = length(t);
    if (lt > 1e-3 * length(f) && lt > 0.0) {
        return t / lt;
    }
    var t1 = vec3f(1.0, 0.0, 0.0);
    var t2 = vec3f(0.0, 1.0, 0.0);
    if (dot(n, n) > 0.0) {
        t1 = tangent_frame_t1(n);
        t2 = tangent_frame_t2(n);
    }
    let a = 6.283185307179586 * rng_uniform(P.seed ^ STREAM_SPLIT_ANGLE, i, P.step);
    return t1 * cos(a) + t2 * sin(a);
}

@compute @workgroup_size(256)
fn cs_flags(th: Thread) {
    let k = thread_id(th);
    if (k >= F.cap) { return; }
    var c = 0u;
    var keep = 0u;
    var split = 0u;
    if (k < P.n) {
        let i = order[k];
        let x = pos[i].xyz;
        let fg = field_value_grad(x);
        let g = length(fg.yzw);
        if (!is_finite3(x) || !(g >= max(P.min_gradient, 1e-30)
            && abs(fg.x - P.iso) <= F.off_surface * P.h_a * g)) {
            c = 2u;
        } else {
            let r = force_sigma[i].w / F.sigma_even;
            let u = rng_uniform(P.seed ^ STREAM_FATE, i, P.step);
            if (r > F.die_above && u < F.rate_dt * (r - F.die_above)) {
                c = 1u;
            } else if (distance[i] <= P.rescue_dist && r < F.split_below
                && u < F.rate_dt * (F.split_below - r)) {
                let y = project(x + split_direction(i) * F.spacing, P.proj_max_step, P.proj_tol);
                if (y.w > 0.0 && is_finite3(y.xyz)) {
                    c = 3u;
                    child[i] = vec4f(y.xyz, 1.0);
                }
            }
        }
        keep = select(1u, 0u, c == 1u || c == 2u);
        split = select(0u, 1u, c == 3u);
        code[i] = c;
    }
    // Flags by position in the cell order.
    offsets[k] = keep;
    offsets[F.cap + k] = split;
}

fn slot_of(x: vec3f) -> u32 {
    let c = vec3u(vec3i(floor(x / P.h_p)));
    return pcg_hash(c.x ^ pcg_hash(c.y ^ pcg_hash(c.z))) & (F.table_len - 1u);
}

fn covered(x: vec3f, h: f32) -> bool {
    let g = pinfo;
    let lo = clamp_cell(g, cell_of(g, x - vec3f(h)));
    let hi = clamp_cell(g, cell_of(g, x + vec3f(h)));
    for (var cz = lo.z; cz <= hi.z; cz++) {
        for (var cy = lo.y; cy <= hi.y; cy++) {
            let row = cell_index(g, vec3i(0, cy, cz));
            let a = cell_start[row + u32(lo.x)];
            let b = cell_start[row + u32(hi.x) + 1u];
            for (var s = a; s < b; s++) {
                let r = x - sorted_pos[s].xyz;
                if (dot(r, r) < h * h) {
                    return true;
                }
            }
        }
    }
    return false;
}

@compute @workgroup_size(256)
fn cs_probe(th: Thread) {
    let a = thread_id(th);
    if (a >= F.m) { return; }
    probe[a] = vec4f(0.0);
    let atom = atoms_in[a].xyz;
    let dir = unit_vector(rng_uniform(P.seed ^ STREAM_PROBE_U, a, P.step),
                          rng_uniform(P.seed ^ STREAM_PROBE_V, a, P.step));
    let x0 = atom + dir * (0.5 * P.h_a);
    let fg = field_value_grad(x0);
    let delta = abs(fg.x - P.iso) / length(fg.yzw);
    // Out of reach, or surely covered (a particle within h_p − 2δ of the start is within h_p of
    // the surface point about δ away).
    if (!(delta <= P.h_a) || (2.0 * delta < P.h_p && covered(x0, P.h_p - 2.0 * delta))) {
        return;
    }
    let y = project(x0, P.proj_max_step, P.proj_tol);
    let d = y.xyz - atom;
    if (y.w > 0.0 && is_finite3(y.xyz) && dot(d, d) <= P.h_a * P.h_a && !covered(y.xyz, P.h_p)) {
        probe[a] = vec4f(y.xyz, 1.0);
        atomicMax(&table[slot_of(y.xyz)], a + 1u);
    }
}

@compute @workgroup_size(256)
fn cs_seed(th: Thread) {
    let a = thread_id(th);
    let base = 2u * F.cap;
    if (base + a >= F.slots) { return; }
    var seed = 0u;
    if (a < F.m && probe[a].w > 0.0 && atomicLoad(&table[slot_of(probe[a].xyz)]) == a + 1u) {
        seed = 1u;
    }
    offsets[base + a] = seed;
    if (a == 0u) {
        offsets[F.slots] = 0u;
    }
}

fn put(o: u32, i: u32) {
    out_pos[o] = pos[i];
    out_normal[o] = normal[i];
    out_force_sigma[o] = force_sigma[i];
    out_d_rep[o] = d_rep[i];
    out_vel[o] = vel[i];
    out_target[o] = target_pos[i];
    out_distance[o] = distance[i];
    out_timer[o] = timer[i];
}

// A new particle at rest on the surface at x (its parent's normal and σ for a child).
fn put_new(o: u32, x: vec3f, nrm: vec4f, sigma: f32, t: f32) {
    out_pos[o] = vec4f(x, 0.0);
    out_normal[o] = nrm;
    out_force_sigma[o] = vec4f(0.0, 0.0, 0.0, sigma);
    out_d_rep[o] = vec4f(0.0);
    out_vel[o] = vec4f(0.0);
    out_target[o] = vec4f(0.0);
    out_distance[o] = 0.0;
    out_timer[o] = t;
}

@compute @workgroup_size(256)
fn cs_scatter(th: Thread) {
    let k = thread_id(th);
    if (k >= P.n) { return; }
    let i = order[k];
    let c = code[i];
    if (c == 1u || c == 2u) {
        atomicAdd(&fstats[1u + c], 1u);
        return;
    }
    put(offsets[k], i);
    if (c == 3u) {
        let o = offsets[F.cap + k];
        if (o < F.cap) {
            let t = P.disp_interval * rng_uniform(P.seed ^ STREAM_BIRTH_TIMER, i, P.step);
            put_new(o, child[i].xyz, normal[i], force_sigma[i].w, t);
            atomicAdd(&fstats[0], 1u);
        } else {
            atomicAdd(&fstats[4], 1u);
        }
    }
}

@compute @workgroup_size(256)
fn cs_scatter_seeds(th: Thread) {
    let a = thread_id(th);
    let k = 2u * F.cap + a;
    if (a >= F.m || offsets[k + 1u] == offsets[k]) { return; }
    let o = offsets[k];
    if (o < F.cap) {
        let t = P.disp_interval * rng_uniform(P.seed ^ STREAM_BIRTH_TIMER, P.n + a, P.step);
        put_new(o, probe[a].xyz, vec4f(0.0), 0.0, t);
        atomicAdd(&fstats[1], 1u);
    } else {
        atomicAdd(&fstats[4], 1u);
    }
}

@compute @workgroup_size(1)
fn cs_finish() {
    count[0] = min(offsets[F.slots], F.cap);
}
