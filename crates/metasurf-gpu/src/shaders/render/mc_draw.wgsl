// Drawing the marching-cubes mesh with the splats' shading: vs_mesh/fs_mesh rasterise the
// triangles of mc.wgsl with a depth test into an Rgba32Float target (linear colour, alpha 1 where
// covered); cs_resolve fills uncovered pixels with the environment and packs every pixel to RGBA8
// exactly as the other methods do.
#import params
#import render

@group(0) @binding(0) var<uniform> R: RenderParams;
@group(0) @binding(1) var<storage, read> verts: array<vec4f>;

struct VsOut {
    @builtin(position) clip: vec4f,
    @location(0) normal: vec3f,
}

@vertex
fn vs_mesh(@builtin(vertex_index) v: u32) -> VsOut {
    return VsOut(R.view_proj * verts[2u * v], verts[2u * v + 1u].xyz);
}

@fragment
fn fs_mesh(in: VsOut) -> @location(0) vec4f {
    let d = pixel_ray(R, vec2u(in.clip.xy));
    return vec4f(shade_water(R, d, normalize(in.normal)), 1.0);
}
