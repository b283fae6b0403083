// Shading pass of the hardware-raster splat back end (splat_raster.wgsl): the blended targets
// through the shared splat_pixel.
#import params
#import render

@group(0) @binding(0) var<uniform> R: RenderParams;
@group(0) @binding(1) var acc_wn: texture_2d<f32>;
@group(0) @binding(2) var acc_wk: texture_2d<f32>;
@group(0) @binding(3) var<storage, read_write> image: array<u32>;

@compute @workgroup_size(256)
fn cs_main(th: Thread) {
    let q = thread_id(th);
    if (q >= R.width * R.height) { return; }
    let px = vec2u(q % R.width, q / R.width);
    let a = textureLoad(acc_wn, px, 0);
    let k = textureLoad(acc_wk, px, 0).x;
    image[q] = splat_pixel(R, pixel_ray(R, px), a.w > 0.0, a.w, a.xyz, k);
}
