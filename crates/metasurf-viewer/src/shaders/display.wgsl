// The viewer's two draws of a frame (display.rs).
// fs_compose: the renderers' pictures (one u32 per pixel, RGBA8, sRGB-encoded, red in the low
// byte) into the frame texture's 3D area (from column x0, row y0, the pictures' size; the rest,
// under the panels, dark): picture A, or A left of the split column and B (or the FLIP map)
// right of it, with a thin divider.
// fs_present: the frame texture onto the window, decoding sRGB where the window's format
// encodes it itself.

struct DisplayParams {
    // The pictures' size, and where they start in the frame.
    width: u32,
    height: u32,
    // First column of the right-hand picture; width or more: picture A only.
    split: u32,
    // 1: the target encodes sRGB itself (present to an *Srgb surface): decode first.
    decode_srgb: u32,
    x0: u32,
    y0: u32,
    _pad0: u32,
    _pad1: u32,
};

@group(0) @binding(0) var<uniform> params: DisplayParams;
@group(0) @binding(1) var<storage, read> picture_a: array<u32>;
@group(0) @binding(2) var<storage, read> picture_b: array<u32>;
@group(0) @binding(3) var frame: texture_2d<f32>;

@vertex
fn vs_main(@builtin(vertex_index) i: u32) -> @builtin(position) vec4<f32> {
    // One triangle that covers the viewport.
    let x = f32((i << 1u) & 2u);
    let y = f32(i & 2u);
    return vec4<f32>(2.0 * x - 1.0, 1.0 - 2.0 * y, 0.0, 1.0);
}

fn srgb_to_linear(c: vec3<f32>) -> vec3<f32> {
    let lo = c / 12.92;
    let hi = pow((c + 0.055) / 1.055, vec3<f32>(2.4));
    return select(hi, lo, c <= vec3<f32>(0.04045));
}

@fragment
fn fs_compose(@builtin(position) at: vec4<f32>) -> @location(0) vec4<f32> {
    let fx = u32(at.x);
    let fy = u32(at.y);
    if (fx < params.x0 || fy < params.y0 || fx - params.x0 >= params.width || fy - params.y0 >= params.height) {
        return vec4<f32>(0.08, 0.08, 0.08, 1.0);
    }
    let x = fx - params.x0;
    let y = fy - params.y0;
    let k = y * params.width + x;
    if (params.split < params.width && (x == params.split || x + 1u == params.split)) {
        return vec4<f32>(0.95, 0.95, 0.95, 1.0);
    }
    var p = picture_a[k];
    if (x > params.split) {
        p = picture_b[k];
    }
    return vec4<f32>(unpack4x8unorm(p).rgb, 1.0);
}

@fragment
fn fs_present(@builtin(position) at: vec4<f32>) -> @location(0) vec4<f32> {
    let c = textureLoad(frame, vec2<i32>(at.xy), 0);
    if (params.decode_srgb == 1u) {
        return vec4<f32>(srgb_to_linear(c.rgb), 1.0);
    }
    return vec4<f32>(c.rgb, 1.0);
}
