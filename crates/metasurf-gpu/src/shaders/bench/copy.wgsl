// A plain streaming copy, 16 bytes per thread: the card's achievable bandwidth, measured in the
// same run as the passes it is compared with.
#import params

@group(0) @binding(0) var<uniform> C: LenParams;
@group(0) @binding(1) var<storage, read> src: array<vec4f>;
@group(0) @binding(2) var<storage, read_write> dst: array<vec4f>;

@compute @workgroup_size(256)
fn cs_main(th: Thread) {
    let i = thread_id(th);
    if (i < C.n) {
        dst[i] = src[i];
    }
}
