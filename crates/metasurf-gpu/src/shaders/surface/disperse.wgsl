// Global dispersion (Listing 7-4, Eq. 9–12) and the rescue of particles that left the surface, as
// SurfaceParticles::disperse. Every decision reads the state of this step only (positions, σ,
// normals, distances), so the pass is order-independent: a moved particle's new position goes to
// `target` (w = 1) and the integrate pass applies it. Random numbers come from the counter-based
// generator of common/rng.wgsl, bit for bit the CPU's.
#import params
#import grid
#import rng
#import atoms
#import field

@group(0) @binding(0) var<uniform> P: SimParams;
@group(0) @binding(1) var<storage, read> pos: array<vec4f>;
@group(0) @binding(2) var<storage, read> normal: array<vec4f>;
@group(0) @binding(3) var<storage, read> distance: array<f32>;
@group(0) @binding(4) var<storage, read> force_sigma: array<vec4f>;
@group(0) @binding(5) var<storage, read_write> timer: array<f32>;
@group(0) @binding(6) var<storage, read_write> target_pos: array<vec4f>;
@group(0) @binding(7) var<storage, read_write> d_rep: array<vec4f>;
@group(0) @binding(8) var<storage, read_write> vel: array<vec4f>;
// [dispersed, rescued, unprojected, lost] this step, then the same four summed over all steps.
@group(0) @binding(9) var<storage, read_write> stats: array<atomic<u32>, 8>;

const STREAM_COMPARE: u32 = 1u;
const STREAM_ANGLE: u32 = 2u;
const STREAM_RESCUE: u32 = 4u;

fn on_surface(i: u32) -> bool {
    return distance[i] <= P.rescue_dist;
}

fn pick(i: u32, s: u32, attempt: u32) -> u32 {
    let key = P.seed ^ pcg_hash(P.step ^ pcg_hash(s * 64u + attempt));
    return min(rng_index(key, i, s, P.n), P.n - 1u);
}

fn border_point(q: u32, u: f32) -> vec4f {
    let nq = normal[q].xyz;
    var t1 = vec3f(1.0, 0.0, 0.0);
    var t2 = vec3f(0.0, 1.0, 0.0);
    if (dot(nq, nq) > 0.0) {
        t1 = tangent_frame_t1(nq);
        t2 = tangent_frame_t2(nq);
    }
    let a = 6.283185307179586 * u;
    let x = pos[q].xyz + (t1 * cos(a) + t2 * sin(a)) * P.h_p;
    return project(x, P.proj_max_step, P.proj_tol);
}

// 0 stay, 1 disperse, 2 rescue; result.xyz = new position, result.w = converged.
struct Move {
    kind: u32,
    x: vec4f,
}

fn decide(i: u32, fire: bool) -> Move {
    let angle = rng_uniform(P.seed ^ STREAM_ANGLE, i, P.step);
    if (!on_surface(i)) {
        // In the area mode a particle at ∇F ≈ 0 (a plateau of F, an infinite distance) is not
        // rescued: the fate pass removes it unless its projection converges near
        // (metasurf_core::surface::disperse).
        if (P.count_mode != 0u && !(distance[i] < inf_f32())) {
            return Move(0u, vec4f(0.0));
        }
        let here = project(pos[i].xyz, P.proj_max_step, P.proj_tol);
        if (here.w > 0.0) {
            return Move(2u, here);
        }
        // In the area count mode the fate pass removes it instead.
        if (P.count_mode != 0u) {
            return Move(0u, vec4f(0.0));
        }
        for (var attempt = 0u; attempt < 8u; attempt++) {
            let q = pick(i, STREAM_RESCUE, attempt);
            if (q != i && on_surface(q)) {
                return Move(2u, border_point(q, angle));
            }
        }
        return Move(0u, vec4f(0.0));
    }
    if (P.dispersion != 0u && fire) {
        let q = pick(i, STREAM_COMPARE, 0u);
        if (q != i && on_surface(q) && force_sigma[i].w - force_sigma[q].w > P.threshold) {
            return Move(1u, border_point(q, angle));
        }
    }
    return Move(0u, vec4f(0.0));
}

@compute @workgroup_size(256)
fn cs_main(th: Thread) {
    let i = thread_id(th);
    if (i >= P.n) { return; }
    var t = timer[i] - P.dt;
    let fire = t <= 0.0;
    if (fire) {
        t += P.disp_interval;
    }
    timer[i] = t;
    let m = decide(i, fire);
    if (m.kind == 0u) {
        target_pos[i] = vec4f(0.0);
        return;
    }
    let slot = m.kind - 1u;
    atomicAdd(&stats[slot], 1u);
    atomicAdd(&stats[4u + slot], 1u);
    if (!is_finite3(m.x.xyz)) {
        target_pos[i] = vec4f(0.0);
        return;
    }
    if (m.x.w == 0.0) {
        atomicAdd(&stats[2], 1u);
        atomicAdd(&stats[6], 1u);
    }
    target_pos[i] = vec4f(m.x.xyz, 1.0);
    d_rep[i] = vec4f(0.0);
    // The surface's own velocity at the new point (Eq. 2 with D = D_env), so the integration
    // keeps it on the moving surface.
    let s = field_sample(m.x.xyz);
    let c = s.f - P.iso;
    let g2 = max(dot(s.grad, s.grad), P.eps * P.eps);
    let v = s.d_env - s.grad * ((dot(s.grad, s.d_env) + s.fq_qdot + P.feedback * c) / g2);
    vel[i] = vec4f(select(vec3f(0.0), v, is_finite3(v)), 0.0);
}
