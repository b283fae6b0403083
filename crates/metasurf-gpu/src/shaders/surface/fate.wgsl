// The fate pass (not in the chapter), as metasurf_core::surface::fate: particles split where the
// sampling is thin, die where it is dense or where they are trapped off the surface, and atoms'
// probes seed particles on surface that has none near. Entry points, in order (surface/fate.rs):
// cs_flags, cs_spare, cs_split (per particle), cs_probe, cs_project, cs_seed (per atom), the prefix sum of `offsets`
// (grid/scan.wgsl), cs_holes, cs_move, cs_children (per particle), cs_seeds (per atom),
// cs_finish (one thread).
// `offsets` holds one flag per slot, deaths [0, cap), children [cap, 2 cap) (both by particle
// index), seeds [2 cap, 2 cap + atoms), then a zero; after the scan each flag's exclusive sum is
// its rank and offsets[cap] the deaths D. The compaction is in place, as on the CPU: the
// survivors at or past n − D move into the dead slots below it (both ranked by the scan), then
// the children and seeds are appended. So the pass moves data in proportion to the deaths and
// births, and the particles come out in the CPU twin's order. The particle grid must be built
// over the current positions: the spares, the children's room and the probes test against it.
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
    seed_reach: f32,  // (FATE_SEED_RADIUS + fate::CHILD_REACH) · spacing: the seeds' test's reach
    fate_index: u32,  // fate passes so far
    die_above: f32,   // FATE_DIE_ABOVE
    off_surface: f32, // FATE_OFF_SURFACE (units of h_a)
    probe_every: u32, // FATE_PROBE_EVERY
    clearance: f32,   // FATE_CHILD_CLEARANCE · spacing: a child's room
    seed_radius: f32, // FATE_SEED_RADIUS · spacing: a probe seeds where no particle is nearer
    child_distance: f32, // FATE_CHILD_DISTANCE · spacing: a child's distance from its parent
    estimate_radius: f32, // FATE_PROBE_ESTIMATE · seed radius: a probe's first estimate covered
    seed_cell: f32,   // fate::seed_cell: the probe table's cells, one seed each a pass
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> P: SimParams;
@group(0) @binding(1) var<uniform> F: FateParams;
@group(0) @binding(2) var<storage, read> pinfo: GridInfo;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read> sorted_pos: array<vec4f>;
@group(0) @binding(5) var<storage, read> atoms_in: array<vec4f>;
@group(0) @binding(6) var<storage, read_write> pos: array<vec4f>;
@group(0) @binding(7) var<storage, read_write> normal: array<vec4f>;
@group(0) @binding(8) var<storage, read_write> force_sigma: array<vec4f>;
@group(0) @binding(9) var<storage, read_write> d_rep: array<vec4f>;
@group(0) @binding(10) var<storage, read_write> vel: array<vec4f>;
@group(0) @binding(11) var<storage, read_write> target_pos: array<vec4f>;
@group(0) @binding(12) var<storage, read_write> distance: array<f32>;
@group(0) @binding(13) var<storage, read_write> timer: array<f32>;
// Per particle: 0 stay, 1 dies (dense), 2 dies (trapped), 3 splits, 4 found dense but spared
// (stays; cs_spare).
@group(0) @binding(14) var<storage, read_write> code: array<u32>;
// A child's position and σ, and its normal and curvature (its parent's, read before the moves).
@group(0) @binding(15) var<storage, read_write> child: array<vec4f>;
@group(0) @binding(16) var<storage, read_write> child_normal: array<vec4f>;
// Per atom: the probe point, w = 1 where it is kept (converged, near the atom, uncovered).
@group(0) @binding(17) var<storage, read_write> probe: array<vec4f>;
@group(0) @binding(18) var<storage, read_write> table: array<atomic<u32>>;
@group(0) @binding(19) var<storage, read_write> offsets: array<u32>;
// The dead slots below n − D, by rank.
@group(0) @binding(20) var<storage, read_write> holes: array<u32>;
// [split, seeded, died dense, died trapped, dropped, crowded, spared] summed over all steps.
@group(0) @binding(21) var<storage, read_write> fstats: array<atomic<u32>, 8>;
// [0]: the particle count after the pass.
@group(0) @binding(22) var<storage, read_write> count: array<u32>;
// Work lists (their order depends on the scheduling, their results do not): [0] split
// candidates, [1] probes to project, then the candidates' particle indices [2, 2 + cap), then
// the probes' atom indices [2 + cap, 2 + cap + atoms).
@group(0) @binding(23) var<storage, read_write> lists: array<atomic<u32>>;
// The choice among children too near each other (metasurf_core::surface::fate::apart), per
// particle in two halves [0, cap) and [cap, 2 cap) that the rounds read and write in turn:
// 0 no child (or dropped), 1 undecided, 2 placed. The children with room are linked per cell
// (of side h_p) from `table` (index + 1, 0 ends) through `holes` (free until cs_holes).
@group(0) @binding(24) var<storage, read_write> cstate: array<u32>;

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

// The probe table zeroed, and the work lists' two counts, inside the shared compute pass (a
// clear_buffer would end it, and each such break costs the GPU about 12 µs: docs/BENCHMARKS.md,
// "What a dispatch costs the CPU"); cs_clear_table the table alone, between the rooms and the
// probes.
@compute @workgroup_size(256)
fn cs_clear(th: Thread) {
    let i = thread_id(th);
    if (i < F.table_len) { atomicStore(&table[i], 0u); }
    if (i < 2u) { atomicStore(&lists[i], 0u); }
}

@compute @workgroup_size(256)
fn cs_clear_table(th: Thread) {
    let i = thread_id(th);
    if (i < F.table_len) { atomicStore(&table[i], 0u); }
}

// Taken in the particle grid's cell order (fate.grid was built over these positions just
// before): thread k evaluates the field at the particle of slot k, so that a warp's threads
// read the same atom cells, as constrain's `order` has them; past the count, thread k is slot
// k (sorted_pos is a permutation of the live particles).
@compute @workgroup_size(256)
fn cs_flags(th: Thread) {
    let k = thread_id(th);
    if (k >= F.cap) { return; }
    var i = k;
    var x = vec3f(0.0);
    if (k < P.n) {
        let q = sorted_pos[k];
        i = bitcast<u32>(q.w);
        x = q.xyz;
    }
    var c = 0u;
    if (k < P.n) {
        // The distance to the surface of the atoms now (metasurf_core::surface::fate::
        // fate_distance): first-order, or past the limit the projection's length where it
        // converges; infinite on a plateau the projection leaves or where x is not finite.
        var d = inf_f32();
        if (is_finite3(x)) {
            let fg = field_value_grad(x);
            d = surface_distance_from(fg.x - P.iso, length(fg.yzw));
            if (!(d <= F.off_surface * P.h_a)) {
                let y = project(x, P.proj_max_step, P.proj_tol);
                if (y.w > 0.5 && is_finite3(y.xyz)) {
                    d = length(y.xyz - x);
                }
            }
        }
        if (!(d <= F.off_surface * P.h_a)) {
            c = 2u;
        } else {
            let r = force_sigma[i].w / F.sigma_even;
            let u = rng_uniform(P.seed ^ STREAM_FATE, i, P.step);
            if (r > F.die_above && u < F.rate_dt * (r - F.die_above)) {
                c = 1u;
            } else if (d <= P.rescue_dist && r < F.split_below
                && u < F.rate_dt * (F.split_below - r)) {
                // A candidate: cs_split projects its child (and makes it code 3).
                let j = atomicAdd(&lists[0], 1u);
                atomicStore(&lists[2u + j], i);
            }
        }
        if (c == 1u || c == 2u) {
            atomicAdd(&fstats[1u + c], 1u);
        }
        code[i] = c;
    }
    offsets[i] = select(0u, 1u, c == 1u || c == 2u);
    offsets[F.cap + i] = 0u;
    cstate[i] = 0u;
    cstate[F.cap + i] = 0u;
}

// Whether the particle grid (over the current positions) holds a particle other than `skip`
// within h of x, found in the cells within `reach`. Modes: ANY_KEPT, one not found dying by
// cs_flags (codes 1 and 2; 4 is a 1 that cs_spare is sparing, which may be read either way);
// ANY_LIVING, one that does not die (codes 1 and 2 are final after cs_spare; cs_split only
// turns 0 into 3); ANY_LIVING_OR_CHILD, that, or the child placed this pass (code 3 after
// cs_room_done) of one within `reach` (fate::seed_covered).
const ANY_KEPT: u32 = 0u;
const ANY_LIVING: u32 = 1u;
const ANY_LIVING_OR_CHILD: u32 = 2u;
fn any_within(x: vec3f, h: f32, reach: f32, skip: u32, mode: u32) -> bool {
    let g = pinfo;
    let lo = clamp_cell(g, cell_of(g, x - vec3f(reach)));
    let hi = clamp_cell(g, cell_of(g, x + vec3f(reach)));
    for (var cz = lo.z; cz <= hi.z; cz++) {
        for (var cy = lo.y; cy <= hi.y; cy++) {
            let row = cell_index(g, vec3i(0, cy, cz));
            let a = cell_start[row + u32(lo.x)];
            let b = cell_start[row + u32(hi.x) + 1u];
            for (var s = a; s < b; s++) {
                let q = sorted_pos[s];
                let j = bitcast<u32>(q.w);
                let r = x - q.xyz;
                let c = code[j];
                let dies = c == 1u || c == 2u || (mode == ANY_KEPT && c == 4u);
                if (dot(r, r) < h * h && j != skip && !dies) {
                    return true;
                }
                if (mode == ANY_LIVING_OR_CHILD && dot(r, r) <= reach * reach && c == 3u) {
                    let c = child[j].xyz - x;
                    if (dot(c, c) < h * h) {
                        return true;
                    }
                }
            }
        }
    }
    return false;
}

// A child's room: no surviving particle but its parent i within the clearance of x.
fn crowded(i: u32, x: vec3f) -> bool {
    return any_within(x, F.clearance, F.clearance, i, ANY_LIVING);
}

// A dense death that would open a hole is spared (fate::spared): particle i stays where no
// particle but it that cs_flags did not find dying is within the seed radius of its site.
@compute @workgroup_size(256)
fn cs_spare(th: Thread) {
    let i = thread_id(th);
    if (i >= P.n || code[i] != 1u) { return; }
    if (!any_within(pos[i].xyz, F.seed_radius, F.seed_radius, i, ANY_KEPT)) {
        code[i] = 4u;
        offsets[i] = 0u;
        atomicSub(&fstats[2], 1u);
        atomicAdd(&fstats[6], 1u);
    }
}

// The split candidates' children, projected over the compacted list (so no thread waits on a
// neighbour's projection) where their start has room: a child where the projection converged
// and it still has room.
@compute @workgroup_size(256)
fn cs_split(th: Thread) {
    let j = spread_id(th);
    if (j >= atomicLoad(&lists[0])) { return; }
    let i = atomicLoad(&lists[2u + j]);
    // Crowded at its start: not projected (fate::child_of).
    let s = pos[i].xyz + split_direction(i) * F.child_distance;
    if (crowded(i, s)) {
        atomicAdd(&fstats[5], 1u);
        return;
    }
    let y = project(s, P.proj_max_step, P.proj_tol);
    if (y.w > 0.0 && is_finite3(y.xyz)) {
        if (crowded(i, y.xyz)) {
            atomicAdd(&fstats[5], 1u);
            return;
        }
        code[i] = 3u;
        offsets[F.cap + i] = 1u;
        child[i] = vec4f(y.xyz, force_sigma[i].w);
        child_normal[i] = normal[i];
        cstate[i] = 1u;
        holes[i] = atomicExchange(&table[slot_of(y.xyz)], i + 1u);
    }
}

// One round of the choice among children (see `cstate`), reading the half at `src` and
// writing the one at `dst`: an undecided child is placed once every child of a lower parent within
// the clearance is dropped, and dropped once one of them is placed.
fn room_round(j: u32, src: u32, dst: u32) {
    if (j >= atomicLoad(&lists[0])) { return; }
    let i = atomicLoad(&lists[2u + j]);
    var s = cstate[src + i];
    if (s == 1u) {
        let x = child[i].xyz;
        let h2 = F.clearance * F.clearance;
        let c = vec3i(floor(x / P.h_p));
        // The cells (of side h_p) that the clearance reaches: one each way unless h_p is small.
        let span = i32(ceil(F.clearance / P.h_p));
        var placed = false;
        var pending = false;
        for (var dz = -span; dz <= span; dz++) {
            for (var dy = -span; dy <= span; dy++) {
                for (var dx = -span; dx <= span; dx++) {
                    let q = vec3u(c + vec3i(dx, dy, dz));
                    let slot = pcg_hash(q.x ^ pcg_hash(q.y ^ pcg_hash(q.z))) & (F.table_len - 1u);
                    var k = atomicLoad(&table[slot]);
                    while (k != 0u) {
                        let o = k - 1u;
                        let r = child[o].xyz - x;
                        if (o < i && dot(r, r) < h2) {
                            placed = placed || cstate[src + o] == 2u;
                            pending = pending || cstate[src + o] == 1u;
                        }
                        k = holes[o];
                    }
                }
            }
        }
        if (placed) {
            s = 0u;
        } else if (!pending) {
            s = 2u;
        }
    }
    cstate[dst + i] = s;
}


@compute @workgroup_size(256)
fn cs_room_ab(th: Thread) {
    room_round(spread_id(th), 0u, F.cap);
}

@compute @workgroup_size(256)
fn cs_room_ba(th: Thread) {
    room_round(spread_id(th), F.cap, 0u);
}

// After the rounds (an even number, so the last wrote the first half): the children that were
// not placed are dropped and counted as crowded.
@compute @workgroup_size(256)
fn cs_room_done(th: Thread) {
    let j = spread_id(th);
    if (j >= atomicLoad(&lists[0])) { return; }
    let i = atomicLoad(&lists[2u + j]);
    if (code[i] == 3u && cstate[i] != 2u) {
        code[i] = 0u;
        offsets[F.cap + i] = 0u;
        atomicAdd(&fstats[5], 1u);
    }
}

fn slot_in(x: vec3f, cell: f32) -> u32 {
    let c = vec3u(vec3i(floor(x / cell)));
    return pcg_hash(c.x ^ pcg_hash(c.y ^ pcg_hash(c.z))) & (F.table_len - 1u);
}

// The children's cell links (cells of h_p, which room_round walks).
fn slot_of(x: vec3f) -> u32 {
    return slot_in(x, P.h_p);
}

// The probes' table: one seed a cell of F.seed_cell (fate::probe_slot with fate::seed_cell).
fn seed_slot(x: vec3f) -> u32 {
    return slot_in(x, F.seed_cell);
}

fn covered(x: vec3f, h: f32) -> bool {
    return any_within(x, h, h, 0xffffffffu, ANY_LIVING);
}

// Whether a seed at x would be covered (fate::seed_covered): a surviving particle within the
// seed radius of it, or the child placed this pass of one within the seeds' reach.
fn seed_covered(x: vec3f) -> bool {
    return any_within(x, F.seed_radius, F.seed_reach, 0xffffffffu, ANY_LIVING_OR_CHILD);
}

// Atom a's probe start point.
fn probe_start(a: u32) -> vec3f {
    let dir = unit_vector(rng_uniform(P.seed ^ STREAM_PROBE_U, a, P.step),
                          rng_uniform(P.seed ^ STREAM_PROBE_V, a, P.step));
    return atoms_in[a].xyz + dir * (0.5 * P.h_a);
}

// The cheap tests at the probe's start; the atoms that pass go on the list for cs_project.
@compute @workgroup_size(256)
fn cs_probe(th: Thread) {
    let a = thread_id(th);
    if (a >= F.m) { return; }
    probe[a] = vec4f(0.0);
    if ((a + F.fate_index) % F.probe_every != 0u) { return; }
    let x0 = probe_start(a);
    let fg = field_value_grad(x0);
    let delta = abs(fg.x - P.iso) / length(fg.yzw);
    // Out of reach, or surely covered (a particle within r − 2δ of the start, r the seed radius,
    // is within r of the surface point about δ away).
    let r = F.seed_radius;
    if (!(delta <= P.h_a) || (2.0 * delta < r && covered(x0, r - 2.0 * delta))) {
        return;
    }
    // Covered near the first estimate of its surface point (fate::first_estimate).
    if (covered(x0 + newton_step(fg, P.proj_max_step), F.estimate_radius)) {
        return;
    }
    let j = atomicAdd(&lists[1], 1u);
    atomicStore(&lists[2u + F.cap + j], a);
}

// The listed probes, projected: kept where converged near the atom and uncovered.
@compute @workgroup_size(256)
fn cs_project(th: Thread) {
    let j = spread_id(th);
    if (j >= atomicLoad(&lists[1])) { return; }
    let a = atomicLoad(&lists[2u + F.cap + j]);
    let y = project(probe_start(a), P.proj_max_step, P.proj_tol);
    let d = y.xyz - atoms_in[a].xyz;
    if (y.w > 0.0 && is_finite3(y.xyz) && dot(d, d) <= P.h_a * P.h_a && !seed_covered(y.xyz)) {
        probe[a] = vec4f(y.xyz, 1.0);
        atomicMax(&table[seed_slot(y.xyz)], a + 1u);
    }
}

@compute @workgroup_size(256)
fn cs_seed(th: Thread) {
    let a = thread_id(th);
    let base = 2u * F.cap;
    if (base + a >= F.slots) { return; }
    var seed = 0u;
    if (a < F.m && probe[a].w > 0.0 && atomicLoad(&table[seed_slot(probe[a].xyz)]) == a + 1u) {
        seed = 1u;
    }
    offsets[base + a] = seed;
    if (a == 0u) {
        offsets[F.slots] = 0u;
    }
}

// Copies particle i into slot o.
fn put(o: u32, i: u32) {
    pos[o] = pos[i];
    normal[o] = normal[i];
    force_sigma[o] = force_sigma[i];
    d_rep[o] = d_rep[i];
    vel[o] = vel[i];
    target_pos[o] = target_pos[i];
    distance[o] = distance[i];
    timer[o] = timer[i];
}

// A new particle at rest on the surface at x (its parent's normal and σ for a child).
fn put_new(o: u32, x: vec3f, nrm: vec4f, sigma: f32, t: f32) {
    pos[o] = vec4f(x, 0.0);
    normal[o] = nrm;
    force_sigma[o] = vec4f(0.0, 0.0, 0.0, sigma);
    d_rep[o] = vec4f(0.0);
    vel[o] = vec4f(0.0);
    target_pos[o] = vec4f(0.0);
    distance[o] = 0.0;
    timer[o] = t;
}

// Survivors after the pass (before births): n − D.
fn survivors() -> u32 {
    return P.n - offsets[F.cap];
}

// Children placed this pass, before the capacity.
fn children() -> u32 {
    return offsets[2u * F.cap] - offsets[F.cap];
}

@compute @workgroup_size(256)
fn cs_holes(th: Thread) {
    let i = thread_id(th);
    if (i >= survivors()) { return; }
    let c = code[i];
    if (c == 1u || c == 2u) {
        holes[offsets[i]] = i;
    }
}

// Survivors at or past n − D into the holes below it: sources and destinations are disjoint.
@compute @workgroup_size(256)
fn cs_move(th: Thread) {
    let i = thread_id(th);
    let ns = survivors();
    if (i < ns || i >= P.n) { return; }
    let c = code[i];
    if (c == 1u || c == 2u) { return; }
    let rank = (i - ns) - (offsets[i] - offsets[ns]);
    put(holes[rank], i);
}

@compute @workgroup_size(256)
fn cs_children(th: Thread) {
    let i = thread_id(th);
    if (i >= P.n || code[i] != 3u) { return; }
    let o = survivors() + offsets[F.cap + i] - offsets[F.cap];
    if (o < F.cap) {
        let t = P.disp_interval * rng_uniform(P.seed ^ STREAM_BIRTH_TIMER, i, P.step);
        put_new(o, child[i].xyz, child_normal[i], child[i].w, t);
    }
}

@compute @workgroup_size(256)
fn cs_seeds(th: Thread) {
    let a = thread_id(th);
    let k = 2u * F.cap + a;
    if (a >= F.m || offsets[k + 1u] == offsets[k]) { return; }
    let o = survivors() + children() + offsets[k] - offsets[2u * F.cap];
    if (o < F.cap) {
        let t = P.disp_interval * rng_uniform(P.seed ^ STREAM_BIRTH_TIMER, P.n + a, P.step);
        put_new(o, probe[a].xyz, vec4f(0.0), 0.0, t);
    }
}

// The new count and the births' counters.
@compute @workgroup_size(1)
fn cs_finish() {
    let ns = survivors();
    let s = children();
    let b = offsets[F.slots] - offsets[2u * F.cap];
    let total = ns + s + b;
    let n = min(total, F.cap);
    let placed_s = min(s, F.cap - ns);
    atomicAdd(&fstats[0], placed_s);
    atomicAdd(&fstats[1], n - ns - placed_s);
    atomicAdd(&fstats[4], total - n);
    count[0] = n;
}
