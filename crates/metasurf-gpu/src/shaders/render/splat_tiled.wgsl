// Tile-binned compute splatting (the default splat back end), as fast point and Gaussian-splat
// rasterisers do it. The image is cut into 16×16-pixel tiles:
//   cs_count   per splat: +1 on every tile its screen footprint (splat_footprint) overlaps;
//   (scan.wgsl: exclusive prefix sum of the tile counts = each tile's first list slot; the
//    sentinel past the last tile becomes the list length)
//   cs_scatter per splat: its index into each overlapped tile's list;
//   cs_render  one workgroup per tile: the tile's depth and alpha buffers live in workgroup memory;
//              the threads take the tile's splats 256 at a time (every splat, where the tile's
//              list passes the lists' capacity: the count grew since the renderer last read it
//              back, and it grows the lists for the next frames) and each blends its splat over the
//              pixels of its footprint in the tile, twice: first the front-most disk hit per pixel
//              (the depth pass), then the weights, normals and curvatures of the disks within one
//              atom radius behind that depth (the visibility test and alpha pass), in 16.16 fixed
//              point with workgroup atomics; then each thread shades one pixel (splat_pixel). No
//              global atomics per pixel, and the sums (integers) match the atomic back end's.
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
@group(0) @binding(7) var<storage, read> force_sigma: array<vec4f>;  // w: σ (repulsion pass)
@group(0) @binding(8) var<storage, read_write> depth: array<f32>;  // front hit per pixel (+∞: none)

fn splat(i: u32) -> Splat {
    return make_splat(R, pos[i], normal[i], force_sigma[i].w);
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
            // Guarded by the tile's own range, so a footprint computed differently from cs_count's
            // can never write into the next tile's list.
            let slot = atomicLoad(&tile_start[t]) + atomicAdd(&tile_fill[t], 1u);
            if (slot < min(atomicLoad(&tile_start[t + 1u]), cap)) {
                list[slot] = i;
            }
        }
    }
}

@compute @workgroup_size(256)
fn cs_count(th: Thread) {
    let i = thread_id(th);
    if (i < R.n) {
        bin(i, false);
    }
}

@compute @workgroup_size(256)
fn cs_scatter(th: Thread) {
    let i = thread_id(th);
    if (i < R.n) {
        bin(i, true);
    }
}

var<workgroup> wg_depth: array<atomic<u32>, 256>;  // front-most hit distance per pixel (bits)
var<workgroup> wg_acc: array<atomic<i32>, 1280>;   // per pixel: w, w n, w k in 16.16 fixed point
var<workgroup> wg_range: vec3u;  // the tile's list (start, end), and 1 where it was cut short

// Splat s over the pixels of its footprint within the tile at `org`: the depth pass keeps the
// nearest hit per pixel; the alpha pass adds the weights of the hits that pass the visibility
// test. Workgroup-memory atomics, integer so the sums do not depend on the order.
fn blend(s: Splat, org: vec2i, alpha: bool) {
    let f = splat_footprint(R, s);
    let lo = max(f.lo, org);
    let hi = min(f.hi, org + vec2i(TILE - 1));
    for (var y = lo.y; y <= hi.y; y++) {
        for (var x = lo.x; x <= hi.x; x++) {
            let h = splat_hit(R, s, vec2i(x, y));
            if (h.x <= 0.0) {
                continue;
            }
            let l = u32((y - org.y) * TILE + (x - org.x));
            if (!alpha) {
                atomicMin(&wg_depth[l], bitcast<u32>(h.x));
                continue;
            }
            if (visible(R, h.x, bitcast<f32>(atomicLoad(&wg_depth[l])))) {
                let terms = splat_terms(s, h.y);
                for (var k = 0u; k < 5u; k++) {
                    atomicAdd(&wg_acc[5u * l + k], terms[k]);
                }
            }
        }
    }
}

@compute @workgroup_size(16, 16)
fn cs_render(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u,
             @builtin(local_invocation_id) lid3: vec3u,
             @builtin(local_invocation_index) lid: u32) {
    let t = wid.x + wid.y * nwg.x;  // uniform over the workgroup
    if (t >= tiles()) { return; }
    if (lid == 0u) {
        let cap = arrayLength(&list);
        let end = atomicLoad(&tile_start[t + 1u]);
        wg_range = vec3u(min(atomicLoad(&tile_start[t]), cap), min(end, cap), select(0u, 1u, end > cap));
    }
    atomicStore(&wg_depth[lid], 0x7f800000u);
    for (var k = 0u; k < 5u; k++) {
        atomicStore(&wg_acc[5u * lid + k], 0);
    }
    let range = workgroupUniformLoad(&wg_range);  // also the barrier after the clears
    let org = vec2i(i32(t % tiles_x()) * TILE, i32(t / tiles_x()) * TILE);
    if (range.z == 0u) {
        for (var e = range.x + lid; e < range.y; e += 256u) {
            blend(splat(list[e]), org, false);
        }
        workgroupBarrier();
        for (var e = range.x + lid; e < range.y; e += 256u) {
            blend(splat(list[e]), org, true);
        }
    } else {
        // The list was cut short: every splat, through the same blends (a splat whose
        // footprint misses the tile adds nothing; the sums are integers, so the order does not
        // matter and the picture is the lists' own).
        for (var i = lid; i < R.n; i += 256u) {
            blend(splat(i), org, false);
        }
        workgroupBarrier();
        for (var i = lid; i < R.n; i += 256u) {
            blend(splat(i), org, true);
        }
    }
    workgroupBarrier();
    let px = vec2u(org) + lid3.xy;
    if (px.x < R.width && px.y < R.height) {
        let a = vec4f(f32(atomicLoad(&wg_acc[5u * lid])), f32(atomicLoad(&wg_acc[5u * lid + 1u])),
                      f32(atomicLoad(&wg_acc[5u * lid + 2u])),
                      f32(atomicLoad(&wg_acc[5u * lid + 3u]))) / FIXED;
        let k = f32(atomicLoad(&wg_acc[5u * lid + 4u])) / FIXED;
        let covered = atomicLoad(&wg_depth[lid]) != 0x7f800000u;
        image[px.y * R.width + px.x] = splat_pixel(R, pixel_ray(R, px), covered, a.x, a.yzw, k);
        depth[px.y * R.width + px.x] = select(bitcast<f32>(0x7f800000u),
                                              bitcast<f32>(atomicLoad(&wg_depth[lid])),
                                              covered && a.x > 1e-3);
    }
}
