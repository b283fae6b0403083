// Splat rendering, pass 2 of 3 (§7.6): the alpha pass. For every pixel a disk covers, the disk
// passes the visibility test when its hit lies within one atom radius behind the pixel's front
// depth (so overlapping splats of the same sheet blend and those of a sheet behind are dropped);
// it then adds its weight w = 1 − (r / splat radius)², and w times its normal and curvature, to
// the pixel in 16.16 fixed point (integer atomics: portable, and order-independent, so the image
// is deterministic).
#import params
#import render

@group(0) @binding(0) var<uniform> R: RenderParams;
@group(0) @binding(1) var<storage, read> pos: array<vec4f>;
@group(0) @binding(2) var<storage, read> normal: array<vec4f>;
@group(0) @binding(3) var<storage, read_write> depth: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read_write> accum: array<atomic<i32>>;
@group(0) @binding(5) var<storage, read> rep: array<vec4f>;  // w: σ (repulsion pass)

const FIXED: f32 = 65536.0;

@compute @workgroup_size(256)
fn cs_main(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u,
           @builtin(local_invocation_index) lid: u32) {
    let i = linear_id(wid, nwg, lid);
    if (i >= R.n) {
        return;
    }
    let s = make_splat(R, pos[i], normal[i], rep[i].w);
    let f = splat_footprint(R, s);
    for (var y = f.lo.y; y <= f.hi.y; y++) {
        for (var x = f.lo.x; x <= f.hi.x; x++) {
            let q = u32(y) * R.width + u32(x);
            let h = splat_hit(R, s, vec2i(x, y));
            let hidden = h.x > bitcast<f32>(atomicLoad(&depth[q])) + R.vis_offset && (R.flags & 2u) == 0u;
            if (h.x <= 0.0 || hidden) {
                continue;
            }
            let w = splat_weight(s, h.y);
            atomicAdd(&accum[5u * q], i32(w * FIXED));
            atomicAdd(&accum[5u * q + 1u], i32(w * s.n.x * FIXED));
            atomicAdd(&accum[5u * q + 2u], i32(w * s.n.y * FIXED));
            atomicAdd(&accum[5u * q + 3u], i32(w * s.n.z * FIXED));
            atomicAdd(&accum[5u * q + 4u], i32(clamp(w * s.k, -16.0, 16.0) * FIXED));
        }
    }
}
