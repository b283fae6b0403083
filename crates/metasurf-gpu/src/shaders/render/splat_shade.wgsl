// Splat rendering, pass 3 of 3 (§7.6): per pixel, the 16.16 fixed-point sums to floats and the
// shared splat shading (common/render.wgsl: splat_pixel normalises the normal by the alpha and
// perturbs it by the curvature scalar).
#import params
#import render

@group(0) @binding(0) var<uniform> R: RenderParams;
@group(0) @binding(1) var<storage, read> depth: array<u32>;
@group(0) @binding(2) var<storage, read> accum: array<i32>;
@group(0) @binding(3) var<storage, read_write> image: array<u32>;

@compute @workgroup_size(256)
fn cs_main(th: Thread) {
    let q = thread_id(th);
    if (q >= R.width * R.height) { return; }
    let d = pixel_ray(R, vec2u(q % R.width, q / R.width));
    let a = vec4f(f32(accum[5u * q]), f32(accum[5u * q + 1u]), f32(accum[5u * q + 2u]),
                  f32(accum[5u * q + 3u])) / FIXED;
    let k = f32(accum[5u * q + 4u]) / FIXED;
    image[q] = splat_pixel(R, d, depth[q] != 0x7f800000u, a.x, a.yzw, k);
}
