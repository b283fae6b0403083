// The Euler position update p ← p + ṗ Δt (at most max_step long), from the dispersion/rescue
// target for particles the disperse pass moved, as metasurf_core::surface::integrate.
#import params

@group(0) @binding(0) var<uniform> P: SimParams;
@group(0) @binding(1) var<storage, read_write> pos: array<vec4f>;
@group(0) @binding(2) var<storage, read> vel: array<vec4f>;
@group(0) @binding(3) var<storage, read> target_pos: array<vec4f>;

@compute @workgroup_size(256)
fn cs_main(th: Thread) {
    let i = thread_id(th);
    if (i >= P.n) { return; }
    let t = target_pos[i];
    var x = pos[i].xyz;
    if (t.w != 0.0) {
        x = t.xyz;
    }
    var d = vel[i].xyz * P.dt;
    if (is_finite3(d)) {
        let len = length(d);
        if (len > P.max_step) {
            d *= P.max_step / len;
        }
        x += d;
    }
    pos[i] = vec4f(x, 0.0);
}
