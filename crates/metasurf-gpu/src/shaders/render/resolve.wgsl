// Resolve of the raster methods (marching cubes): the linear colour target to the RGBA8 image,
// the environment where nothing was drawn (alpha 0).
#import params
#import render

@group(0) @binding(0) var<uniform> R: RenderParams;
@group(0) @binding(1) var color: texture_2d<f32>;
@group(0) @binding(2) var<storage, read_write> image: array<u32>;

@compute @workgroup_size(256)
fn cs_main(th: Thread) {
    let q = thread_id(th);
    if (q >= R.width * R.height) { return; }
    let px = vec2u(q % R.width, q / R.width);
    let c = textureLoad(color, px, 0);
    let d = pixel_ray(R, px);
    image[q] = finish(R, d, select(environment(R, d), c.rgb, c.a > 0.0), c.a > 0.0);
}
