// The hardware-raster splat back end, the chapter's way (§7.6): each splat is one screen-space
// quad over its footprint (splat_footprint, as the compute back ends use), and the fragment
// shader intersects the pixel's ray with the disk (disk_hit) and discards misses.
//   fs_depth   depth pass: writes the hit distance as depth (t / (t + 1), monotonic) with a
//              Less test, so the depth buffer keeps the front-most disk per pixel;
//   fs_accum   visibility + alpha pass: depth (t − one atom radius), test LessEqual against
//              the front depth with no depth writes, additive blending of (w n, w) and w k into
//              two float targets;
//   cs_shade   shading pass (compute): the shared splat_pixel of the two targets.
#import params
#import render

@group(0) @binding(0) var<uniform> R: RenderParams;
@group(0) @binding(1) var<storage, read> pos: array<vec4f>;
@group(0) @binding(2) var<storage, read> normal: array<vec4f>;
@group(0) @binding(3) var<storage, read> force_sigma: array<vec4f>;  // w: σ (repulsion pass)

fn splat(i: u32) -> Splat {
    return make_splat(R, pos[i], normal[i], force_sigma[i].w);
}

struct VsOut {
    @builtin(position) clip: vec4f,
    @location(0) @interpolate(flat) splat: u32,
}

const QUAD: array<vec2f, 6> = array<vec2f, 6>(
    vec2f(0.0, 0.0), vec2f(1.0, 0.0), vec2f(0.0, 1.0), vec2f(0.0, 1.0), vec2f(1.0, 0.0),
    vec2f(1.0, 1.0));

@vertex
fn vs_splat(@builtin(vertex_index) v: u32, @builtin(instance_index) i: u32) -> VsOut {
    // Instances run to the particles' capacity; those past the live count are culled.
    if (i >= R.n) {
        return VsOut(vec4f(2.0, 2.0, 2.0, 1.0), i);
    }
    let f = splat_footprint(R, splat(i));
    if (any(f.lo > f.hi)) {
        return VsOut(vec4f(2.0, 2.0, 2.0, 1.0), i);  // outside the clip volume: culled
    }
    let px = mix(vec2f(f.lo), vec2f(f.hi + vec2i(1)), QUAD[v]);
    let ndc = vec2f(px.x / f32(R.width) * 2.0 - 1.0, 1.0 - px.y / f32(R.height) * 2.0);
    return VsOut(vec4f(ndc, 0.5, 1.0), i);
}

fn depth_of(t: f32) -> f32 {
    let s = max(t, 0.0);
    return s / (s + 1.0);
}

struct DepthOut {
    @builtin(frag_depth) depth: f32,
}

@fragment
fn fs_depth(in: VsOut) -> DepthOut {
    let h = splat_hit(R, splat(in.splat), vec2i(in.clip.xy));
    if (h.x <= 0.0) {
        discard;
    }
    return DepthOut(depth_of(h.x));
}

struct AccumOut {
    @builtin(frag_depth) depth: f32,
    @location(0) wn: vec4f,
    @location(1) wk: vec4f,
}

@fragment
fn fs_accum(in: VsOut) -> AccumOut {
    let s = splat(in.splat);
    let h = splat_hit(R, s, vec2i(in.clip.xy));
    if (h.x <= 0.0) {
        discard;
    }
    let w = splat_weight(s, h.y);
    let z = select(depth_of(h.x - R.vis_offset), 0.0, (R.test_switches & TEST_BREAK_VISIBILITY) != 0u);
    return AccumOut(z, vec4f(w * s.n, w),
                    vec4f(clamp(w * s.k, -16.0, 16.0), 0.0, 0.0, 0.0));
}
