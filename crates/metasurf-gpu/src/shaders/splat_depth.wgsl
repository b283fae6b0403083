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
    let p = pos[i].xyz;
    let n = normal[i].xyz;
    let clip = R.view_proj * vec4f(p, 1.0);
    if (dot(n, n) == 0.0 || clip.w <= 0.0) {
        return;
    }
    let c = vec2f((clip.x / clip.w + 1.0) * 0.5 * f32(R.width),
                  (1.0 - clip.y / clip.w) * 0.5 * f32(R.height));
    let rad = min(ceil(R.splat_radius * R.focal_px / clip.w) + 1.0, 32.0);
    let r2 = R.splat_radius * R.splat_radius;
    let lo = vec2i(max(floor(c - vec2f(rad)), vec2f(0.0)));
    let hi = vec2i(min(floor(c + vec2f(rad)), vec2f(f32(R.width) - 1.0, f32(R.height) - 1.0)));
    for (var y = lo.y; y <= hi.y; y++) {
        for (var x = lo.x; x <= hi.x; x++) {
            let d = pixel_ray(R, vec2u(u32(x), u32(y)));
            let den = dot(d, n);
            if (abs(den) < 1e-4) {
                continue;
            }
            let t = dot(p - R.eye.xyz, n) / den;
            let hit = R.eye.xyz + t * d;
            if (t <= 0.0 || dot(hit - p, hit - p) > r2) {
                continue;
            }
            atomicMin(&depth[u32(y) * R.width + u32(x)], bitcast<u32>(t));
        }
    }
}
