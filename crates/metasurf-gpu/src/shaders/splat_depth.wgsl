// Splat rendering, pass 1 of 3 (§7.6): the front-most depth per pixel. Each surface particle is an
// oriented disk of the splat radius, tangent to the surface (normal −∇F from the constrain pass);
// the thread of a particle intersects the view ray of every pixel of its screen-space bounding
// square with the disk's plane and keeps the nearest hit distance by an atomic minimum (positive
// floats order like their bit patterns). cs_clear resets the frame's buffers.
#import params
#import render

@group(0) @binding(0) var<uniform> R: RenderParams;
@group(0) @binding(1) var<storage, read> pos: array<vec4f>;
@group(0) @binding(2) var<storage, read> normal: array<vec4f>;
@group(0) @binding(3) var<storage, read_write> depth: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read_write> accum: array<atomic<i32>>;
@group(0) @binding(5) var<storage, read> rep: array<vec4f>;  // w: σ (repulsion pass)

@compute @workgroup_size(256)
fn cs_clear(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u,
            @builtin(local_invocation_index) lid: u32) {
    let q = linear_id(wid, nwg, lid);
    if (q >= R.width * R.height) {
        return;
    }
    atomicStore(&depth[q], 0x7f800000u);
    for (var k = 0u; k < 5u; k++) {
        atomicStore(&accum[5u * q + k], 0);
    }
}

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
            let h = splat_hit(R, s, vec2i(x, y));
            if (h.x > 0.0) {
                atomicMin(&depth[u32(y) * R.width + u32(x)], bitcast<u32>(h.x));
            }
        }
    }
}
