// Exclusive prefix sum of u32, in blocks of SCAN_BLOCK (256 threads × 8, staged in workgroup
// memory): cs_scan_blocks scans each block in place and writes its total to `sums`; the totals
// are scanned the same way, one level up, and cs_scan_add adds each block's offset back. A level's length is the least of its
// uniform's and of its entry in `lens` (w): the grid builds write theirs on the GPU
// (build.wgsl's scan_args, which are also the levels' indirect dispatches), the other scans
// bind one entry of u32::MAX.
#import params

struct ScanParams {
    n: u32,      // the level's length at most (the buffer's)
    entry: u32,  // the level's entry in lens
    _p1: u32,
    _p2: u32,
}

@group(0) @binding(0) var<uniform> S: ScanParams;
@group(0) @binding(1) var<storage, read_write> data: array<u32>;
@group(0) @binding(2) var<storage, read_write> sums: array<u32>;
@group(0) @binding(3) var<storage, read> lens: array<vec4u>;

const PER_THREAD: u32 = SCAN_BLOCK / WG;

// The block in workgroup memory, thread t's PER_THREAD elements at t · (PER_THREAD + 1): the
// loads and stores of the block are coalesced (element k by thread k mod WG), and the padding
// keeps the threads' runs of PER_THREAD in different banks.
var<workgroup> block_data: array<u32, WG * (PER_THREAD + 1u)>;
var<workgroup> tmp: array<u32, 256>;

fn scan_len() -> u32 {
    return min(S.n, lens[S.entry].w);
}

fn slot(k: u32) -> u32 {
    return k + k / PER_THREAD;
}

@compute @workgroup_size(256)
fn cs_scan_blocks(th: Thread) {
    let n = scan_len();
    let block = th.wid.x + th.wid.y * th.nwg.x;
    let first = block * SCAN_BLOCK;
    for (var j = 0u; j < PER_THREAD; j++) {
        let k = j * WG + th.lid;
        var x = 0u;
        if (first + k < n) {
            x = data[first + k];
        }
        block_data[slot(k)] = x;
    }
    workgroupBarrier();
    // Each thread's run, scanned exclusively in place.
    let run = th.lid * (PER_THREAD + 1u);
    var total = 0u;
    for (var j = 0u; j < PER_THREAD; j++) {
        let x = block_data[run + j];
        block_data[run + j] = total;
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
    for (var j = 0u; j < PER_THREAD; j++) {
        block_data[run + j] += before;
    }
    workgroupBarrier();
    for (var j = 0u; j < PER_THREAD; j++) {
        let k = j * WG + th.lid;
        if (first + k < n) {
            data[first + k] = block_data[slot(k)];
        }
    }
    if (th.lid == 255u && first < max(n, 1u)) {
        sums[block] = tmp[255];
    }
}

@compute @workgroup_size(256)
fn cs_scan_add(th: Thread) {
    let n = scan_len();
    let block = th.wid.x + th.wid.y * th.nwg.x;
    if (block * SCAN_BLOCK >= n) {
        return;
    }
    let add = sums[block];
    let first = block * SCAN_BLOCK;
    for (var j = 0u; j < PER_THREAD; j++) {
        let k = first + j * WG + th.lid;
        if (k < n) {
            data[k] += add;
        }
    }
}
