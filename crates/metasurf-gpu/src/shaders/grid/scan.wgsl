// Exclusive prefix sum of u32, in blocks of 1024 (256 threads × 4): cs_scan_blocks scans each
// block in place and writes its total to `sums`; the totals are scanned the same way, one level
// up, and cs_scan_add adds each block's offset back.
#import params

@group(0) @binding(0) var<uniform> S: LenParams;
@group(0) @binding(1) var<storage, read_write> data: array<u32>;
@group(0) @binding(2) var<storage, read_write> sums: array<u32>;

var<workgroup> tmp: array<u32, 256>;

@compute @workgroup_size(256)
fn cs_scan_blocks(th: Thread) {
    let block = th.wid.x + th.wid.y * th.nwg.x;
    let base = block * 1024u + th.lid * 4u;
    var v: array<u32, 4>;
    var total = 0u;
    for (var j = 0u; j < 4u; j++) {
        var x = 0u;
        if (base + j < S.n) {
            x = data[base + j];
        }
        v[j] = total;
        total += x;
    }
    tmp[th.lid] = total;
    workgroupBarrier();
    // Hillis-Steele inclusive scan of the 256 thread totals.
    for (var off = 1u; off < 256u; off <<= 1u) {
        var add = 0u;
        if (th.lid >= off) {
            add = tmp[th.lid - off];
        }
        workgroupBarrier();
        tmp[th.lid] += add;
        workgroupBarrier();
    }
    let before = tmp[th.lid] - total;
    for (var j = 0u; j < 4u; j++) {
        if (base + j < S.n) {
            data[base + j] = before + v[j];
        }
    }
    if (th.lid == 255u && block * 1024u < max(S.n, 1u)) {
        sums[block] = tmp[255];
    }
}

@compute @workgroup_size(256)
fn cs_scan_add(th: Thread) {
    let block = th.wid.x + th.wid.y * th.nwg.x;
    let add = sums[block];
    let base = block * 1024u + th.lid * 4u;
    for (var j = 0u; j < 4u; j++) {
        if (base + j < S.n) {
            data[base + j] += add;
        }
    }
}
