// Field-normal shading of the tiled splats (RenderFlags::FIELD_NORMALS; not in the chapter): one
// thread per pixel, after splat_tiled.wgsl's cs_render. Where a splat covers the pixel, the
// surface point is taken at the front-most splat hit, x = eye + t d, moved along the ray onto
// F = iso by a few bounded Newton steps, and the pixel is shaded with the exact field's normal
// there, −∇F(x) / |∇F(x)|, in place of the splats' blended normals
// (§7.6's normal accumulation), by the same shading as the ray tracer (common/render.wgsl). The
// splats decide coverage and depth; the field, which the ray tracer's truth uses too, decides the
// normal. Costs up to four field evaluations per covered pixel.
#import params
#import grid
#import atoms
#import field
#import render

@group(0) @binding(0) var<uniform> P: SimParams;
@group(0) @binding(1) var<uniform> R: RenderParams;
@group(0) @binding(2) var<storage, read_write> image: array<u32>;
@group(0) @binding(3) var<storage, read_write> depth: array<f32>;

// Newton steps onto the isosurface along the ray before the normal is taken.
const FIELD_SHADE_NEWTON: i32 = 3;

@compute @workgroup_size(256)
fn cs_main(th: Thread) {
    let q = thread_id(th);
    if (q >= R.width * R.height || (R.flags & RENDER_MASK) != 0u || P.m == 0u) { return; }
    let t = depth[q];
    if (!(t < 3.0e38)) { return; }  // +∞: no splat here
    let d = pixel_ray(R, vec2u(q % R.width, q / R.width));
    // Newton steps along the ray onto C = F − iso = 0, each at most h_a / 4 and all within
    // h_a / 2 of the splat's hit: the point the ray tracer would find, where the splat lies near it.
    var s = t;
    var fg = field_value_grad(R.eye.xyz + s * d);
    for (var k = 0; k < FIELD_SHADE_NEWTON; k++) {
        let slope = dot(fg.yzw, d);
        if (abs(slope) < 1e-20) { break; }
        let next = clamp(s - clamp((fg.x - P.iso) / slope, -0.25 * P.h_a, 0.25 * P.h_a),
                         t - 0.5 * P.h_a, t + 0.5 * P.h_a);
        let g = field_value_grad(R.eye.xyz + next * d);
        if (abs(g.x - P.iso) >= abs(fg.x - P.iso)) { break; }  // no better: stay
        s = next;
        fg = g;
    }
    let grad = fg.yzw;
    if (dot(grad, grad) == 0.0) { return; }  // F flat here: keep the splats' shading
    image[q] = finish(R, d, shade_water(R, d, -normalize(grad)), true);
}
