// Splat rendering, pass 3 of 3 (§7.6): per pixel, the accumulated normal normalised by the
// accumulated alpha, perturbed by the curvature scalar (the chapter's detail term: the normal
// bends away from the view where the surface curves, which darkens silhouettes of small droplets),
// then the shared water shading; pixels no splat covers show the environment.
#import params
#import render

@group(0) @binding(0) var<uniform> R: RenderParams;
@group(0) @binding(1) var<storage, read> depth: array<u32>;
@group(0) @binding(2) var<storage, read> accum: array<i32>;
@group(0) @binding(3) var<storage, read_write> image: array<u32>;

@compute @workgroup_size(256)
fn cs_main(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u,
           @builtin(local_invocation_index) lid: u32) {
    let q = linear_id(wid, nwg, lid);
    if (q >= R.width * R.height) {
        return;
    }
    let px = vec2u(q % R.width, q / R.width);
    let d = pixel_ray(R, px);
    let w = f32(accum[5u * q]) / 65536.0;
    if (depth[q] == 0x7f800000u || w <= 1e-3) {
        image[q] = finish(R, d, environment(R, d), false);
        return;
    }
    var n = vec3f(f32(accum[5u * q + 1u]), f32(accum[5u * q + 2u]), f32(accum[5u * q + 3u]));
    if ((R.flags & 1u) == 0u) {
        n = normalize(n);
        let k = f32(accum[5u * q + 4u]) / 65536.0 / w;
        n = normalize(n - 0.15 * k * (d - n * dot(d, n)));
    } else {
        n = n / 65536.0;  // broken on purpose: the normal is not normalised by the alpha
    }
    image[q] = finish(R, d, shade_water(R, d, n), true);
}
