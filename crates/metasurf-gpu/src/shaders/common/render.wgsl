// Camera rays, the procedural environment and the water shading shared by every render method
// (splats, ray tracer), so that their images differ only by geometry.
struct RenderParams {
    view_proj: mat4x4f,
    inv_view_proj: mat4x4f,
    eye: vec4f,
    light: vec4f,          // xyz: unit vector towards the sun
    width: u32,
    height: u32,
    n: u32,                // surface particles
    flags: u32,            // RENDER_* below (render/mod.rs: RenderFlags)
    splat_radius: f32,
    vis_offset: f32,       // visibility offset of the splat test (one atom radius)
    step: f32,             // ray-march step inside occupied cells
    focal_px: f32,         // focal length in pixels
    glass: vec4f,          // glass container: centre x, bottom y, centre z, outer radius
    glass_top: vec4f,      // x: top y, y: wall thickness, z: 1 when drawn
    adaptive: vec2f,       // x: largest splat scale (≤ 1: fixed size), y: σ of an even sampling
    test_switches: u32,    // TEST_* below, tests only (render/mod.rs: TestSwitches); 0 otherwise
    _pad: u32,
    ray00: vec4f,          // view ray (unnormalised) through the centre of pixel (0, 0)
    ray_dx: vec4f,         // its change per pixel in x
    ray_dy: vec4f,         // and in y
}

// RenderParams.flags, mirrored by render/mod.rs: RenderFlags (a test checks the values agree).
const RENDER_MASK: u32 = 1u;            // draw the coverage mask (white where the method hit)
const RENDER_FIELD_NORMALS: u32 = 2u;   // tiled points: shade with the exact field's normal

// RenderParams.test_switches: parts broken or changed on purpose, so that tests can prove the
// image tests catch them (render/mod.rs: TestSwitches). Production renders leave them 0.
const TEST_BREAK_SHADING: u32 = 1u;     // the normal sum used without normalising by the weight
const TEST_BREAK_VISIBILITY: u32 = 2u;  // every hit passes the visibility test
const TEST_WIDE_FOOTPRINTS: u32 = 4u;   // splat footprints 3× the bound (the image must not change)

// One splat: an oriented disk at p with radius r, normal n and the particle's curvature k.
struct Splat {
    p: vec3f,
    r: f32,
    n: vec3f,
    k: f32,
}

// The splat of a surface particle (position; normal and curvature from the constrain pass;
// σ from the repulsion pass). Its radius is the splat radius or, with adaptive sizing, that
// times sqrt(σ_even / σ) clamped to [1, largest scale]: a particle with fewer neighbours than
// an even sampling would give it (at the edge of a gap) covers more, so gaps fill at once
// (§7.4's adaptive particle size).
fn make_splat(R: RenderParams, pos: vec4f, nk: vec4f, sigma: f32) -> Splat {
    var r = R.splat_radius;
    if (R.adaptive.x > 1.0) {
        r *= clamp(sqrt(R.adaptive.y / max(sigma, 1e-30)), 1.0, R.adaptive.x);
    }
    return Splat(pos.xyz, r, nk.xyz, nk.w);
}

// The unit view ray through the centre of pixel px. A pinhole camera's unnormalised ray is
// affine in the pixel position, so it is ray00 + x ray_dx + y ray_dy (render/mod.rs computes the
// three in f64 from the inverse view-projection).
fn pixel_ray(R: RenderParams, px: vec2u) -> vec3f {
    return normalize(R.ray00.xyz + f32(px.x) * R.ray_dx.xyz + f32(px.y) * R.ray_dy.xyz);
}

// Sky with a sun above the horizon, a distant checkered floor below it.
fn environment(R: RenderParams, d: vec3f) -> vec3f {
    if (d.y >= 0.0) {
        let t = clamp(d.y, 0.0, 1.0);
        var c = mix(vec3f(0.85, 0.82, 0.78), vec3f(0.22, 0.42, 0.80), sqrt(t));
        c += vec3f(10.0, 8.5, 6.0) * pow(max(dot(d, R.light.xyz), 0.0), 600.0);
        return c;
    }
    let uv = d.xz / max(-d.y, 1e-3);
    let k = (i32(floor(uv.x * 2.0)) + i32(floor(uv.y * 2.0))) & 1;
    let fade = exp(-0.02 * dot(uv, uv));
    let tile = select(vec3f(0.55, 0.52, 0.48), vec3f(0.30, 0.28, 0.26), k == 1);
    return mix(vec3f(0.6, 0.58, 0.55), tile, fade);
}

// Water: Fresnel-weighted (Schlick, n = 1.33) reflection and refraction of the environment,
// tinted by absorption, plus Blinn-Phong highlights of the sun.
fn shade_water(R: RenderParams, d: vec3f, n_in: vec3f) -> vec3f {
    var n = n_in;
    if (dot(n, d) > 0.0) {
        n = -n;  // seen from inside: light the side facing the camera
    }
    let cos_i = clamp(-dot(d, n), 0.0, 1.0);
    let f = 0.02 + 0.98 * pow(1.0 - cos_i, 5.0);
    let refl = environment(R, reflect(d, n));
    var rd = refract(d, n, 1.0 / 1.33);
    if (dot(rd, rd) == 0.0) {
        rd = reflect(d, n);
    }
    let refr = environment(R, rd) * vec3f(0.45, 0.75, 0.85);
    let h = normalize(R.light.xyz - d);
    let spec = 3.0 * pow(max(dot(n, h), 0.0), 250.0);
    let diff = 0.08 * max(dot(n, R.light.xyz), 0.0) * vec3f(0.3, 0.5, 0.7);
    return mix(refr, refl, f) + vec3f(spec) + diff;
}

// The screen-space square a splat can cover; empty
// (lo > hi) when the splat faces nowhere or lies behind the camera.
struct Footprint {
    lo: vec2i,
    hi: vec2i,
}

fn splat_footprint(R: RenderParams, s: Splat) -> Footprint {
    let clip = R.view_proj * vec4f(s.p, 1.0);
    if (dot(s.n, s.n) == 0.0 || clip.w <= 0.0) {
        return Footprint(vec2i(1), vec2i(0));
    }
    let c = vec2f((clip.x / clip.w + 1.0) * 0.5 * f32(R.width),
                  (1.0 - clip.y / clip.w) * 0.5 * f32(R.height));
    // Every ray that meets the disk passes within s.r of p. The sphere of radius s.r at view
    // depth w and distance |p − eye| projects within s.r f |p − eye| / w² pixels of c (the
    // |p − eye| / w = 1 / cos θ factor covers off-axis splats), with 5 % to spare for rounding
    // (TEST_WIDE_FOOTPRINTS: 3×, which must give the same image). Splats wider than 32 pixels
    // are cut to that radius (a close camera or a large --adaptive-size).
    let dist = length(s.p - R.eye.xyz);
    let margin = select(1.05, 3.0, (R.test_switches & TEST_WIDE_FOOTPRINTS) != 0u);
    let rad = min(margin * s.r * R.focal_px * dist / (clip.w * clip.w), 32.0);
    // Pixels whose centres (x + ½) lie within rad of c.
    let lo = vec2i(max(ceil(c - vec2f(rad + 0.5)), vec2f(0.0)));
    let hi = vec2i(min(floor(c + vec2f(rad - 0.5)), vec2f(f32(R.width) - 1.0, f32(R.height) - 1.0)));
    return Footprint(lo, hi);
}

// Where the view ray d (from the eye) meets the splat's disk at p with normal n: (distance along
// the ray, squared distance from the splat centre); distance ≤ 0 when it misses the disk.
fn disk_hit(R: RenderParams, d: vec3f, s: Splat) -> vec2f {
    let den = dot(d, s.n);
    if (abs(den) < 1e-4) {
        return vec2f(-1.0, 0.0);
    }
    let t = dot(s.p - R.eye.xyz, s.n) / den;
    let hit = R.eye.xyz + t * d;
    let e2 = dot(hit - s.p, hit - s.p);
    if (!(t > 0.0 && e2 <= s.r * s.r)) {  // written so that NaN misses too
        return vec2f(-1.0, 0.0);
    }
    return vec2f(t, e2);
}

// disk_hit for the ray of pixel px.
fn splat_hit(R: RenderParams, s: Splat, px: vec2i) -> vec2f {
    return disk_hit(R, pixel_ray(R, vec2u(px)), s);
}

// The splat's weight at squared distance e2 from its centre (the alpha pass): 1 − r²/R².
fn splat_weight(s: Splat, e2: f32) -> f32 {
    return 1.0 - e2 / (s.r * s.r);
}

// The visibility test of the alpha pass: a hit at distance t blends into a pixel whose front-most
// hit is `front` when it lies within one atom radius behind it (TEST_BREAK_VISIBILITY: always).
fn visible(R: RenderParams, t: f32, front: f32) -> bool {
    return t <= front + R.vis_offset || (R.test_switches & TEST_BREAK_VISIBILITY) != 0u;
}

// What a splat adds to a pixel in the alpha pass of the compute back ends, in 16.16 fixed point:
// w, w n (3), w k (clamped to ±16 per splat), for e2 the hit's squared distance from the centre.
const FIXED: f32 = 65536.0;

fn splat_terms(s: Splat, e2: f32) -> array<i32, 5> {
    let w = splat_weight(s, e2);
    let f = FIXED;
    return array<i32, 5>(i32(w * f), i32(w * s.n.x * f), i32(w * s.n.y * f), i32(w * s.n.z * f),
                         i32(clamp(w * s.k, -16.0, 16.0) * f));
}

// The shading pass of every splat back end: the accumulated weight w, weighted normal sum ns
// and weighted curvature sum ks of a pixel, normalised by the weight, the normal perturbed by the
// curvature (n' = normalize(n − 0.15 k (d − n (d·n)))), then the water shading; the environment
// where no splat passed (covered = false or w ≈ 0). TEST_BREAK_SHADING breaks it on purpose: the
// normal sum is used without normalising by the weight.
fn splat_pixel(R: RenderParams, d: vec3f, covered: bool, w: f32, ns: vec3f, ks: f32) -> u32 {
    if (!covered || w <= 1e-3) {
        return finish(R, d, environment(R, d), false);
    }
    var n = ns;
    if ((R.test_switches & TEST_BREAK_SHADING) == 0u) {
        n = normalize(n);
        let k = ks / w;
        n = normalize(n - 0.15 * k * (d - n * dot(d, n)));
    }
    return finish(R, d, shade_water(R, d, n), true);
}

// Where ray o + t d meets the infinite vertical cylinder of radius r about (c.x, ·, c.y):
// (t_in, t_out), or t_in > t_out when it misses.
fn cylinder_hits(o: vec3f, d: vec3f, c: vec2f, r: f32) -> vec2f {
    let p = o.xz - c;
    let a = dot(d.xz, d.xz);
    let b = dot(p, d.xz);
    let disc = b * b - a * (dot(p, p) - r * r);
    if (a < 1e-12 || disc < 0.0) {
        return vec2f(1.0, 0.0);
    }
    let s = sqrt(disc);
    return vec2f((-b - s) / a, (-b + s) / a);
}

// One pass through a thin glass wall at t along the ray (if within the glass's height): Fresnel
// reflection of the environment (n = 1.5) over the transmitted colour, slightly tinted, darker at
// grazing angles where the wall is seen through its thickness.
fn glass_wall(R: RenderParams, d: vec3f, t: f32, behind: vec3f) -> vec3f {
    let x = R.eye.xyz + t * d;
    if (t <= 0.0 || x.y < R.glass.y || x.y > R.glass_top.x) {
        return behind;
    }
    var n = normalize(vec3f(x.x - R.glass.x, 0.0, x.z - R.glass.z));
    if (dot(n, d) > 0.0) {
        n = -n;
    }
    let cos_i = clamp(-dot(d, n), 0.0, 1.0);
    let f = 0.04 + 0.96 * pow(1.0 - cos_i, 5.0);
    let path = min(R.glass_top.y / max(cos_i, 0.05), 20.0 * R.glass_top.y);
    let tint = exp(-vec3f(20.0, 8.0, 10.0) * path);  // per scene unit (metres)
    let h = normalize(R.light.xyz - d);
    let spec = 2.0 * pow(max(dot(n, h), 0.0), 400.0);
    return mix(behind * tint, environment(R, reflect(d, n)), f) + vec3f(spec);
}

// The final colour of a pixel: the glass (when the scene has one) over what the method drew, then
// tone mapping. `hit`: the method found the surface (then only the glass's front wall, which is
// in front of the water it holds, is drawn over it; else the back wall too).
fn finish(R: RenderParams, d: vec3f, c: vec3f, hit: bool) -> u32 {
    if ((R.flags & RENDER_MASK) != 0u) {
        return select(0xff000000u, 0xffffffffu, hit);  // coverage mask: white where hit
    }
    var col = c;
    if (R.glass_top.z > 0.0) {
        let t = cylinder_hits(R.eye.xyz, d, R.glass.xz, R.glass.w);
        if (t.x < t.y) {
            if (!hit) {
                col = glass_wall(R, d, t.y, col);
            }
            col = glass_wall(R, d, t.x, col);
        }
    }
    return pack_rgba8(col);
}

fn pack_rgba8(c: vec3f) -> u32 {
    let m = c / (vec3f(1.0) + c);                 // Reinhard tone mapping
    let g = pow(clamp(m, vec3f(0.0), vec3f(1.0)), vec3f(1.0 / 2.2));
    let b = vec3u(round(g * 255.0));
    return b.x | (b.y << 8u) | (b.z << 16u) | (255u << 24u);
}
