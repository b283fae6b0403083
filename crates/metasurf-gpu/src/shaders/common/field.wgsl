// The atom density field F (Eq. 1) and its derivatives, as metasurf_core::field computes them,
// over whichever atom lookup was spliced in as `atoms` (grid, inverted or traditional hash).
struct FieldSample {
    f: f32,
    grad: vec3f,
    hess_diag: vec3f,   // Hxx, Hyy, Hzz
    hess_off: vec3f,    // Hxy, Hxz, Hyz
    fq_qdot: f32,
    d_env: vec3f,
}

fn field_sample(x: vec3f) -> FieldSample {
    let r = P.h_a;
    let h2 = r * r;
    let q = atom_query(x, r);
    var f = 0.0;
    var grad = vec3f(0.0);
    var hd = vec3f(0.0);
    var ho = vec3f(0.0);
    var fq = 0.0;
    var env = vec3f(0.0);
    var ew = 0.0;
    for (var cz = q.lo.z; cz <= q.hi.z; cz++) {
        for (var cy = q.lo.y; cy <= q.hi.y; cy++) {
            for (var cx = q.lo.x; cx <= q.hi.x; cx++) {
                let blk = atom_block(q, vec3i(cx, cy, cz), x, r);
                for (var k = blk.x; k < blk.y; k++) {
                    let rr = x - atom_pos[k].xyz;
                    let r2 = dot(rr, rr);
                    if (r2 >= h2) {
                        continue;
                    }
                    let v = atom_vel[k].xyz;
                    let d = h2 - r2;
                    let gw = rr * (-6.0 * d * d);
                    f += d * d * d;
                    grad += gw;
                    hd += vec3f(-6.0 * d * d) + 24.0 * d * rr * rr;
                    ho += 24.0 * d * vec3f(rr.x * rr.y, rr.x * rr.z, rr.y * rr.z);
                    fq -= dot(gw, v);
                    let w = length(gw);
                    env += v * w;
                    ew += w;
                }
            }
        }
    }
    var d_env = vec3f(0.0);
    if (ew > 0.0) {
        d_env = env / ew;
    }
    return FieldSample(P.fa * f, P.fa * grad, P.fa * hd, P.fa * ho, P.fa * fq, d_env);
}

// |C| / |∇F| from C and |∇F|, as metasurf_core::surface::constrain::surface_distance_from:
// infinite where |∇F| vanishes or is below min_gradient (a plateau of F at the iso level).
fn surface_distance_from(c: f32, g: f32) -> f32 {
    if (g > 0.0 && g >= P.min_gradient) {
        return abs(c) / g;
    }
    return inf_f32();
}

// (F, ∇F) only.
fn field_value_grad(x: vec3f) -> vec4f {
    let r = P.h_a;
    let h2 = r * r;
    let q = atom_query(x, r);
    var acc = vec4f(0.0);
    for (var cz = q.lo.z; cz <= q.hi.z; cz++) {
        for (var cy = q.lo.y; cy <= q.hi.y; cy++) {
            for (var cx = q.lo.x; cx <= q.hi.x; cx++) {
                let blk = atom_block(q, vec3i(cx, cy, cz), x, r);
                for (var k = blk.x; k < blk.y; k++) {
                    let rr = x - atom_pos[k].xyz;
                    let r2 = dot(rr, rr);
                    if (r2 < h2) {
                        let d = h2 - r2;
                        acc += vec4f(d * d * d, rr * (-6.0 * d * d));
                    }
                }
            }
        }
    }
    return P.fa * acc;
}

// F only (the marching-cubes field pass).
fn field_value(x: vec3f) -> f32 {
    let r = P.h_a;
    let h2 = r * r;
    let q = atom_query(x, r);
    var f = 0.0;
    for (var cz = q.lo.z; cz <= q.hi.z; cz++) {
        for (var cy = q.lo.y; cy <= q.hi.y; cy++) {
            for (var cx = q.lo.x; cx <= q.hi.x; cx++) {
                let blk = atom_block(q, vec3i(cx, cy, cz), x, r);
                for (var k = blk.x; k < blk.y; k++) {
                    let rr = x - atom_pos[k].xyz;
                    let d = max(h2 - dot(rr, rr), 0.0);
                    f += d * d * d;
                }
            }
        }
    }
    return P.fa * f;
}

// Field::newton_step: project's step from a point where (F, ∇F) = fg, −C ∇F / |∇F|² shortened
// to max_step; zero where ∇F vanishes.
fn newton_step(fg: vec4f, max_step: f32) -> vec3f {
    let g2 = dot(fg.yzw, fg.yzw);
    if (!(g2 > 1e-30)) {
        return vec3f(0.0);
    }
    var s = fg.yzw * (-(fg.x - P.iso) / g2);
    let len = length(s);
    if (len > max_step) {
        s *= max_step / len;
    }
    return s;
}

// Field::project: damped Newton steps onto C = 0 (P.proj_iterations of them at most); returns
// (x, converged ? 1 : 0).
fn project(x0: vec3f, max_step: f32, tol: f32) -> vec4f {
    var x = x0;
    for (var it = 0u; it < P.proj_iterations; it++) {
        let fg = field_value_grad(x);
        let c = fg.x - P.iso;
        let g2 = dot(fg.yzw, fg.yzw);
        if (!(g2 > 1e-30)) {
            return vec4f(x, 0.0);
        }
        if (abs(c) / sqrt(g2) < tol) {
            return vec4f(x, 1.0);
        }
        x += newton_step(fg, max_step);
    }
    let fg = field_value_grad(x);
    let g = length(fg.yzw);
    return vec4f(x, select(0.0, 1.0, g > 0.0 && abs(fg.x - P.iso) / g < tol));
}

// field::tangent_frame (Duff et al. 2017).
fn tangent_frame_t1(n: vec3f) -> vec3f {
    let sg = select(-1.0, 1.0, n.z >= 0.0);
    let a = -1.0 / (sg + n.z);
    let b = n.x * n.y * a;
    return vec3f(1.0 + sg * n.x * n.x * a, sg * b, -sg * n.x);
}

fn tangent_frame_t2(n: vec3f) -> vec3f {
    let sg = select(-1.0, 1.0, n.z >= 0.0);
    let a = -1.0 / (sg + n.z);
    let b = n.x * n.y * a;
    return vec3f(b, sg + n.y * n.y * a, -n.y);
}

fn hess_mul(hd: vec3f, ho: vec3f, t: vec3f) -> vec3f {
    return vec3f(hd.x * t.x + ho.x * t.y + ho.y * t.z,
                 ho.x * t.x + hd.y * t.y + ho.z * t.z,
                 ho.y * t.x + ho.z * t.y + hd.z * t.z);
}
