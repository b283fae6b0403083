// The atomic splat back end (§7.6), one thread per splat over its screen footprint, global
// atomics per pixel:
//   cs_clear       per pixel: reset the frame's depth and accumulation;
//   cs_depth       depth pass: the nearest ray–disk hit distance per pixel by an atomic minimum
//                  (positive floats order like their bit patterns);
//   cs_accumulate  alpha pass: a disk passes the visibility test where its hit lies within one
//                  atom radius behind the pixel's front depth (overlapping splats of one sheet
//                  blend, a sheet behind is dropped) and adds splat_terms (w, w n, w k in 16.16
//                  fixed point: integer atomics are portable and order-independent, so the image is
//                  deterministic and equals the tiled back end's);
//   (splat_shade.wgsl: per pixel, the shared shading.)
#import params
#import render

@group(0) @binding(0) var<uniform> R: RenderParams;
@group(0) @binding(1) var<storage, read> pos: array<vec4f>;
@group(0) @binding(2) var<storage, read> normal: array<vec4f>;
@group(0) @binding(3) var<storage, read_write> depth: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read_write> accum: array<atomic<i32>>;
@group(0) @binding(5) var<storage, read> force_sigma: array<vec4f>;  // w: σ (repulsion pass)

@compute @workgroup_size(256)
fn cs_clear(th: Thread) {
    let q = thread_id(th);
    if (q >= R.width * R.height) { return; }
    atomicStore(&depth[q], 0x7f800000u);
    for (var k = 0u; k < 5u; k++) {
        atomicStore(&accum[5u * q + k], 0);
    }
}

// Splat i over the pixels of its footprint: the depth pass, or (alpha) the alpha pass.
fn blend(i: u32, alpha: bool) {
    let s = make_splat(R, pos[i], normal[i], force_sigma[i].w);
    let f = splat_footprint(R, s);
    for (var y = f.lo.y; y <= f.hi.y; y++) {
        for (var x = f.lo.x; x <= f.hi.x; x++) {
            let q = u32(y) * R.width + u32(x);
            let h = splat_hit(R, s, vec2i(x, y));
            if (h.x <= 0.0) {
                continue;
            }
            if (!alpha) {
                atomicMin(&depth[q], bitcast<u32>(h.x));
            } else if (visible(R, h.x, bitcast<f32>(atomicLoad(&depth[q])))) {
                let t = splat_terms(s, h.y);
                for (var k = 0u; k < 5u; k++) {
                    atomicAdd(&accum[5u * q + k], t[k]);
                }
            }
        }
    }
}

@compute @workgroup_size(256)
fn cs_depth(th: Thread) {
    let i = thread_id(th);
    if (i < R.n) {
        blend(i, false);
    }
}

@compute @workgroup_size(256)
fn cs_accumulate(th: Thread) {
    let i = thread_id(th);
    if (i < R.n) {
        blend(i, true);
    }
}
