// Ground truth: a ray tracer of the exact field C = F − iso over the GPU atom grid. Each pixel's
// ray is clipped to the atoms' bounds grown by h_a, then marched: where the atom grid says the
// cells within h_a of the current cell hold no atom (k = ⌈h_a / cell⌉ on each side: 2 for the
// grid's cells of h_a / 2, so F = 0 in the whole cell) the ray jumps to the cell's exit; elsewhere it steps by `R.step` (h_a / 8) and at the first sign change
// of C refines the root by 12 bisections. The normal is −∇F / |∇F| at the root, and the shading is
// the splats' own (common/render.wgsl).
#import params
#import grid
#import atoms
#import field
#import render

@group(0) @binding(0) var<uniform> P: SimParams;
@group(0) @binding(1) var<uniform> R: RenderParams;
@group(0) @binding(2) var<storage, read_write> image: array<u32>;

fn neighbourhood_empty(c: vec3i) -> bool {
    let g = atom_info;
    let k = max(i32(ceil(P.h_a * g.inv_cell)), 1);
    let lo = clamp_cell(g, c - vec3i(k));
    let hi = clamp_cell(g, c + vec3i(k));
    for (var z = lo.z; z <= hi.z; z++) {
        for (var y = lo.y; y <= hi.y; y++) {
            let row = cell_index(g, vec3i(0, y, z));
            if (atom_index[row + u32(hi.x) + 1u] > atom_index[row + u32(lo.x)]) {
                return false;
            }
        }
    }
    return true;
}

fn constraint(x: vec3f) -> f32 {
    return field_value_grad(x).x - P.iso;
}

@compute @workgroup_size(256)
fn cs_main(th: Thread) {
    let q = thread_id(th);
    if (q >= R.width * R.height) { return; }
    let d = pixel_ray(R, vec2u(q % R.width, q / R.width));
    let o = R.eye.xyz;
    let g = atom_info;
    let bmin = g.origin - vec3f(P.h_a);
    let bmax = g.hi + vec3f(P.h_a);
    let inv = 1.0 / d;
    let ta = (bmin - o) * inv;
    let tb = (bmax - o) * inv;
    let t0 = max(max(max(min(ta.x, tb.x), min(ta.y, tb.y)), min(ta.z, tb.z)), 0.0);
    let t1 = min(min(max(ta.x, tb.x), max(ta.y, tb.y)), max(ta.z, tb.z));
    var color = environment(R, d);
    var found = false;
    if (t0 < t1 && P.m > 0u) {
        var t = t0;
        var prev_t = t0;
        var prev_c = constraint(o + t0 * d);
        for (var it = 0; it < 100000 && t < t1; it++) {
            let x = o + t * d;
            let cell = cell_of(g, x);
            let inside = all(cell >= vec3i(0)) && all(cell < vec3i(g.dims));
            if (inside && neighbourhood_empty(cell)) {
                // Jump to the exit of this cell (F = 0 throughout it).
                let cl = vec3f(clamp_cell(g, cell)) * g.cell + g.origin;
                let ch = cl + vec3f(g.cell);
                let ea = (cl - o) * inv;
                let eb = (ch - o) * inv;
                let exit = min(min(max(ea.x, eb.x), max(ea.y, eb.y)), max(ea.z, eb.z));
                prev_t = max(exit, t) + 1e-5 * P.h_a;
                t = prev_t;
                prev_c = -P.iso;
                continue;
            }
            let c = constraint(x);
            if (c > 0.0 && prev_c <= 0.0) {
                var a = prev_t;
                var b = t;
                for (var k = 0; k < 12; k++) {
                    let m = 0.5 * (a + b);
                    if (constraint(o + m * d) > 0.0) {
                        b = m;
                    } else {
                        a = m;
                    }
                }
                let hit = o + b * d;
                let grad = field_value_grad(hit).yzw;
                color = shade_water(R, d, -grad / max(length(grad), 1e-20));
                found = true;
                break;
            }
            prev_t = t;
            prev_c = c;
            t += R.step;
        }
    }
    image[q] = finish(R, d, color, found);
}
