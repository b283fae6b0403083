// The Euler position update p ← p + ṗ Δt (at most max_step long), or the dispersion/rescue target
// for particles the disperse pass moved, as metasurf_core::surface::integrate.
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
    if (t.w != 0.0) {
        pos[i] = vec4f(t.xyz, 0.0);
        return;
    }
    var d = vel[i].xyz * P.dt;
    if (!is_finite3(d)) { return; }
    let len = length(d);
    if (len > P.max_step) {
        d *= P.max_step / len;
    }
    pos[i] = vec4f(pos[i].xyz + d, 0.0);
}
