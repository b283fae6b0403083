// The per-step constants of the surface-particle system (gpu_data.rs: SimParams) and the layout of
// a uniform grid or hash table (gpu_data.rs: GridInfo). Every field is a scalar, so the WGSL and the
// Rust layouts agree without padding rules.
struct SimParams {
    n: u32,              // surface particles
    m: u32,              // atoms
    seed: u32,
    step: u32,           // step index (RNG counter)
    h_a: f32,
    fa: f32,             // s_a · poly6 normalisation 315 / (64 π h_a⁹)
    iso: f32,
    eps: f32,            // ε of the regularised Eq. 2 denominator
    h_p: f32,
    fp: f32,             // s_p · spiky normalisation 15 / (π h_p⁶)
    dt: f32,
    damping: f32,
    feedback: f32,
    splat_radius: f32,
    max_step: f32,       // world units
    rescue_dist: f32,    // world units
    dispersion: u32,
    disp_interval: f32,
    threshold: f32,
    proj_tol: f32,       // world units
    proj_max_step: f32,  // world units
    raster_size: u32,
    proj_iterations: u32, // Newton iterations of the projections
    count_mode: u32,     // 0 fixed, 1 area (the fate pass replaces rescue's second resort)
    min_gradient: f32,   // area mode: |∇F| below this is a plateau, off the surface (else 0)
    tracking: u32,       // 1 in a tracking substep: the constraint adds no repulsion impulse
    atom_time: f32,      // move_atoms: seconds the substep's atoms moved on from the step's start
    _p2: u32,
}

// Dense grid: cell c of point x is floor((x − origin) · inv_cell), dims cells per axis.
// Hash (Eq. 4): origin = −c (the offset), dims.x = hs (buckets).
struct GridInfo {
    origin: vec3f,
    cell: f32,
    dims: vec3u,
    ncells: u32,
    hi: vec3f,
    inv_cell: f32,
}

// One length (gpu_data.rs: LenParams): the uniform of the scan and of the copy kernel.
struct LenParams {
    n: u32,
    _p0: u32,
    _p1: u32,
    _p2: u32,
}

const WG: u32 = 256u;

// Elements per workgroup of the prefix sum (scan.wgsl; scan.rs: SCAN_BLOCK): WG threads × 8.
const SCAN_BLOCK: u32 = 2048u;

// The builtins of a 1-D dispatch of WG-thread workgroups (split over x and y past 65535
// workgroups, device/pipeline.rs: groups), taken by every such entry point as one parameter.
struct Thread {
    @builtin(workgroup_id) wid: vec3u,
    @builtin(num_workgroups) nwg: vec3u,
    @builtin(local_invocation_index) lid: u32,
}

// Linear invocation index for 2-D dispatches (more than 65535 workgroups).
fn linear_id(wid: vec3u, nwg: vec3u, lid: u32) -> u32 {
    return (wid.x + wid.y * nwg.x) * WG + lid;
}

// The thread's linear index over the whole dispatch.
fn thread_id(t: Thread) -> u32 {
    return linear_id(t.wid, t.nwg, t.lid);
}

// The thread's item of a dispatch over a list that the work fills from the front, often much
// shorter than the dispatch (the fate pass's candidates and probes): item j goes to workgroup
// j mod G of the G workgroups, as its thread j / G, so that a short list spreads over every
// workgroup, and so every multiprocessor, instead of filling the first few workgroups. A
// bijection of [0, G · WG), as thread_id is.
fn spread_id(t: Thread) -> u32 {
    let g = t.nwg.x * t.nwg.y;
    return t.lid * g + (t.wid.x + t.wid.y * t.nwg.x);
}

fn inf_f32() -> f32 {
    return bitcast<f32>(0x7f800000u);
}

fn is_finite3(v: vec3f) -> bool {
    let a = abs(v);
    return all(a == a) && all(a < vec3f(3.0e38));
}
