// Repulsion density σ (Eq. 5) and force f_rep = −∇σ (Eq. 6, spiky kernel) per surface particle,
// from the exact particle grid (cells ≥ h_p): each particle visits the rows of cells its box
// [x − h_p, x + h_p] overlaps, as metasurf_core::surface::repulsion does. Threads run in the
// grid's sorted order, so neighbouring threads read neighbouring memory.
#import params
#import grid
#import rng

@group(0) @binding(0) var<uniform> P: SimParams;
@group(0) @binding(1) var<storage, read> pinfo: GridInfo;
@group(0) @binding(2) var<storage, read> cell_start: array<u32>;
@group(0) @binding(3) var<storage, read> sorted_pos: array<vec4f>;
@group(0) @binding(4) var<storage, read_write> force_sigma: array<vec4f>;

@compute @workgroup_size(256)
fn cs_main(th: Thread) {
    let k = thread_id(th);
    if (k >= P.n) { return; }
    let g = pinfo;
    let me = sorted_pos[k];
    let x = me.xyz;
    let i = bitcast<u32>(me.w);
    let h = P.h_p;
    let h2 = h * h;
    let lo = clamp_cell(g, cell_of(g, x - vec3f(h)));
    let hi = clamp_cell(g, cell_of(g, x + vec3f(h)));
    var sigma = 0.0;
    var grad = vec3f(0.0);
    for (var cz = lo.z; cz <= hi.z; cz++) {
        for (var cy = lo.y; cy <= hi.y; cy++) {
            let row = cell_index(g, vec3i(0, cy, cz));
            let a = cell_start[row + u32(lo.x)];
            let b = cell_start[row + u32(hi.x) + 1u];
            for (var s = a; s < b; s++) {
                let o = sorted_pos[s];
                let r = x - o.xyz;
                let d2 = dot(r, r);
                if (d2 >= h2) {
                    continue;
                }
                let len = sqrt(d2);
                let d = h - len;
                sigma += d * d * d;
                let j = bitcast<u32>(o.w);
                if (j == i) {
                    continue;
                }
                if (d2 > 1e-18 * h2 && len > 0.0) {
                    grad += r * (-3.0 * d * d / len);
                } else {
                    let lo_ij = min(i, j);
                    let hi_ij = max(i, j);
                    var dir = unit_vector(rng_uniform(lo_ij, hi_ij, 1u), rng_uniform(lo_ij, hi_ij, 2u));
                    if (i > j) {
                        dir = -dir;
                    }
                    grad -= dir * (3.0 * h2);
                }
            }
        }
    }
    force_sigma[i] = vec4f(-P.fp * grad, P.fp * sigma);
}
