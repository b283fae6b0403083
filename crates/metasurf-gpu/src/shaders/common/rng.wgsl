// Counter-based random numbers, line for line the CPU's metasurf_core::rng.
fn pcg_hash(v: u32) -> u32 {
    let state = v * 747796405u + 2891336453u;
    let word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

fn rng_bits(seed: u32, stream: u32, counter: u32) -> u32 {
    return pcg_hash(seed ^ pcg_hash(stream ^ pcg_hash(counter)));
}

// A uniform number in [0, 1) (f32 rounding can give 1.0 only for the top 128 bit patterns, which
// is why indices come from rng_index instead).
fn rng_uniform(seed: u32, stream: u32, counter: u32) -> f32 {
    return f32(rng_bits(seed, stream, counter) >> 8u) * (1.0 / 16777216.0);
}

// floor(bits · n / 2³²): the high word of a 32×32-bit product, as rng::index computes it.
fn mul_hi(a: u32, b: u32) -> u32 {
    let a0 = a & 0xffffu;
    let a1 = a >> 16u;
    let b0 = b & 0xffffu;
    let b1 = b >> 16u;
    let p00 = a0 * b0;
    let p01 = a0 * b1;
    let p10 = a1 * b0;
    let p11 = a1 * b1;
    let mid = (p00 >> 16u) + (p01 & 0xffffu) + (p10 & 0xffffu);
    return p11 + (p01 >> 16u) + (p10 >> 16u) + (mid >> 16u);
}

fn rng_index(seed: u32, stream: u32, counter: u32, n: u32) -> u32 {
    return mul_hi(rng_bits(seed, stream, counter), n);
}

fn unit_vector(u: f32, v: f32) -> vec3f {
    let z = 1.0 - 2.0 * u;
    let r = sqrt(max(1.0 - z * z, 0.0));
    let phi = 6.283185307179586 * v;
    return vec3f(r * cos(phi), r * sin(phi), z);
}
