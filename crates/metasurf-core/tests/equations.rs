//! The chapter's equations against analytic values and finite differences, on fresh random inputs.

use metasurf_core::atoms::hash::{HashKind, HashParams};
use metasurf_core::atoms::{AtomIndex, AtomStructure, Atoms};
use metasurf_core::field::{curvature_scalar, tangent_frame, Field, FieldParams};
use metasurf_core::rng::Rng;
use metasurf_core::surface::{
    constrained_velocity, initial_placement, repulsion, SurfaceParams, SurfaceParticles,
};
use metasurf_core::DVec3;

/// A fresh seed per run (nanoseconds of the clock), printed so a failure can be replayed with
/// METASURF_SEED.
fn seed() -> u32 {
    let s = std::env::var("METASURF_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or_else(|| {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.subsec_nanos())
            .unwrap_or(1)
    });
    eprintln!("METASURF_SEED={s}");
    s
}

/// Surface parameters at the library defaults, for `count` particles of target spacing `spacing`.
fn surface_params(count: usize, spacing: f64) -> SurfaceParams {
    toml::from_str(&format!("count = {count}\nspacing = {spacing}")).expect("valid surface params")
}

fn params() -> FieldParams {
    FieldParams { h_a: 0.3, s_a: 0.01, iso: 1.0 }
}

fn random_atoms(rng_seed: u32, n: usize) -> Atoms {
    Atoms::random_in_box(n, DVec3::ZERO, DVec3::splat(1.0), rng_seed)
}

/// A point where F > 0, i.e. inside some atom's support.
fn point_in_support(field: &Field, rng: &mut Rng) -> DVec3 {
    loop {
        let x = rng.vec3() * 1.2 - DVec3::splat(0.1);
        if field.value_grad(x).0 > 0.05 {
            return x;
        }
    }
}

#[test]
fn gradient_and_hessian_of_f_match_central_differences() {
    let s = seed();
    let atoms = random_atoms(s, 60);
    let index = AtomIndex::build(&atoms, params().h_a, AtomStructure::BruteForce);
    let field = Field::new(params(), &index);
    let mut rng = Rng::new(s ^ 1);
    let e = 1e-5;
    let mut checked = 0;
    while checked < 50 {
        let x = point_in_support(&field, &mut rng);
        // Central differences of F's gradient are inaccurate within a few steps of a kernel's
        // support border, where the third derivative jumps; test the smooth interior.
        if atoms.pos.iter().any(|a| ((x - *a).length() - params().h_a).abs() < 1e-3) {
            continue;
        }
        checked += 1;
        let smp = field.sample(x);
        for (a, axis) in DVec3::AXES.iter().enumerate() {
            let fd =
                (field.value_grad(x + *axis * e).0 - field.value_grad(x - *axis * e).0) / (2.0 * e);
            assert!(
                (fd - smp.grad[a]).abs() < 1e-6 * (1.0 + smp.grad.length()),
                "∂F/∂x{a}: {fd} vs {}",
                smp.grad[a]
            );
            let gfd =
                (field.value_grad(x + *axis * e).1 - field.value_grad(x - *axis * e).1) / (2.0 * e);
            let col = smp.hess.col(a);
            assert!(
                (gfd - col).length() < 1e-5 * (1.0 + col.length()),
                "Hessian column {a}: {gfd} vs {col}"
            );
        }
    }
}

#[test]
fn fq_qdot_is_the_time_derivative_of_f_under_atom_motion() {
    let s = seed();
    let atoms = random_atoms(s, 40);
    let index = AtomIndex::build(&atoms, params().h_a, AtomStructure::BruteForce);
    let field = Field::new(params(), &index);
    let mut rng = Rng::new(s ^ 2);
    let e = 1e-6;
    let moved = |sign: f64| {
        let pos = atoms.pos.iter().zip(&atoms.vel).map(|(p, v)| *p + *v * (sign * e)).collect();
        AtomIndex::build(
            &Atoms { pos, vel: atoms.vel.clone() },
            params().h_a,
            AtomStructure::BruteForce,
        )
    };
    let (plus, minus) = (moved(1.0), moved(-1.0));
    for _ in 0..50 {
        let x = point_in_support(&field, &mut rng);
        let fd = (Field::new(params(), &plus).value_grad(x).0
            - Field::new(params(), &minus).value_grad(x).0)
            / (2.0 * e);
        let got = field.sample(x).fq_qdot;
        assert!((fd - got).abs() < 1e-6 * (1.0 + got.abs()), "{fd} vs {got}");
    }
}

#[test]
fn grid_inverted_traditional_and_brute_force_agree_even_with_collisions() {
    let s = seed();
    let atoms = random_atoms(s, 400);
    let p = params();
    let brute = AtomIndex::build(&atoms, p.h_a, AtomStructure::BruteForce);
    let mut indices = vec![
        AtomIndex::build(&atoms, p.h_a, AtomStructure::Grid),
        AtomIndex::build(&atoms, p.h_a, AtomStructure::InvertedHash),
        AtomIndex::build(&atoms, p.h_a, AtomStructure::TraditionalHash),
    ];
    // Tiny tables (many collisions) and several cell sizes, both constructions.
    for cell in [p.h_a / 4.0, p.h_a / 2.5, p.h_a, 1.7 * p.h_a] {
        for buckets in [3, 31, 4099] {
            for kind in [HashKind::Inverted, HashKind::Traditional] {
                let hp = HashParams { cell_size: cell, offset: 100.0, buckets };
                indices.push(AtomIndex::build_hash(&atoms, p.h_a, kind, Some(hp)));
            }
        }
    }
    let reference = Field::new(p, &brute);
    let mut rng = Rng::new(s ^ 3);
    for _ in 0..300 {
        let x = rng.vec3() * 1.6 - DVec3::splat(0.3);
        let want = reference.sample(x);
        for idx in &indices {
            let got = Field::new(p, idx).sample(x);
            assert_eq!(got.neighbours, want.neighbours, "neighbour count at {x}");
            assert!((got.f - want.f).abs() <= 1e-12 * (1.0 + want.f.abs()));
            assert!((got.grad - want.grad).length() <= 1e-12 * (1.0 + want.grad.length()));
            assert!((got.d_env - want.d_env).length() <= 1e-12 * (1.0 + want.d_env.length()));
        }
    }
}

#[test]
fn equation_2_is_tangent_on_a_static_surface_and_feedback_pulls_c_to_zero() {
    let s = seed();
    let mut atoms = random_atoms(s, 60);
    atoms.vel.iter_mut().for_each(|v| *v = DVec3::ZERO);
    let index = AtomIndex::build(&atoms, params().h_a, AtomStructure::BruteForce);
    let field = Field::new(params(), &index);
    let mut rng = Rng::new(s ^ 4);
    let phi = 10.0;
    let mut on_surface = 0;
    for _ in 0..200 {
        let x = point_in_support(&field, &mut rng);
        let smp = field.sample(x);
        if smp.grad.length() < 1e-3 {
            continue;
        }
        let c = smp.f - params().iso;
        let d = rng.vec3() * 2.0 - DVec3::ONE;
        let v = constrained_velocity(smp.grad, smp.fq_qdot, c, d, phi, 0.0);
        // dC/dt along ṗ is exactly −φ C (Eq. 2 with F^q·q̇ = 0 here).
        assert!((smp.grad.dot(v) + phi * c).abs() < 1e-9 * (1.0 + phi * c.abs()));
        // Moving along ṗ changes C at the rate −φ C (central difference).
        let dt = 1e-7 / (1.0 + v.length());
        let dc = (field.value_grad(x + v * dt).0 - field.value_grad(x - v * dt).0) / (2.0 * dt);
        assert!(
            (dc + phi * c).abs() < 1e-5 * (1.0 + v.length() * smp.grad.length()),
            "{dc} vs {}",
            -phi * c
        );
        // On the surface (project first) the velocity is tangent.
        let (y, ok) = field.project(x, 0.1, 1e-12, 50);
        if ok {
            let sy = field.sample(y);
            let vy = constrained_velocity(sy.grad, sy.fq_qdot, sy.f - params().iso, d, phi, 0.0);
            assert!(vy.dot(sy.grad).abs() < 1e-8 * sy.grad.length() * (1.0 + vy.length()));
            on_surface += 1;
        }
    }
    assert!(on_surface > 50, "too few points projected onto the surface: {on_surface}");
}

#[test]
fn uniformly_moving_fluid_carries_its_particles_along() {
    let s = seed();
    let mut rng = Rng::new(s);
    let u = rng.vec3() * 2.0 - DVec3::ONE;
    let mut atoms = random_atoms(s, 60);
    atoms.vel.iter_mut().for_each(|v| *v = u);
    let index = AtomIndex::build(&atoms, params().h_a, AtomStructure::InvertedHash);
    let field = Field::new(params(), &index);
    for _ in 0..100 {
        let x = point_in_support(&field, &mut rng);
        let smp = field.sample(x);
        assert!(
            (smp.d_env - u).length() < 1e-12 * u.length().max(1.0),
            "D_env {} vs {u}",
            smp.d_env
        );
        // With D = D_env, C = 0 and no repulsion, Eq. 2 returns the fluid velocity exactly.
        let v = constrained_velocity(smp.grad, smp.fq_qdot, 0.0, smp.d_env, 5.0, 0.0);
        assert!((v - u).length() < 1e-9 * (1.0 + u.length()), "{v} vs {u}");
    }
}

#[test]
fn one_atom_gives_a_sphere_of_the_radius_computed_by_hand() {
    // F(r) = s_a · 315/(64 π h⁹) · (h² − r²)³ = iso. With h = 1, s_a = 1 and
    // iso = 315/(64 π) · 0.75³ the radius is r = √(1 − 0.75) = 0.5.
    let iso = 315.0 / (64.0 * std::f64::consts::PI) * 0.75f64.powi(3);
    let fp = FieldParams { h_a: 1.0, s_a: 1.0, iso };
    assert!((fp.single_atom_radius().expect("reachable") - 0.5).abs() < 1e-12);
    let centre = DVec3::new(0.3, -0.2, 0.1);
    let atoms = Atoms { pos: vec![centre], vel: vec![DVec3::ZERO] };
    let sp = surface_params(400, (std::f64::consts::PI / 400.0).sqrt()); // sphere area / n
                                                                         // Start off the surface: placement on a sphere of radius 0.7 instead of 0.5.
    let pos = initial_placement(&atoms, 400, 0.7);
    let mut surf = SurfaceParticles::from_positions(sp, pos, seed());
    let index = AtomIndex::build(&atoms, 1.0, AtomStructure::InvertedHash);
    let field = Field::new(fp, &index);
    for _ in 0..200 {
        surf.step(&field, 0.01, 0.0);
    }
    for p in &surf.pos {
        let r = (*p - centre).length();
        assert!((r - 0.5).abs() < 1e-6, "radius {r}");
        // The outward normal −∇F/|∇F| is radial, and the curvature scalar along a tangent t of
        // length 0.1 is |t|²/R = 0.02.
        let smp = field.sample(*p);
        let n = -smp.grad.normalize();
        assert!((n - (*p - centre) / r).length() < 1e-9);
        let t = tangent_frame(n).0 * 0.1;
        assert!((curvature_scalar(smp.grad, smp.hess, t) - 0.01 / r).abs() < 1e-9);
    }
}

#[test]
fn repulsion_is_minus_the_gradient_of_sigma() {
    let s = seed();
    let mut rng = Rng::new(s);
    let pos: Vec<DVec3> = (0..300).map(|_| rng.vec3()).collect();
    let (h, sp) = (0.2, 0.7);
    let (sigma, force) = repulsion(&pos, h, sp);
    let kernel = metasurf_core::kernels::Spiky::new(h);
    let sigma_at = |x: DVec3, skip: usize| {
        pos.iter()
            .enumerate()
            .filter(|(j, _)| *j != skip)
            .map(|(_, p)| sp * kernel.value(x - *p))
            .sum::<f64>()
    };
    let e = 1e-6;
    for i in 0..pos.len() {
        let want = sigma_at(pos[i], usize::MAX);
        assert!((sigma[i] - want).abs() < 1e-9 * (1.0 + want), "σ[{i}]");
        let mut fd = DVec3::ZERO;
        for a in 0..3 {
            let ax = DVec3::AXES[a] * e;
            fd[a] = -(sigma_at(pos[i] + ax, i) - sigma_at(pos[i] - ax, i)) / (2.0 * e);
        }
        assert!(
            (fd - force[i]).length() < 1e-4 * (1.0 + fd.length()),
            "f[{i}]: {fd} vs {}",
            force[i]
        );
    }
}

#[test]
fn vanishing_gradient_neither_blows_up_nor_loses_the_particle() {
    // Eight atoms on a cube's corners: ∇F = 0 at the centre (F > iso there), and a particle far
    // outside every atom's support (F = 0, ∇F = 0).
    let mut pos = Vec::new();
    for i in 0..8 {
        pos.push(DVec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64) * 0.25);
    }
    let atoms = Atoms { vel: vec![DVec3::ZERO; 8], pos };
    let fp = FieldParams { h_a: 0.3, s_a: 0.05, iso: 1.0 };
    let index = AtomIndex::build(&atoms, fp.h_a, AtomStructure::InvertedHash);
    let field = Field::new(fp, &index);
    let centre = DVec3::splat(0.125);
    let (f_c, g_c) = field.value_grad(centre);
    assert!(g_c.length() < 1e-9 && f_c > fp.iso, "F {f_c}, |∇F| {}", g_c.length());
    let mut start = initial_placement(&atoms, 200, 0.1);
    start.push(centre);
    start.push(DVec3::splat(5.0));
    let sp = surface_params(start.len(), 0.03);
    let mut surf = SurfaceParticles::from_positions(sp, start, seed());
    for _ in 0..100 {
        surf.step(&field, 0.01, 0.0);
        assert!(surf.pos.iter().all(|p| p.is_finite()));
    }
    assert_eq!(surf.len(), 202);
    for p in &surf.pos {
        let (f, g) = field.value_grad(*p);
        assert!(
            g.length() > 0.0 && (f - fp.iso).abs() / g.length() < 1e-3 * fp.h_a,
            "particle at {p} is off the surface"
        );
    }
}

#[test]
fn hole_filling_gives_particles_to_a_component_that_has_none() {
    // Two separate one-atom spheres; all particles start on the first. Dispersion and repulsion
    // never reach the second (the chapter's §7.7 weakness); hole filling does.
    let iso = 315.0 / (64.0 * std::f64::consts::PI) * 0.75f64.powi(3); // radius 0.5 at h = 1
    let fp = FieldParams { h_a: 1.0, s_a: 1.0, iso };
    let atoms = Atoms { pos: vec![DVec3::ZERO, DVec3::X * 3.0], vel: vec![DVec3::ZERO; 2] };
    let index = AtomIndex::build(&atoms, 1.0, AtomStructure::InvertedHash);
    let field = Field::new(fp, &index);
    let only_first = Atoms { pos: vec![DVec3::ZERO], vel: vec![DVec3::ZERO] };
    let n = 1000;
    let pos = initial_placement(&only_first, n, 0.5);
    let mut surf = SurfaceParticles::from_positions(
        surface_params(n, (2.0 * std::f64::consts::PI / n as f64).sqrt()),
        pos,
        seed(),
    );
    for _ in 0..20 {
        surf.step(&field, 0.01, 0.0);
    }
    let r = surf.params.splat_radius();
    let refs =
        metasurf_core::quality::isosurface::reference_samples(&field, &atoms, 0.1, 4000, seed());
    let uncovered: Vec<DVec3> = refs
        .points
        .iter()
        .copied()
        .filter(|x| surf.pos.iter().all(|p| (*p - *x).length() >= r))
        .collect();
    assert!(
        uncovered.iter().all(|x| (*x - DVec3::X * 3.0).length() < 0.51),
        "only the second sphere is bare"
    );
    assert!(
        uncovered.len() > 1500,
        "about half the reference points are bare: {}",
        uncovered.len()
    );
    let densest = surf.sigma.iter().copied().fold(0.0, f64::max);
    let before = surf.pos.clone();
    let moved =
        surf.fill_holes(&uncovered, &metasurf_core::surface::StepConstants::new(&surf.params, &fp));
    assert_eq!(moved, (n as f64 * metasurf_core::surface::FILL_MAX_FRACTION) as usize);
    let changed: Vec<usize> = (0..n).filter(|&i| surf.pos[i] != before[i]).collect();
    assert_eq!(changed.len(), moved);
    for (a, &i) in changed.iter().enumerate() {
        assert!(
            ((surf.pos[i] - DVec3::X * 3.0).length() - 0.5).abs() < 1e-6,
            "moved onto the second sphere"
        );
        for &j in &changed[a + 1..] {
            assert!((surf.pos[i] - surf.pos[j]).length() >= r, "filled points are a splat apart");
        }
    }
    assert!(changed.iter().any(|&i| surf.sigma[i] == densest), "the densest particle is a donor");
}
