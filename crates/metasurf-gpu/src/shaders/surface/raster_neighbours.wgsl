// The chapter's two-pass raster neighbour search (§7.3.3) for σ and the repulsion force.
//   Pass 1 (vs_points/fs_points): an orthographic view encloses all particles (bounds from the
//     particle grid's bounds stage). It looks along the axis of the bounds' smallest extent, which
//     gives the largest projected area and so the fewest particles per pixel (the chapter leaves the
//     direction open; on the glass scene this loses 10× fewer particles than a view along z).
//     Every particle is drawn as one point that writes its world position and index to the pixel
//     its centre maps to; the depth test keeps the front one.
//   Pass 2 (vs_splat/fs_splat): one quad per particle over its projected influence disc (radius h_p
//     plus one pixel); each covered pixel reads the particle stored there and, if it lies within h_p
//     in 3-D, adds that particle's kernel terms with additive blending (Rgba32Float where the
//     adapter blends it, Rgba16Float otherwise: the chapter's footnote). Terms are written in units
//     of the kernel's scale (σ / (f_p h_p³), f / (f_p h_p²)) so that 16-bit floats hold them.
//   cs_gather: each particle reads its pixel; if the pixel holds another particle (hidden behind it
//     in the same pixel) the particle is lost for this step: σ = its own term only, no force.
#import params

@group(0) @binding(0) var<uniform> P: SimParams;
@group(0) @binding(1) var<storage, read> pinfo: GridInfo;
@group(0) @binding(2) var<storage, read> pos: array<vec4f>;
@group(0) @binding(3) var pos_tex: texture_2d<f32>;
@group(0) @binding(4) var acc_tex: texture_2d<f32>;
@group(0) @binding(5) var<storage, read_write> force_sigma: array<vec4f>;
@group(0) @binding(6) var<storage, read_write> stats: array<atomic<u32>, 8>;

struct View {
    centre: vec2f,
    inv_half: f32,
    z0: f32,
    inv_depth: f32,
    axis: u32,
}

// World coordinates as (u, v, depth) for a view along `axis`.
fn permute(x: vec3f, axis: u32) -> vec3f {
    if (axis == 0u) {
        return x.yzx;
    }
    if (axis == 1u) {
        return x.zxy;
    }
    return x;
}

fn view() -> View {
    let e = pinfo.hi - pinfo.origin;
    var axis = 2u;
    if (e.x <= e.y && e.x <= e.z) {
        axis = 0u;
    } else if (e.y <= e.z) {
        axis = 1u;
    }
    let lo = permute(pinfo.origin, axis);
    let hi = permute(pinfo.hi, axis);
    let half = 0.5 * max(hi.x - lo.x, hi.y - lo.y) + P.h_p;
    return View(0.5 * (lo.xy + hi.xy), 1.0 / max(half, 1e-30), lo.z, 1.0 / max(hi.z - lo.z, 1e-30),
                axis);
}

fn to_ndc(v: View, w: vec3f) -> vec3f {
    let x = permute(w, v.axis);
    let xy = (x.xy - v.centre) * v.inv_half;
    return vec3f(xy, clamp((x.z - v.z0) * v.inv_depth, 0.0, 1.0) * 0.999 + 0.0005);
}

struct PointOut {
    @builtin(position) clip: vec4f,
    @location(0) @interpolate(flat) data: vec4f,
}

@vertex
fn vs_points(@builtin(vertex_index) i: u32) -> PointOut {
    // Vertices run to the particles' capacity; those past the live count are culled.
    if (i >= P.n) {
        return PointOut(vec4f(2.0, 2.0, 2.0, 1.0), vec4f(0.0));
    }
    let x = pos[i].xyz;
    let p = to_ndc(view(), x);
    return PointOut(vec4f(p, 1.0), vec4f(x, f32(i)));
}

@fragment
fn fs_points(in: PointOut) -> @location(0) vec4f {
    return in.data;
}

struct SplatOut {
    @builtin(position) clip: vec4f,
    @location(0) @interpolate(flat) data: vec4f,
}

@vertex
fn vs_splat(@builtin(vertex_index) vi: u32, @builtin(instance_index) i: u32) -> SplatOut {
    var corners = array<vec2f, 6>(vec2f(-1.0, -1.0), vec2f(1.0, -1.0), vec2f(1.0, 1.0),
                                  vec2f(-1.0, -1.0), vec2f(1.0, 1.0), vec2f(-1.0, 1.0));
    if (i >= P.n) {
        return SplatOut(vec4f(2.0, 2.0, 2.0, 1.0), vec4f(0.0));
    }
    let v = view();
    let x = pos[i].xyz;
    let p = to_ndc(v, x);
    let r = P.h_p * v.inv_half + 2.0 / f32(P.raster_size);
    return SplatOut(vec4f(p.xy + corners[vi] * r, 0.5, 1.0), vec4f(x, f32(i)));
}

@fragment
fn fs_splat(in: SplatOut) -> @location(0) vec4f {
    let texel = textureLoad(pos_tex, vec2i(in.clip.xy), 0);
    if (texel.w < 0.0) {
        discard;
    }
    let h = P.h_p;
    let r = texel.xyz - in.data.xyz;
    let d2 = dot(r, r);
    if (d2 >= h * h) {
        discard;
    }
    let len = sqrt(d2);
    let d = (h - len) / h;
    var f = vec3f(0.0);
    if (u32(texel.w) != u32(in.data.w) && d2 > 1e-18 * h * h) {
        f = r * (3.0 * d * d / len);
    }
    return vec4f(f, d * d * d);
}

@compute @workgroup_size(256)
fn cs_gather(th: Thread) {
    let i = thread_id(th);
    if (i >= P.n) { return; }
    let h = P.h_p;
    let s = f32(P.raster_size);
    let p = to_ndc(view(), pos[i].xyz);
    let px = vec2i(floor(vec2f(0.5 * (p.x + 1.0), 0.5 * (1.0 - p.y)) * s));
    var ok = all(px >= vec2i(0)) && all(px < vec2i(i32(P.raster_size)));
    if (ok) {
        let texel = textureLoad(pos_tex, px, 0);
        ok = texel.w >= 0.0 && u32(texel.w) == i;
    }
    if (ok) {
        let acc = textureLoad(acc_tex, px, 0);
        force_sigma[i] = vec4f(P.fp * h * h * acc.xyz, P.fp * h * h * h * acc.w);
    } else {
        force_sigma[i] = vec4f(0.0, 0.0, 0.0, P.fp * h * h * h);
        atomicAdd(&stats[3], 1u);
        atomicAdd(&stats[7], 1u);
    }
}
