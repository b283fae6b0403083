// The constrain pass (Listings 7-1 and 7-2, Eq. 2, 3, 7, 8) per surface particle, as
// metasurf_core::surface::constrain: one field evaluation gives F, ∇F, the Hessian, F^q·q̇ and
// D_env; D_rep is integrated with damping (Eq. 7); the constrained velocity of Eq. 2 keeps the
// particle on C = F − iso = 0. The same pass writes the outward normal, the curvature scalar of
// §7.6 (for the renderer) and the distance |C| / |∇F| (for dispersion and rescue).
#import params
#import grid
#import atoms
#import field

@group(0) @binding(0) var<uniform> P: SimParams;
@group(0) @binding(1) var<storage, read> pos: array<vec4f>;
@group(0) @binding(2) var<storage, read> force_sigma: array<vec4f>;
@group(0) @binding(3) var<storage, read_write> d_rep: array<vec4f>;
@group(0) @binding(4) var<storage, read_write> vel: array<vec4f>;
@group(0) @binding(5) var<storage, read_write> normal: array<vec4f>;
@group(0) @binding(6) var<storage, read_write> distance: array<f32>;
// The order in which threads take particles: the particle grid's cell order (neighbouring threads
// then read the same atoms, which the caches serve), or the identity.
@group(0) @binding(7) var<storage, read> order: array<u32>;

@compute @workgroup_size(256)
fn cs_main(th: Thread) {
    let k = thread_id(th);
    if (k >= P.n) { return; }
    let i = order[k];
    let x = pos[i].xyz;
    let s = field_sample(x);
    // A tracking substep adds no repulsion impulse: D_rep only decays (SurfaceParticles::track).
    let impulse = select(P.dt, 0.0, P.tracking == 1u);
    let dr = (d_rep[i].xyz + force_sigma[i].xyz * impulse) * max(0.0, 1.0 - P.damping * P.dt);
    let c = s.f - P.iso;
    let d = s.d_env + dr;
    let g2 = max(dot(s.grad, s.grad), P.eps * P.eps);
    let v = d - s.grad * ((dot(s.grad, d) + s.fq_qdot + P.feedback * c) / g2);
    d_rep[i] = vec4f(dr, 0.0);
    vel[i] = vec4f(v, 0.0);
    let g = length(s.grad);
    if (g > 0.0) {
        let n = -s.grad / g;
        let t = tangent_frame_t1(n) * P.splat_radius;
        let tt = t - n * dot(n, t);
        normal[i] = vec4f(n, -dot(tt, hess_mul(s.hess_diag, s.hess_off, tt)) / g);
        distance[i] = surface_distance_from(c, g);
    } else {
        normal[i] = vec4f(0.0);
        distance[i] = inf_f32();
    }
}
