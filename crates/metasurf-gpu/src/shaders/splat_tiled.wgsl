// Tile-binned compute splatting (the default splat back end), as fast point and Gaussian-splat
// rasterisers do it. The image is cut into 16×16-pixel tiles:
//   cs_count   per splat: +1 on every tile its screen footprint (splat_footprint) overlaps;
//   (scan.wgsl: exclusive prefix sum of the tile counts = each tile's first list slot; the
//    sentinel past the last tile becomes the list length)
//   cs_scatter per splat: its index into each overlapped tile's list;
//   cs_render  one workgroup per tile, one thread per pixel: the tile's splats are staged through
//              workgroup memory 256 at a time, twice: first each pixel keeps its front-most disk
//              hit (the depth pass), then it sums the weights, normals and curvatures of the disks
//              within one atom radius behind that depth (the visibility test and alpha pass), in
//              registers with no atomics; then the shared shading (splat_pixel) writes the pixel.
// The passes are §7.6's, in the same order and with the same functions as the one-thread-per-
// splat back end (splat_depth/accumulate/shade.wgsl); only the data flow differs.
#import params
#import render

@group(0) @binding(0) var<uniform> R: RenderParams;
@group(0) @binding(1) var<storage, read> pos: array<vec4f>;
@group(0) @binding(2) var<storage, read> normal: array<vec4f>;
@group(0) @binding(3) var<storage, read_write> tile_start: array<atomic<u32>>;  // tiles + 1
@group(0) @binding(4) var<storage, read_write> tile_fill: array<atomic<u32>>;   // tiles
@group(0) @binding(5) var<storage, read_write> list: array<u32>;
@group(0) @binding(6) var<storage, read_write> image: array<u32>;
@group(0) @binding(7) var<storage, read> rep: array<vec4f>;  // w: σ (repulsion pass)

fn splat(i: u32) -> Splat {
    return make_splat(R, pos[i], normal[i], rep[i].w);
}

const TILE: i32 = 16;

fn tiles_x() -> u32 {
    return (R.width + 15u) / 16u;
}

fn tiles() -> u32 {
    return tiles_x() * ((R.height + 15u) / 16u);
}

// Splat i's pass over the tiles its footprint overlaps: count it (cs_count) or write its index
// into each tile's list (cs_scatter, after the scan).
fn bin(i: u32, scatter: bool) {
    let f = splat_footprint(R, splat(i));
    let cap = arrayLength(&list);
    for (var ty = f.lo.y / TILE; ty <= f.hi.y / TILE && f.lo.y <= f.hi.y; ty++) {
        for (var tx = f.lo.x / TILE; tx <= f.hi.x / TILE && f.lo.x <= f.hi.x; tx++) {
            let t = u32(ty) * tiles_x() + u32(tx);
            if (!scatter) {
                atomicAdd(&tile_start[t], 1u);
                continue;
            }
            let slot = atomicLoad(&tile_start[t]) + atomicAdd(&tile_fill[t], 1u);
            if (slot < cap) {
                list[slot] = i;
            }
        }
    }
}

@compute @workgroup_size(256)
fn cs_count(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u,
            @builtin(local_invocation_index) lid: u32) {
    let i = linear_id(wid, nwg, lid);
    if (i < R.n) {
        bin(i, false);
    }
}

@compute @workgroup_size(256)
fn cs_scatter(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u,
              @builtin(local_invocation_index) lid: u32) {
    let i = linear_id(wid, nwg, lid);
    if (i < R.n) {
        bin(i, true);
    }
}

var<workgroup> wg_pos: array<vec4f, 256>;     // p, r
var<workgroup> wg_normal: array<vec4f, 256>;  // n, k
var<workgroup> wg_rect: array<vec4i, 256>;  // the splat's footprint: lo.xy, hi.xy
var<workgroup> wg_range: vec2u;

// Thread lid copies splat list[base + lid] (if any) to workgroup memory, with its footprint.
fn stage(base: u32, count: u32, lid: u32) {
    if (lid < count) {
        let s = splat(list[base + lid]);
        wg_pos[lid] = vec4f(s.p, s.r);
        wg_normal[lid] = vec4f(s.n, s.k);
        let f = splat_footprint(R, s);
        wg_rect[lid] = vec4i(f.lo, f.hi);
    }
}

fn staged(k: u32) -> Splat {
    return Splat(wg_pos[k].xyz, wg_pos[k].w, wg_normal[k].xyz, wg_normal[k].w);
}

// The staged splat k's footprint holds pixel px (a cheap test before the ray–disk hit).
fn covers(k: u32, px: vec2i) -> bool {
    let r = wg_rect[k];
    return all(px >= r.xy) && all(px <= r.zw);
}

@compute @workgroup_size(16, 16)
fn cs_render(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u,
             @builtin(local_invocation_id) lid3: vec3u,
             @builtin(local_invocation_index) lid: u32) {
    let t = wid.x + wid.y * nwg.x;  // uniform over the workgroup
    if (t >= tiles()) {
        return;
    }
    if (lid == 0u) {
        let cap = arrayLength(&list);
        wg_range = vec2u(min(atomicLoad(&tile_start[t]), cap), min(atomicLoad(&tile_start[t + 1u]), cap));
    }
    let range = workgroupUniformLoad(&wg_range);
    let px = vec2u((t % tiles_x()) * 16u + lid3.x, (t / tiles_x()) * 16u + lid3.y);
    let inside = px.x < R.width && px.y < R.height;
    let pxi = vec2i(px);
    let d = pixel_ray(R, px);
    var front = inf_f32();
    for (var base = range.x; base < range.y; base += 256u) {
        let count = min(256u, range.y - base);
        stage(base, count, lid);
        workgroupBarrier();
        for (var k = 0u; k < count; k++) {
            if (!covers(k, pxi)) {
                continue;
            }
            let h = disk_hit(R, d, staged(k));
            if (h.x > 0.0) {
                front = min(front, h.x);
            }
        }
        workgroupBarrier();
    }
    var w = 0.0;
    var ns = vec3f(0.0);
    var ks = 0.0;
    for (var base = range.x; base < range.y; base += 256u) {
        let count = min(256u, range.y - base);
        stage(base, count, lid);
        workgroupBarrier();
        for (var k = 0u; k < count; k++) {
            if (!covers(k, pxi)) {
                continue;
            }
            let sk = staged(k);
            let h = disk_hit(R, d, sk);
            if (h.x > 0.0 && (h.x <= front + R.vis_offset || (R.flags & 2u) != 0u)) {
                let wk = splat_weight(sk, h.y);
                w += wk;
                ns += wk * sk.n;
                ks += clamp(wk * sk.k, -16.0, 16.0);
            }
        }
        workgroupBarrier();
    }
    if (inside) {
        image[px.y * R.width + px.x] = splat_pixel(R, d, front < inf_f32(), w, ns, ks);
    }
}
