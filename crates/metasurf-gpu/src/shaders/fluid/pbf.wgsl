// Position-based fluids on the GPU, pass by pass as metasurf_core::source::pbf (see there for the
// equations and the choice of solver). One substep:
//   cs_predict  per atom (its own order): v += Δt a (gravity, nearest well), pred = x + Δt v,
//               clamped into the container;
//   (grid/build.wgsl over pred, cells ≥ h/2: sorted_pos = pred in cell order, w = the atom)
//   cs_neighbours_lambda per slot: cur = sorted_pos (the iterations run in cell order), the
//               slot's start position and atom id gathered into cell order (old_sorted,
//               ids_sorted); the slots within h at the grid's positions, listed once (the
//               reference's `neighbours` pass), so that the later gathers read ~33 neighbours
//               each instead of testing the ~84 candidate cells of the rows within h; and the
//               first iteration's ρ and λ, at those positions, as the search finds them;
//   iterations × (cs_lambda: ρ and λ per slot, but in the first, from cur into packed
//               (the slot's position with its λ in w); cs_delta: the Jacobi correction, from
//               packed into cur), so that δ gathers one vec4 per neighbour, not a position and
//               a λ from two buffers;
//   cs_update   per slot: v = (cur − x)/Δt plus XSPH, written to vel and pos (the old x of the
//               neighbours comes from old_sorted, so no thread reads pos here), the substep's
//               motion (cur − x)/Δt alone and its start x, for the surface (`motion`, `start`),
//               all at the slot, and ids = ids_sorted: the atoms leave the substep in its cell
//               order, so that the next substep's predict, grid build and update read and
//               write nearly in order (and no copy ends the substep's compute pass); its
//               thread 0 moves the fluid's clock on (the wells move with it).
// The neighbours of a slot are the slots within h of it at the grid's positions (sorted_pos),
// fixed for the substep as in the reference (`cs_neighbours_lambda`).
// Order: pos, vel, pred, start, motion and density hold the atoms in the last substep's cell
// order, not the atoms' own; ids[i] is the atom at position i (GpuFluid::read puts them back).
#import params
#import grid

struct FluidParams {
    n: u32,
    container: u32,  // 0 open, 1 box, 2 cylinder
    tensile_n: i32,
    wells: u32,
    dt: f32,
    h: f32,
    mass: f32,
    rest_density: f32,
    volume: f32,     // m / ρ0
    epsilon: f32,
    tensile: f32,    // k λ₁ of s_corr
    inv_w_dq: f32,
    xsph: f32,
    poly6: f32,      // 315 / (64 π h⁹)
    spiky: f32,      // 15 / (π h⁶)
    max_neighbours: u32,  // K: neighbour slots kept per atom
    gx: f32,
    gy: f32,
    gz: f32,
    top: f32,        // cylinder: its top (3e38 when open)
    lox: f32,        // box: min; cylinder: (centre x, bottom, centre z)
    loy: f32,
    loz: f32,
    radius: f32,     // cylinder
    hix: f32,        // box: max
    hiy: f32,
    hiz: f32,
    advance: f32,    // cs_advance: the fraction of dt that `start` moves on by
    dense_density: f32,  // cs_update: from here an atom counts for the dense top speed
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
    well: array<vec4f, 8>,  // per well: (centre, strength), (axis · amplitude, period)
}

@group(0) @binding(0) var<uniform> F: FluidParams;
@group(0) @binding(1) var<storage, read_write> pos: array<vec4f>;
@group(0) @binding(2) var<storage, read_write> vel: array<vec4f>;
@group(0) @binding(3) var<storage, read_write> pred: array<vec4f>;
@group(0) @binding(4) var<storage, read> grid_info: GridInfo;
@group(0) @binding(5) var<storage, read> cells: array<u32>;
@group(0) @binding(6) var<storage, read> sorted_pos: array<vec4f>;
// The iterations' positions (cs_delta writes them, cs_lambda and cs_update read them), and the
// same with each slot's λ in w (cs_lambda and cs_neighbours_lambda write it, cs_delta reads it).
@group(0) @binding(7) var<storage, read_write> cur: array<vec4f>;
@group(0) @binding(8) var<storage, read_write> packed: array<vec4f>;
@group(0) @binding(9) var<storage, read_write> lambda: array<f32>;
@group(0) @binding(10) var<storage, read_write> density: array<f32>;
@group(0) @binding(11) var<storage, read_write> clock: array<f32>;
@group(0) @binding(12) var<storage, read_write> motion: array<vec4f>;
// The neighbour lists of the substep (`cs_neighbours_lambda`): slot s's k-th neighbour at
// nbr[k · n + s] (k-major, so that a warp's reads of one k are contiguous), its count in
// nbr_count[s] (the true count: more than K would be lost, and the tests check it never is).
@group(0) @binding(13) var<storage, read_write> nbr: array<u32>;
@group(0) @binding(14) var<storage, read_write> nbr_count: array<u32>;
// The atoms at a substep's start (atoms' order), which the surface steps over.
@group(0) @binding(15) var<storage, read_write> start: array<vec4f>;
// The largest |motion| of the step so far (f32 bits; positive floats order as u32), for the
// live scene's surface substeps (read back a step late, without waiting): [0] the motion's,
// [1] the dense atoms', [2] the velocity's; [3] the deepest fluid (m, cs_depth).
@group(0) @binding(16) var<storage, read_write> top_speed: array<atomic<u32>>;

// The positions at the substep's start in cell order (cs_neighbours_lambda), so that cs_update reads each
// neighbour's from its slot, not scattered over the atoms' order.
@group(0) @binding(17) var<storage, read_write> old_sorted: array<vec4f>;
// The atom at each position of pos (the current order), and at each slot (cs_neighbours_lambda).
@group(0) @binding(18) var<storage, read_write> ids: array<u32>;
@group(0) @binding(19) var<storage, read_write> ids_sorted: array<u32>;

var<workgroup> wg_speed: atomic<u32>;
var<workgroup> wg_dense_speed: atomic<u32>;
var<workgroup> wg_vel_speed: atomic<u32>;

fn poly6_r2(r2: f32) -> f32 {
    let h2 = F.h * F.h;
    if (r2 >= h2) { return 0.0; }
    let d = h2 - r2;
    return F.poly6 * d * d * d;
}

fn spiky_gradient(r: vec3f) -> vec3f {
    let len = length(r);
    if (len >= F.h || len <= 0.0) { return vec3f(0.0); }
    let d = F.h - len;
    return r * (-3.0 * F.spiky * d * d / len);
}

// pbf::wall_fraction and its slope.
fn wall_fraction(s: f32) -> f32 {
    let a = clamp(s / F.h, 0.0, 1.0);
    let a2 = a * a;
    let g = a * (1.0 + a2 * (-4.0 / 3.0 + a2 * (6.0 / 5.0 + a2 * (-4.0 / 7.0 + a2 / 9.0))));
    return 315.0 / 256.0 * (128.0 / 315.0 - g);
}

fn wall_slope(s: f32) -> f32 {
    let a = clamp(s / F.h, 0.0, 1.0);
    let u = 1.0 - a * a;
    return -315.0 / (256.0 * F.h) * u * u * u * u;
}

struct Wall {
    phi: f32,
    grad: vec3f,
}

fn add_plane(w: ptr<function, Wall>, s: f32, n: vec3f) {
    if (s < F.h) {
        let t = max(s, 0.0);
        (*w).phi += wall_fraction(t);
        (*w).grad += n * wall_slope(t);
    }
}

// pbf::wall_density: the walls' density over ρ0 at x, and its gradient.
fn wall_density(x: vec3f) -> Wall {
    var w = Wall(0.0, vec3f(0.0));
    if (F.container == 1u) {
        let lo = vec3f(F.lox, F.loy, F.loz);
        let hi = vec3f(F.hix, F.hiy, F.hiz);
        for (var k = 0u; k < 3u; k++) {
            var e = vec3f(0.0);
            e[k] = 1.0;
            add_plane(&w, x[k] - lo[k], e);
            add_plane(&w, hi[k] - x[k], -e);
        }
    } else if (F.container == 2u) {
        add_plane(&w, x.y - F.loy, vec3f(0.0, 1.0, 0.0));
        if (F.top < 3.0e38) {
            add_plane(&w, F.top - x.y, vec3f(0.0, -1.0, 0.0));
        }
        let d = vec3f(x.x - F.lox, 0.0, x.z - F.loz);
        let r = length(d);
        if (r > 0.0) {
            add_plane(&w, F.radius - r, -d / r);
        }
    }
    return w;
}

// sph::resolve_walls for a position alone.
fn clamped(x: vec3f) -> vec3f {
    var p = x;
    if (F.container == 1u) {
        p = clamp(p, vec3f(F.lox, F.loy, F.loz), vec3f(F.hix, F.hiy, F.hiz));
    } else if (F.container == 2u) {
        p.y = clamp(p.y, F.loy, F.top);
        let c = vec3f(F.lox, p.y, F.loz);
        let d = p - c;
        let r = length(d);
        if (r > F.radius) {
            p = c + d / r * F.radius;
        }
    }
    return p;
}

fn acceleration(x: vec3f) -> vec3f {
    var a = vec3f(F.gx, F.gy, F.gz);
    var best = 3.0e38;
    var pull = vec3f(0.0);
    let t = clock[0];
    for (var k = 0u; k < F.wells; k++) {
        let c0 = F.well[2u * k];
        let c1 = F.well[2u * k + 1u];
        let s = sin(3.14159265358979 * t / c1.w);
        let c = c0.xyz + c1.xyz * (s * s);
        let d = length(x - c);
        if (d < best) {
            best = d;
            pull = -(x - c) * c0.w;
        }
    }
    return a + pull;
}

@compute @workgroup_size(256)
fn cs_predict(th: Thread) {
    let i = thread_id(th);
    if (i >= F.n) { return; }
    let x = pos[i].xyz;
    let v = vel[i].xyz + acceleration(x) * F.dt;
    vel[i] = vec4f(v, 0.0);
    pred[i] = vec4f(clamped(x + v * F.dt), 0.0);
}


// The neighbours of slot s: a cursor over the cell rows (y, z) of cells around its grid
// position, yielding each slot t ≠ s within h of it there (`next_neighbour`). A row farther
// than h from it in y and z is passed over, and of the others only the cells within
// √(h² − d²) in x are read (d the row's distance in y and z): 84 cells of h/2 on average
// instead of the 125 of the 5 × 5 rows of 5 (the sphere of radius h holds 33.5 of them), the
// same neighbours in the same order.
struct Cursor {
    s: u32,
    p0: vec3f,
    lo: vec3i,
    hi: vec3i,
    cy: i32,
    cz: i32,
    next: u32,  // the row's next candidate
    end: u32,   // the row's end
    t: u32,     // the neighbour found last
}

// The candidates of row (cy, cz): its cells that can hold a slot within h (none when the row
// is farther than h). The reach is widened by a part in 10⁴ so that no rounding loses one.
fn row_start(c: ptr<function, Cursor>) {
    let o = grid_info.origin;
    // The row's distance in y and z: its cell 0's from the point moved to x = origin.x.
    let d2 = cell_dist2(grid_info, vec3i(0, (*c).cy, (*c).cz), vec3f(o.x, (*c).p0.yz));
    let reach2 = F.h * F.h * 1.0002 - d2;
    if (reach2 < 0.0) {
        (*c).next = 0u;
        (*c).end = 0u;
        return;
    }
    let dx = sqrt(reach2);
    let lx = max(cell_of(grid_info, (*c).p0 - vec3f(dx, 0.0, 0.0)).x, (*c).lo.x);
    let hx = min(cell_of(grid_info, (*c).p0 + vec3f(dx, 0.0, 0.0)).x, (*c).hi.x);
    (*c).next = cells[cell_index(grid_info, vec3i(lx, (*c).cy, (*c).cz))];
    (*c).end = cells[cell_index(grid_info, vec3i(hx, (*c).cy, (*c).cz)) + 1u];
}

fn neighbours_of(s: u32) -> Cursor {
    let p0 = sorted_pos[s].xyz;
    let lo = clamp_cell(grid_info, cell_of(grid_info, p0 - vec3f(F.h)));
    let hi = clamp_cell(grid_info, cell_of(grid_info, p0 + vec3f(F.h)));
    var c = Cursor(s, p0, lo, hi, lo.y, lo.z, 0u, 0u, 0u);
    row_start(&c);
    return c;
}

fn next_neighbour(c: ptr<function, Cursor>) -> bool {
    loop {
        while ((*c).next < (*c).end) {
            let t = (*c).next;
            (*c).next += 1u;
            let d = sorted_pos[t].xyz - (*c).p0;
            if (t != (*c).s && dot(d, d) < F.h * F.h) {
                (*c).t = t;
                return true;
            }
        }
        (*c).cy += 1;
        if ((*c).cy > (*c).hi.y) {
            (*c).cy = (*c).lo.y;
            (*c).cz += 1;
            if ((*c).cz > (*c).hi.z) {
                return false;
            }
        }
        row_start(c);
    }
    return false;  // not reached: naga wants a return after the loop
}

// The sums of λ_i (pbf::lambda) over slot s's neighbours, one neighbour at a time.
struct LambdaSum {
    wall: Wall,
    w: f32,       // Σ W, the atom's own term first
    own: vec3f,   // ∇_i C_i: the walls' and Σ the neighbours' gradients
    g2: f32,      // Σ |∇_j C_i|²
}

fn lambda_start(xi: vec3f) -> LambdaSum {
    let wall = wall_density(xi);
    return LambdaSum(wall, poly6_r2(0.0), wall.grad, 0.0);
}

// Adds the neighbour at d = x_i − x_j.
fn lambda_add(a: ptr<function, LambdaSum>, d: vec3f) {
    (*a).w += poly6_r2(dot(d, d));
    let g = spiky_gradient(d) * F.volume;
    (*a).own += g;
    (*a).g2 += dot(g, g);
}

// Writes λ and ρ of slot s at position xi, and the pair (xi, λ) for cs_delta.
fn lambda_finish(s: u32, xi: vec3f, a: LambdaSum) {
    let rho = F.mass * a.w + F.rest_density * a.wall.phi;
    let violation = max(rho / F.rest_density - 1.0, 0.0);
    let l = -violation / (a.g2 + dot(a.own, a.own) + F.epsilon);
    lambda[s] = l;
    density[s] = rho;
    packed[s] = vec4f(xi, l);
}

// The neighbour lists (the reference's `neighbours`) and the first iteration's λ (its first
// `lambda`) in one pass: that λ is taken at the grid's positions (copied into cur here, with
// the slot's start position and atom id), where the search finds each neighbour, so it sums the same terms in the same order as
// cs_lambda would over the lists, without reading them back (one λ pass of the iterations' 4
// fewer).
@compute @workgroup_size(256)
fn cs_neighbours_lambda(th: Thread) {
    let s = thread_id(th);
    if (s >= F.n) { return; }
    let own = sorted_pos[s];
    cur[s] = own;
    let i = bitcast<u32>(own.w);
    old_sorted[s] = vec4f(pos[i].xyz, 0.0);
    ids_sorted[s] = ids[i];
    var c = neighbours_of(s);
    let xi = own.xyz;
    var a = lambda_start(xi);
    var count = 0u;
    while (next_neighbour(&c)) {
        if (count < F.max_neighbours) {
            nbr[count * F.n + s] = c.t;
            lambda_add(&a, xi - sorted_pos[c.t].xyz);
        }
        count += 1u;
    }
    nbr_count[s] = count;
    lambda_finish(s, xi, a);
}

// λ of the later iterations, over the lists.
@compute @workgroup_size(256)
fn cs_lambda(th: Thread) {
    let s = thread_id(th);
    if (s >= F.n) { return; }
    let xi = cur[s].xyz;
    var a = lambda_start(xi);
    let count = min(nbr_count[s], F.max_neighbours);
    for (var k = 0u; k < count; k++) {
        lambda_add(&a, xi - cur[nbr[k * F.n + s]].xyz);
    }
    lambda_finish(s, xi, a);
}

@compute @workgroup_size(256)
fn cs_delta(th: Thread) {
    let s = thread_id(th);
    if (s >= F.n) { return; }
    let own = packed[s];
    let xi = own.xyz;
    let li = own.w;
    var d = wall_density(xi).grad * li;
    let count = min(nbr_count[s], F.max_neighbours);
    for (var k = 0u; k < count; k++) {
        let pt = packed[nbr[k * F.n + s]];
        let e = xi - pt.xyz;
        let q = poly6_r2(dot(e, e)) * F.inv_w_dq;
        var qn = 1.0;
        for (var k = 0; k < F.tensile_n; k++) { qn *= q; }
        let s_corr = -F.tensile * qn;
        d += spiky_gradient(e) * (F.volume * (li + pt.w + s_corr));
    }
    cur[s] = vec4f(clamped(xi + d), 0.0);
}

@compute @workgroup_size(256)
fn cs_update(th: Thread) {
    let s = thread_id(th);
    var speed = 0.0;
    // The same over the atoms at least half as dense as at rest (F.dense_density):
    // the bulk and its surface layer, not atoms flying alone (0.2 of the rest density with
    // h = 2 spacings), which have no isosurface of their own at iso 0.5.
    var dense_speed = 0.0;
    // And the largest |v| after XSPH, which sets the fluid's own substeps (CFL), as the CPU
    // `PbfFluid::substeps_of` takes it.
    var vel_speed = 0.0;
    if (s < F.n) {
        let xi = cur[s].xyz;
        let x0 = old_sorted[s].xyz;
        let vi = (xi - x0) / F.dt;
        var dv = vec3f(0.0);
        let count = min(nbr_count[s], F.max_neighbours);
        for (var k = 0u; k < count; k++) {
            let t = nbr[k * F.n + s];
            let xj = cur[t].xyz;
            let vj = (xj - old_sorted[t].xyz) / F.dt;
            let e = xi - xj;
            dv += (vj - vi) * (F.volume * poly6_r2(dot(e, e)));
        }
        let v = vi + dv * F.xsph;
        vel[s] = vec4f(v, 0.0);
        vel_speed = length(v);
        motion[s] = vec4f(vi, 0.0);
        start[s] = vec4f(x0, 0.0);
        pos[s] = vec4f(xi, 0.0);
        ids[s] = ids_sorted[s];
        speed = length(vi);
        if (density[s] >= F.dense_density) {
            dense_speed = speed;
        }
    }
    // The workgroup's fastest, then one global atomic per workgroup.
    atomicMax(&wg_speed, bitcast<u32>(speed));
    atomicMax(&wg_dense_speed, bitcast<u32>(dense_speed));
    atomicMax(&wg_vel_speed, bitcast<u32>(vel_speed));
    workgroupBarrier();
    if (s == 0u) {
        clock[0] = clock[0] + F.dt;
    }
    if (th.lid == 0u) {
        atomicMax(&top_speed[0], atomicLoad(&wg_speed));
        atomicMax(&top_speed[1], atomicLoad(&wg_dense_speed));
        atomicMax(&top_speed[2], atomicLoad(&wg_vel_speed));
    }
}

// The live scene's surface substeps within a fluid substep: `start` moves on along `motion` by
// `advance` of the substep (the atoms as they will be at that fraction of it).
@compute @workgroup_size(256)
fn cs_advance(th: Thread) {
    let i = thread_id(th);
    if (i >= F.n) { return; }
    start[i] = vec4f(start[i].xyz + motion[i].xyz * (F.dt * F.advance), start[i].w);
}


// The fluid's depth (metres) for the live scene's substep (metasurf_core::source::pbf::
// fluid_depth_in_cells, the CPU twin): over the grid just built, along the grid axis nearest to
// gravity, the tallest run of cells with atoms in one column (two empty cells in a row end a
// run), times the cell; the deepest into top_speed[3]. Threads take the columns in turn (their
// count is the grid's, which only the GPU knows).
@compute @workgroup_size(256)
fn cs_depth(th: Thread) {
    let g = abs(vec3f(F.gx, F.gy, F.gz));
    if (!(max(g.x, max(g.y, g.z)) > 0.0)) { return; }
    var a = 1u;
    if (g.x >= g.y && g.x >= g.z) {
        a = 0u;
    } else if (g.z > g.y) {
        a = 2u;
    }
    let b = (a + 1u) % 3u;
    let c = (a + 2u) % 3u;
    let dims = grid_info.dims;
    let threads = th.nwg.x * th.nwg.y * th.nwg.z * 256u;
    var best = 0u;
    for (var p = thread_id(th); p < dims[b] * dims[c]; p += threads) {
        var run = 0u;
        var empty = 0u;
        for (var l = 0u; l < dims[a]; l++) {
            var q = vec3u(0u);
            q[a] = l;
            q[b] = p % dims[b];
            q[c] = p / dims[b];
            let i = q.x + dims.x * (q.y + dims.y * q.z);
            if (cells[i + 1u] > cells[i]) {
                run = select(1u, run + empty + 1u, run > 0u);
                empty = 0u;
            } else {
                empty += 1u;
                if (empty >= 2u) { run = 0u; }
            }
            best = max(best, run);
        }
    }
    if (best > 0u) {
        atomicMax(&top_speed[3], bitcast<u32>(f32(best) * grid_info.cell));
    }
}
