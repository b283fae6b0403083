//! The GPU fluid (position-based fluids, `metasurf_gpu::fluid`) against its CPU twin
//! (`metasurf_core::source::pbf`) on fresh random inputs, and on its own over long runs.
//!
//! Pass by pass: GPU outputs are poisoned (NaN) first and every element is checked. Floats are f32
//! on the GPU against f64 on the CPU from the same f32-rounded inputs, and must agree to 1e-3 of
//! the element's magnitude plus 1e-3 of the array's RMS magnitude; positions are compared as
//! displacements over the substep, densities as ρ − ρ0, so the tolerance is relative to what
//! the pass changed, not to the coordinates.

#![allow(clippy::unwrap_used)] // tests: a failed call is a failed test

use glam::DVec3;
use metasurf_core::atoms::Atoms;
use metasurf_core::rng::Rng;
use metasurf_core::source::pbf::{
    compression, fluid_depth, fluid_depth_in_cells, neighbours, PbfFluid, PbfParams,
};
use metasurf_core::source::sph::{Attractor, Container, SphParams};
use metasurf_gpu::device::write;
use metasurf_gpu::fluid::{GpuFluid, MAX_NEIGHBOURS};
use metasurf_gpu::GpuContext;

mod common;
use common::{check_scalars_within, check_vectors_within, ctx, round, seed};

/// Finite and within the box, up to the f32 rounding of its walls.
fn inside(p: DVec3, lo: DVec3, hi: DVec3) -> bool {
    let e = DVec3::splat(1e-6);
    p.is_finite() && p.cmpge(lo - e).all() && p.cmple(hi + e).all()
}

fn fluid_params() -> SphParams {
    SphParams::water(0.05)
}

/// `m` atoms at random, 1.4× denser than the rest lattice (so the constraint acts), some outside
/// the container (the first clamp acts), with random velocities.
fn random_fluid(seed: u32, m: usize, container: Container, iterations: u32) -> PbfFluid {
    let mut rng = Rng::new(seed);
    let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.next_f64();
    let side = 0.045 * (m as f64).cbrt();
    let pos: Vec<DVec3> =
        (0..m).map(|_| DVec3::new(u(-0.02, side), u(-0.02, side), u(-0.02, side))).collect();
    let vel: Vec<DVec3> =
        (0..m).map(|_| DVec3::new(u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0))).collect();
    let mut p = fluid_params();
    p.attractors = vec![Attractor {
        centre: [0.5 * side, 0.5 * side, 0.5 * side],
        strength: 20.0,
        axis: [1.0, 0.0, 0.0],
        amplitude: 0.1,
        period: 0.7,
    }];
    let pbf = PbfParams { iterations, ..Default::default() };
    let atoms = Atoms { pos: round(&pos), vel: round(&vel) };
    let mut f = PbfFluid::new(p, pbf, container, atoms);
    f.time = 0.3;
    f
}

fn containers(side: f64) -> [Container; 3] {
    [
        Container::Box { min: [0.0; 3], max: [side; 3] },
        Container::Cylinder {
            centre: [0.5 * side, 0.5 * side],
            radius: 0.5 * side,
            bottom: 0.0,
            top: Some(side),
        },
        Container::Open,
    ]
}

/// Poisons the GPU's outputs (positions it writes, velocities, λ, densities).
fn poison(ctx: &GpuContext, g: &GpuFluid) {
    let m = g.m as usize;
    write(&ctx.queue, &g.lambda, &vec![f32::NAN; m]);
    write(&ctx.queue, &g.density, &vec![f32::NAN; m]);
    write(&ctx.queue, &g.nbr, &vec![u32::MAX; m * g.slots as usize]);
    write(&ctx.queue, &g.nbr_count, &vec![u32::MAX; m]);
}

/// Per-element slack of the pass-by-pass check, from the CPU reference's own conditioning.
struct Slack {
    rho: Vec<f64>,
    lambda: Vec<f64>,
    pos: Vec<DVec3>,
    vel: Vec<DVec3>,
}

/// How far the CPU reference's results move when every position the GPU keeps in an f32 buffer
/// (x*, and the positions after each Jacobi iteration) is moved to a random neighbouring f32;
/// `ULPS_SLACK` times that is allowed on top of the fixed tolerance.
///
/// Random atoms (Poisson packing, up to 2.4× the rest density) include a few whose second
/// Jacobi iteration is ill-conditioned: seed 43761456 gave atom 1571 (on the cylinder's floor,
/// where the first iteration clamped it) a displacement 1.2e-4 from the CPU's, 1.5× the fixed
/// tolerance, and rounding the positions to neighbouring f32s moves the CPU's own result there
/// by 1.8e-4. With one iteration, or in the box, the same seed stays under 0.02 of the fixed
/// tolerance. The slack is measured, not guessed: it is near zero where the f64 results do not
/// depend on the f32 rounding of the positions.
const ULPS_SLACK: f64 = 4.0;

type Substep = (Vec<f64>, Vec<f64>, Vec<DVec3>, Vec<DVec3>);

fn conditioning<F>(seed: u32, iterations: u32, substep: &F, base: &Substep) -> Slack
where
    F: Fn(&mut dyn FnMut(&mut [DVec3])) -> Substep,
{
    let m = base.0.len();
    let mut slack = Slack {
        rho: vec![0.0; m],
        lambda: vec![0.0; m],
        pos: vec![DVec3::ZERO; m],
        vel: vec![DVec3::ZERO; m],
    };
    if iterations < 2 {
        // One iteration has no second pass to carry the rounding: the fixed tolerance alone.
        return slack;
    }
    let (rho, lambda, pos, vel) = base;
    let mut rng = Rng::new(seed);
    for _ in 0..2 {
        let mut ulp = |x: f64| {
            let f = x as f32;
            f64::from(if rng.next_f64() < 0.5 { f.next_down() } else { f.next_up() })
        };
        let mut jitter = |p: &mut [DVec3]| {
            for q in p {
                *q = DVec3::new(ulp(q.x), ulp(q.y), ulp(q.z));
            }
        };
        let (r2, l2, p2, v2) = substep(&mut jitter);
        for k in 0..m {
            let s = &mut slack;
            s.rho[k] = s.rho[k].max(ULPS_SLACK * (r2[k] - rho[k]).abs());
            s.lambda[k] = s.lambda[k].max(ULPS_SLACK * (l2[k] - lambda[k]).abs());
            s.pos[k] = s.pos[k].max((p2[k] - pos[k]).abs() * ULPS_SLACK);
            s.vel[k] = s.vel[k].max((v2[k] - vel[k]).abs() * ULPS_SLACK);
        }
    }
    let most = |v: &[DVec3]| v.iter().map(|d| d.max_element()).fold(0.0f64, f64::max);
    let moved = slack.pos.iter().filter(|d| d.max_element() > 1e-9).count();
    eprintln!(
        "conditioning slack: displacement ≤ {:.2e} ({moved} atoms over 1e-9), velocity ≤ {:.2e}",
        most(&slack.pos),
        most(&slack.vel)
    );
    slack
}

#[test]
fn every_fluid_pass_matches_the_cpu_reference() {
    let ctx = ctx();
    let s = seed();
    let m = 3000;
    for (k, container) in containers(0.045 * (m as f64).cbrt()).into_iter().enumerate() {
        for iterations in [1, 2] {
            eprintln!("{container:?}, {iterations} iteration(s)");
            let mut cpu = random_fluid(s.wrapping_add(k as u32), m, container.clone(), iterations);
            let mut gpu = GpuFluid::new(&ctx.device, &cpu).unwrap();
            poison(&ctx, &gpu);
            let dt = cpu.pbf.substep;
            let x0 = cpu.atoms.pos.clone();
            // The CPU substep pass by pass, keeping the last λ.
            let pred = cpu.predict(dt);
            let nbrs = neighbours(&pred, cpu.constants.h);
            // `round` moves the positions as their f32 storage would (nothing, for the result).
            let substep = |round: &mut dyn FnMut(&mut [DVec3])| {
                let mut cur = pred.clone();
                let (mut rho, mut lambda) = (Vec::new(), Vec::new());
                for _ in 0..iterations {
                    round(&mut cur);
                    (rho, lambda) = cpu.lambda(&cur, &nbrs);
                    cur = cpu.delta(&cur, &nbrs, &lambda);
                }
                let (pos, vel) = cpu.update(&cur, &nbrs, dt);
                (rho, lambda, pos, vel)
            };
            let base = substep(&mut |_| {});
            let mut slack = conditioning(s ^ 0x5eed, iterations, &substep, &base);
            let (rho, lambda, pos, vel) = base;
            gpu.step(&ctx.device, &ctx.queue, dt);
            // The neighbour counts first: an atom with more than the lists keep would make the
            // passes below differ for a known reason.
            let most = gpu.most_neighbours(&ctx.device, &ctx.queue).unwrap();
            let cpu_most = nbrs.iter().map(|n| n.len()).max().unwrap_or(0);
            eprintln!("most neighbours: GPU {most}, CPU {cpu_most} (room for {})", gpu.slots);
            assert_eq!(gpu.slots, MAX_NEIGHBOURS, "a small fluid keeps every slot");
            assert_eq!(most as usize, cpu_most, "the neighbour counts");
            assert!(most <= gpu.slots, "neighbours lost");
            // Every list, atom by atom (the lists were poisoned): exactly, but for pairs whose
            // distance is within f32 rounding of h (the GPU tests f32 positions against h).
            let g_nbrs = gpu.read_neighbours(&ctx.device, &ctx.queue).unwrap();
            let h = cpu.constants.h;
            let (mut borderline, mut wrong) = (Vec::new(), Vec::new());
            for a in 0..m {
                let (g, c) = (&g_nbrs[a], &nbrs[a]);
                for &b in
                    g.iter().filter(|b| !c.contains(b)).chain(c.iter().filter(|b| !g.contains(b)))
                {
                    let d = pred[a].distance(pred[b as usize]);
                    if (d - h).abs() <= 1e-5 * h {
                        borderline.extend([a, b as usize]);
                    } else {
                        wrong.push((a, b, d / h));
                    }
                }
            }
            assert!(
                wrong.is_empty(),
                "neighbours differ (atom, neighbour, distance / h): {wrong:?}"
            );
            // A pair within rounding of h is listed on one side only. Its terms vanish at the
            // grid's positions, but not once the iterations have moved the pair closer: XSPH
            // then gave one such atom (seed 677564558, one iteration) a velocity 0.18 m/s off
            // the CPU's, and with two iterations an atom two neighbours away 0.6 % off. So
            // such pairs' atoms and the atoms within `iterations` neighbours of them are left
            // out of the value checks below (a NaN still fails there).
            let mut exempt = vec![false; m];
            let mut ring = borderline.clone();
            for &a in &ring {
                exempt[a] = true;
            }
            for _ in 0..iterations {
                let mut next = Vec::new();
                for &a in &ring {
                    for &b in nbrs[a].iter().chain(&g_nbrs[a]) {
                        if !std::mem::replace(&mut exempt[b as usize], true) {
                            next.push(b as usize);
                        }
                    }
                }
                ring = next;
            }
            for a in (0..m).filter(|&a| exempt[a]) {
                slack.rho[a] = f64::INFINITY;
                slack.lambda[a] = f64::INFINITY;
                slack.pos[a] = DVec3::INFINITY;
                slack.vel[a] = DVec3::INFINITY;
            }
            eprintln!(
                "neighbour lists: {} entries of pairs within 1e-5 h of h differ; {} atoms left out of the value checks",
                borderline.len() / 2,
                exempt.iter().filter(|&&e| e).count()
            );
            let (atoms, density) = gpu.read(&ctx.device, &ctx.queue).unwrap();
            let g_lambda = gpu.read_lambda(&ctx.device, &ctx.queue).unwrap();
            check_scalars_within("lambda", &g_lambda, &lambda, &slack.lambda);
            let excess = |d: &[f64]| d.iter().map(|r| r - 1000.0).collect::<Vec<_>>();
            check_scalars_within("density - rest", &excess(&density), &excess(&rho), &slack.rho);
            let moved = |p: &[DVec3]| p.iter().zip(&x0).map(|(a, b)| *a - *b).collect::<Vec<_>>();
            check_vectors_within("displacement", &moved(&atoms.pos), &moved(&pos), &slack.pos);
            check_vectors_within("velocity", &atoms.vel, &vel, &slack.vel);
            assert!(lambda.iter().filter(|&&l| l < 0.0).count() > m / 4, "the constraint acts");
        }
    }
}

/// 12 × 6 × 12 atoms of the rest lattice in a box, 2.5 s on the GPU: v_rms averaged over
/// 2–2.5 s (issue 12's bar, 0.01 m/s), the compression, and every atom inside. With XSPH c = 0.7
/// lavapipe gave 0.0064 m/s (2026-12-18; 0.0148 with the former 0.3, which this test could only
/// hold to 0.025); see `PbfParams::xsph`.
#[test]
fn a_resting_pool_comes_to_rest_on_the_gpu() {
    let ctx = ctx();
    let b = Container::Box { min: [0.0; 3], max: [0.6, 1.0, 0.6] };
    let atoms = Atoms::lattice([12, 6, 12], 0.05);
    let cpu = PbfFluid::new(fluid_params(), PbfParams::default(), b, atoms);
    let mut gpu = GpuFluid::new(&ctx.device, &cpu).unwrap();
    let n = cpu.atoms.len() as f64;
    let mut vrms = 0.0;
    for s in 0..250 {
        gpu.step(&ctx.device, &ctx.queue, 0.01);
        if s >= 200 {
            let (atoms, _) = gpu.read(&ctx.device, &ctx.queue).unwrap();
            vrms += (atoms.vel.iter().map(|v| v.length_squared()).sum::<f64>() / n).sqrt() / 50.0;
        }
    }
    let (atoms, density) = gpu.read(&ctx.device, &ctx.queue).unwrap();
    let (mean, max) = compression(&density, 1000.0);
    eprintln!("GPU pool: v_rms {vrms:.4} m/s, compression mean {mean:.4} max {max:.4}");
    assert!(atoms.pos.iter().all(|&p| inside(p, DVec3::ZERO, DVec3::new(0.6, 1.0, 0.6))));
    assert!(vrms <= 0.01, "v_rms {vrms}");
    assert!(mean <= 0.01, "mean compression {mean}");
}

/// `fluid.depth` over the grid of a substep: the deepest fluid that the live scene's substep
/// follows. `depth` runs it after one substep of `cpu` on the GPU and returns the GPU's depth,
/// the CPU twin's over the GPU's own grid (`fluid_depth_in_cells`) and the reference's
/// `fluid_depth` over the GPU's atoms.
fn gpu_depth(ctx: &GpuContext, cpu: &PbfFluid, dt: f64) -> (f64, f64, f64) {
    let mut gpu = GpuFluid::new(&ctx.device, cpu).unwrap();
    gpu.step(&ctx.device, &ctx.queue, dt);
    let mut timer = metasurf_gpu::device::timing::PassTimer::new(&ctx.device, &ctx.queue, false, 0);
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    gpu.encode_depth(&mut enc, &mut timer);
    timer.end_pass();
    gpu.request_top_speed(&ctx.device, &ctx.queue, enc);
    let depth = gpu.top_speed(&ctx.device, true).unwrap().depth;
    let (starts, dims, cell) = gpu.read_grid(&ctx.device, &ctx.queue).unwrap();
    let g = DVec3::from(cpu.params.gravity);
    let twin = fluid_depth_in_cells(&starts, dims, cell, g);
    let (atoms, _) = gpu.read(&ctx.device, &ctx.queue).unwrap();
    (depth, twin, fluid_depth(&atoms.pos, g, cpu.params.spacing))
}

/// The GPU's depth equals its CPU twin's over the same grid (to f32 rounding) on fresh random
/// atoms, under gravity along each axis and with none; and on lattice columns of N atoms it
/// reads N spacings deep, as `fluid_depth` does, to within a cell less or two more.
#[test]
fn the_gpu_depth_matches_its_cpu_twin_and_the_columns_depth() {
    let ctx = ctx();
    let s = seed();
    for (k, g) in
        [[0.0, -9.81, 0.0], [9.81, 0.0, 0.0], [0.0, 3.0, -9.81], [0.0; 3]].iter().enumerate()
    {
        let mut cpu = random_fluid(s.wrapping_add(k as u32), 3000, Container::Open, 2);
        cpu.params.gravity = *g;
        cpu.params.attractors.clear();
        let (gpu, twin, _) = gpu_depth(&ctx, &cpu, 1.0 / 240.0);
        eprintln!("seed {s}, gravity {g:?}: depth GPU {gpu:.5} m, CPU twin {twin:.5} m");
        assert!((gpu - twin).abs() <= 1e-5 * twin.max(1e-3), "gravity {g:?}: {gpu} vs {twin}");
        assert_eq!(gpu > 0.0, g != &[0.0; 3], "gravity {g:?}: {gpu}");
    }
    for n in [6usize, 20, 40] {
        let dx = 0.05;
        let b = Container::Box { min: [0.0; 3], max: [0.6, 2.5 * n as f64 * dx, 0.6] };
        let cpu =
            PbfFluid::new(fluid_params(), PbfParams::default(), b, Atoms::lattice([10, n, 10], dx));
        let (gpu, twin, reference) = gpu_depth(&ctx, &cpu, 1.0 / 240.0);
        eprintln!("column {n}: depth GPU {gpu:.4} m, twin {twin:.4}, fluid_depth {reference:.4}, N spacings {:.4}", n as f64 * dx);
        assert!((gpu - twin).abs() <= 1e-5 * twin, "column {n}: {gpu} vs {twin}");
        let cell = 0.5 * cpu.constants.h;
        let within = gpu >= reference - cell - 1e-6 && gpu <= reference + 2.0 * cell + 1e-6;
        assert!(within, "column {n}: {gpu} vs {reference}");
    }
}

/// A column released in a long box spreads: the substep that its depth asked for at the start
/// grows as the depth falls, on the CPU reference (`PbfFluid::step`) and in the live scene on
/// the GPU (`fluid.depth`, read back with the top speeds).
#[test]
fn the_substep_follows_the_depth_as_the_fluid_spreads() {
    let dx = 0.01;
    let b = Container::Box { min: [0.0; 3], max: [1.2, 0.8, 0.06] };
    let mut cpu = PbfFluid::new(
        SphParams::water(dx),
        PbfParams::default(),
        b,
        Atoms::lattice([12, 40, 6], dx),
    );
    let start = cpu.pbf.substep;
    let depth = cpu.depth();
    for _ in 0..40 {
        cpu.step(0.01);
    }
    eprintln!(
        "CPU: depth {depth:.3} -> {:.3} m, substep 1/{:.0} -> 1/{:.0} s",
        cpu.depth(),
        1.0 / start,
        1.0 / cpu.pbf.substep
    );
    assert!(start < cpu.depth_rule.longest, "the start's depth must bind: 1/{}", 1.0 / start);
    assert!(cpu.pbf.substep > 1.2 * start, "1/{} -> 1/{}", 1.0 / start, 1.0 / cpu.pbf.substep);

    let src = "name = \"column\"\ndt = 0.01\nseed = 3\n[field]\nh_a = 0.02\ns_a = 2.5e-6\niso = 0.5\n\
         [surface]\ncount = 512\nspacing = 0.005\n[sph]\nsolver = \"pbf\"\n[sph.fluid]\nspacing = 0.01\n\
         gravity = [0.0, -9.81, 0.0]\n[sph.container]\nkind = \"box\"\nmin = [0.0, 0.0, 0.0]\n\
         max = [1.2, 0.8, 0.06]\n[[sph.fill]]\nshape = \"box\"\nmin = [0.0, 0.0, 0.0]\n\
         max = [0.12, 0.4, 0.06]\n";
    let scene = metasurf_core::scene::Scene::parse(src, "column.toml").unwrap();
    let ctx = ctx();
    let mut live =
        metasurf_gpu::live::LiveScene::new(&ctx, scene, metasurf_gpu::GpuOptions::default())
            .unwrap();
    let start = live.fluid.pbf.substep;
    let depth = live.speeds.depth;
    for _ in 0..40 {
        live.step().unwrap();
    }
    live.surface.wait().unwrap();
    eprintln!(
        "GPU: depth {depth:.3} -> {:.3} m, substep 1/{:.0} -> 1/{:.0} s",
        live.speeds.depth,
        1.0 / start,
        1.0 / live.fluid.pbf.substep
    );
    assert!(
        start < live.fluid.depth_rule.longest,
        "the start's depth must bind: 1/{}",
        1.0 / start
    );
    assert!(live.speeds.depth > 0.0 && live.speeds.depth < 0.8 * depth, "{}", live.speeds.depth);
    let sub = live.fluid.pbf.substep;
    assert!(sub > 1.2 * start, "1/{} -> 1/{}", 1.0 / start, 1.0 / sub);
}

/// A live scene stepped with nothing read back between steps plans each step from speeds at
/// most a step old: where the GPU runs behind, `LiveScene::plan` waits for a reading that a
/// later request had to skip (planned from older ones, `dam-break-1m` at full size took too few
/// substeps as it sped up and tore: 6.8 % holes at 0.2 s on an H200). Lavapipe finishes each
/// step before the next is planned, so the GPU's lag is played by `hold_readings` (a reading
/// arrives only where waited for); without the wait this fails at the third step, its reading
/// two steps late.
#[test]
fn a_live_scene_plans_from_speeds_at_most_a_step_old() {
    let ctx = ctx();
    let mut live = metasurf_gpu::live::LiveScene::new(
        &ctx,
        pbf_dam_break(1024, "area"),
        metasurf_gpu::GpuOptions::default(),
    )
    .unwrap();
    live.fluid.hold_readings = true;
    let mut lagged = 0;
    for step in 0..60 {
        live.step().unwrap();
        let skipped = live.fluid.speed_skipped();
        assert!(skipped <= 1, "step {step}: the pending reading is {skipped} steps late");
        lagged += u32::from(skipped == 1);
    }
    eprintln!("steps ending with the reading a step late: {lagged} of 60");
    assert!(lagged >= 29, "the hold must have made readings late: {lagged}");
}

/// A dam break (8 × 8 × 5 atoms released at one end of a box) for 10⁴ substeps of 1/120 s:
/// no atom non-finite or outside the box, and at the end it has come to rest.
#[test]
fn ten_thousand_substeps_of_a_dam_break_stay_finite_inside_and_come_to_rest() {
    let ctx = ctx();
    let atoms = Atoms::lattice([8, 8, 5], 0.05);
    let (lo, hi) = (DVec3::ZERO, DVec3::new(1.0, 0.8, 0.25));
    let b = Container::Box { min: lo.to_array(), max: hi.to_array() };
    let cpu = PbfFluid::new(fluid_params(), PbfParams::default(), b, atoms);
    let mut gpu = GpuFluid::new(&ctx.device, &cpu).unwrap();
    let n = cpu.atoms.len() as f64;
    // 100 substeps per submission; a check every 10 submissions.
    for chunk in 0..100 {
        gpu.step(&ctx.device, &ctx.queue, 100.0 * cpu.pbf.substep);
        if chunk % 10 == 9 {
            let (atoms, density) = gpu.read(&ctx.device, &ctx.queue).unwrap();
            let inside = atoms.pos.iter().all(|&p| inside(p, lo, hi));
            assert!(inside, "substep {}: an atom non-finite or outside", (chunk + 1) * 100);
            assert!(
                atoms.vel.iter().all(|v| v.is_finite()) && density.iter().all(|d| d.is_finite())
            );
        }
    }
    assert_eq!(gpu.substeps, 10_000);
    let (atoms, density) = gpu.read(&ctx.device, &ctx.queue).unwrap();
    let vrms = (atoms.vel.iter().map(|v| v.length_squared()).sum::<f64>() / n).sqrt();
    let (mean, max) = compression(&density, 1000.0);
    eprintln!("dam break after 10^4 substeps: v_rms {vrms:.4} m/s, compression mean {mean:.4} max {max:.4}");
    assert!(vrms <= 0.01, "v_rms {vrms}");
    assert!(mean <= 0.01, "mean compression {mean}");
}

/// A small dam break on the PBF solver (1,040 atoms), `count` surface particles, `mode` count mode.
fn pbf_dam_break(count: usize, mode: &str) -> metasurf_core::scene::Scene {
    let src = format!(
        "name = \"pbf-test\"\ndt = 0.01\nseed = 3\n[field]\nh_a = 0.05\ns_a = 1.5625e-5\niso = 0.5\n\
         [surface]\ncount = {count}\nspacing = 0.0105\ncount_mode = \"{mode}\"\n\
         [sph]\nsolver = \"pbf\"\n[sph.fluid]\nspacing = 0.025\ngravity = [0.0, -9.81, 0.0]\n\
         [sph.container]\nkind = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [0.8, 0.6, 0.2]\n\
         [[sph.fill]]\nshape = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [0.25, 0.35, 0.2]\n"
    );
    metasurf_core::scene::Scene::parse(&src, "pbf-test.toml").unwrap()
}

/// The live scene's surface reads the fluid's buffers in place (nothing uploaded) and steps
/// exactly as a surface over the same atoms uploaded from the CPU does (whole substeps, and
/// tracking ones in the area mode): `LiveScene::step` records the fluid substeps and the
/// surface steps in one submission, each surface step over its own uniform
/// (`GpuSurfaceParticles::begin_steps`), and the other surface takes a submission a step.
#[test]
fn a_live_scene_reads_the_fluid_in_place_and_steps_as_the_uploaded_atoms_do() {
    use metasurf_core::source::AtomSource;
    use metasurf_core::surface::SurfaceParticles;
    use metasurf_gpu::live::LiveScene;
    use metasurf_gpu::{AtomStructure, GpuOptions, GpuSurfaceParticles, NeighbourSearch, Pass};
    let ctx = ctx();
    // The area mode also with tracking substeps (the fluid's substeps after the step's first).
    for (mode, tracking) in [("fixed", false), ("area", false), ("area", true)] {
        let mut scene = pbf_dam_break(2048, mode);
        scene.surface.tracking_substeps = tracking;
        let o = GpuOptions {
            atoms: AtomStructure::Grid,
            neighbours: NeighbourSearch::Grid,
            timing: false,
        };
        let mut live = LiveScene::new(&ctx, scene.clone(), o).unwrap();
        let AtomSource::Pbf(cpu) = AtomSource::from_scene(&scene).unwrap() else { panic!("pbf") };
        let placement =
            SurfaceParticles::new(scene.surface.clone(), scene.field, &cpu.atoms, scene.seed);
        let mut other = GpuSurfaceParticles::new(
            &ctx,
            &scene.surface,
            &scene.field,
            &placement.pos,
            &cpu.atoms,
            scene.seed,
            o,
        )
        .unwrap();
        let dt = scene.dt;
        let mut mirror = GpuFluid::new(&ctx.device, &cpu).unwrap();
        for step in 0..8 {
            // The live step by hand: per substep, the fluid (a second GPU fluid from the same
            // start, which stays equal), then the surface over its motion, uploaded.
            live.step().unwrap();
            let k = live.last_fluid_substeps;
            assert!(k > 1, "the test covers substeps");
            // Slow atoms: one surface step per fluid substep (the substeps within one are
            // `a_fast_drop_takes_surface_substeps_and_stays_covered`'s).
            assert_eq!(live.last_surface_substeps, 1, "step {step}");
            for j in 0..k {
                mirror.step(&ctx.device, &ctx.queue, dt / k as f64);
                other.upload_atoms(&mirror.read_motion(&ctx.device, &ctx.queue).unwrap()).unwrap();
                other.set_atom_travel(live.last_atom_travel);
                // The step's first surface step is whole; with tracking substeps, the others
                // track.
                if j == 0 || !scene.surface.tracking_substeps {
                    other.step(dt / k as f64).unwrap();
                } else {
                    other.track(dt / k as f64, true).unwrap();
                }
            }
            let mut end = mirror.read_motion(&ctx.device, &ctx.queue).unwrap();
            // The positions in the order that the motion has (the GPU's).
            end.pos = mirror.read_in_gpu_order(&ctx.device, &ctx.queue).unwrap().0.pos;
            other.upload_atoms(&end).unwrap();
            other.run(&[Pass::AtomGrid], dt).unwrap();
            if mode == "area" {
                other.fate(dt).unwrap();
            }
            assert_eq!(live.surface.atoms.last_upload_bytes, 0, "the live scene uploads nothing");
            let (a, b) = (live.surface.read_positions().unwrap(), other.read_positions().unwrap());
            assert_eq!(a.len(), b.len(), "{mode}, step {step}: count");
            assert!(a == b, "{mode}, step {step}: the positions differ");
        }
        eprintln!(
            "{mode}, tracking {tracking}: {} particles after 8 steps, equal",
            live.surface.read_positions().unwrap().len()
        );
    }
}

/// A PBF block of 8 × 8 × 8 atoms (spacing 0.025 m, h_a = 0.05) at one end of a box 2.4 m long,
/// 2,048 surface particles in the `mode` count mode; `more` follows the block's fill (its
/// velocity, further fills).
fn block_in_a_long_box(name: &str, mode: &str, more: &str) -> metasurf_core::scene::Scene {
    let toml = format!(
        "name = \"{name}\"\ndt = 0.01\nseed = 5\n[field]\nh_a = 0.05\ns_a = 1.5625e-5\niso = 0.5\n\
         [surface]\ncount = 2048\nspacing = 0.0105\ncount_mode = \"{mode}\"\n\
         [sph]\nsolver = \"pbf\"\n[sph.fluid]\nspacing = 0.025\ngravity = [0.0, -9.81, 0.0]\n\
         [sph.container]\nkind = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [2.4, 0.6, 0.2]\n\
         [[sph.fill]]\nshape = \"box\"\nmin = [0.05, 0.0, 0.0]\nmax = [0.25, 0.2, 0.2]\n{more}"
    );
    metasurf_core::scene::Scene::parse(&toml, &format!("{name}.toml")).unwrap()
}

/// `surface.fate_interval` in a live scene: the fate pass runs after the step that completes
/// each interval (the count changes there and only there), over the time since the last.
#[test]
fn a_live_scene_runs_the_fate_pass_once_per_fate_interval() {
    use metasurf_gpu::live::LiveScene;
    use metasurf_gpu::{AtomStructure, GpuOptions, NeighbourSearch};
    let ctx = ctx();
    let mut scene = block_in_a_long_box("falling", "area", "");
    scene.surface.fate_interval = 0.03;
    let o =
        GpuOptions { atoms: AtomStructure::Grid, neighbours: NeighbourSearch::Grid, timing: false };
    let mut live = LiveScene::new(&ctx, scene, o).unwrap();
    let mut last = live.surface.count().unwrap();
    let mut changed_at_passes = 0;
    for step in 1..=9u32 {
        live.step().unwrap();
        let due = step % 3 == 0;
        let want = if due { 0.0 } else { f64::from(step % 3) * 0.01 };
        assert!(
            (live.fate_clock.elapsed - want).abs() < 1e-9,
            "step {step}: {}",
            live.fate_clock.elapsed
        );
        let n = live.surface.count().unwrap();
        if !due {
            assert_eq!(n, last, "step {step}: the count changed without a fate pass");
        } else if n != last {
            changed_at_passes += 1;
        }
        last = n;
    }
    assert!(changed_at_passes > 0, "no fate pass changed the count");
}

/// A block of fluid thrown sideways at 10 m/s (1 h_a per fluid substep, as at the scenes' full
/// size): the fluid's largest speed comes back from the GPU (at least the largest |motion| read
/// back), the live scene takes several surface steps per fluid substep (`atom_travel` 0.25),
/// and from 0.06 s on (the placement has settled) the surface stays on the fluid and covers it
/// by issue 10's bars. Measured (lavapipe, 2026-12-17): 5–6 surface steps per substep, holes
/// ≤ 0.02 %, adherence RMS ≤ 0.006 h_a; with one step per substep (as before) the holes were
/// 0.545 % at 0.06 s.
#[test]
fn a_fast_block_takes_surface_substeps_and_stays_covered() {
    use metasurf_gpu::live::LiveScene;
    use metasurf_gpu::{AtomStructure, GpuOptions, NeighbourSearch};
    let ctx = ctx();
    let scene = block_in_a_long_box("thrown", "area", "velocity = [10.0, 0.0, 0.0]\n");
    let o =
        GpuOptions { atoms: AtomStructure::Grid, neighbours: NeighbourSearch::Grid, timing: false };
    let mut live = LiveScene::new(&ctx, scene, o).unwrap();
    let mut most = 1;
    for step in 1..=12 {
        live.step().unwrap();
        most = most.max(live.last_surface_substeps);
        if step == 1 {
            // The speed read back: the largest |motion| of the step's substeps, at least the
            // last substep's (which is what read_motion gives).
            let (d, q) = (&ctx.device, &ctx.queue);
            let top = live.fluid.top_speed(d, true).expect("the speed came back");
            let motion = live.fluid.read_motion(d, q).unwrap();
            let last = motion.max_speed();
            assert!(top.all >= last * (1.0 - 1e-6) && top.all < 1.5 * last, "{top:?}, last {last}");
            // The block moves as one: its dense atoms are as fast as any, and no faster.
            assert!(top.dense <= top.all && top.dense >= 0.9 * top.all, "{top:?}");
            live.speeds = top;
        }
        if step % 3 == 0 {
            let m = live.metrics().unwrap();
            eprintln!(
                "t {:.2}: {} surface steps per substep, count {} holes {:.4} % adherence rms {:.4} h_a, off {}",
                live.time,
                live.last_surface_substeps,
                m.count,
                100.0 * m.hole_fraction,
                m.adherence_rms,
                m.off_surface
            );
            if step >= 6 {
                assert!(m.adherence_rms <= 0.01, "t {}: adherence {}", live.time, m.adherence_rms);
                assert!(m.hole_fraction <= 0.005, "t {}: holes {}", live.time, m.hole_fraction);
                assert!(1000 * m.off_surface <= m.count, "t {}: off {}", live.time, m.off_surface);
            }
        }
    }
    assert!(most >= 2, "5 m/s needs surface substeps (took {most})");
}

/// `LiveScene::step` records a step's fluid substeps, surface steps and advances in one
/// submission; `step_with` takes a submission per phase. On a block fast enough for several
/// surface steps per fluid substep (so the advances between them run too), with whole and with
/// tracking substeps, the two give the same particles, bit for bit. Each step's speeds are
/// waited for and given to both, so that both plan the same substeps.
#[test]
fn a_live_step_in_one_submission_equals_a_submission_per_phase() {
    use metasurf_gpu::live::LiveScene;
    use metasurf_gpu::{AtomStructure, GpuOptions, NeighbourSearch};
    let ctx = ctx();
    let o =
        GpuOptions { atoms: AtomStructure::Grid, neighbours: NeighbourSearch::Grid, timing: false };
    for tracking in [false, true] {
        let mut scene = block_in_a_long_box("thrown", "area", "velocity = [10.0, 0.0, 0.0]\n");
        scene.surface.tracking_substeps = tracking;
        let mut one = LiveScene::new(&ctx, scene.clone(), o).unwrap();
        let mut per_phase = LiveScene::new(&ctx, scene, o).unwrap();
        let mut most = 1;
        for step in 0..5 {
            one.step().unwrap();
            per_phase.step_with(|_, _| Ok(())).unwrap();
            assert_eq!(one.last_fluid_substeps, per_phase.last_fluid_substeps, "step {step}");
            assert_eq!(one.last_surface_substeps, per_phase.last_surface_substeps, "step {step}");
            most = most.max(one.last_surface_substeps);
            let (a, b) = (
                one.surface.read_positions().unwrap(),
                per_phase.surface.read_positions().unwrap(),
            );
            assert_eq!(a.len(), b.len(), "tracking {tracking}, step {step}: count");
            assert!(a == b, "tracking {tracking}, step {step}: the positions differ");
            for live in [&mut one, &mut per_phase] {
                live.speeds = live.fluid.top_speed(&ctx.device, true).expect("the speed came back");
            }
            assert_eq!(one.speeds, per_phase.speeds, "step {step}");
        }
        assert!(most >= 2, "the test covers surface steps within a fluid substep (took {most})");
        eprintln!("tracking {tracking}: 5 steps equal, up to {most} surface steps per substep");
    }
}

/// The live scene over 0.5 s of the collapse, measured every 0.1 s: the surface on the fluid.
#[test]
fn a_live_dam_break_keeps_its_surface_on_the_fluid() {
    use metasurf_gpu::live::LiveScene;
    use metasurf_gpu::{AtomStructure, GpuOptions, NeighbourSearch};
    let ctx = ctx();
    let scene = pbf_dam_break(4096, "area");
    let o =
        GpuOptions { atoms: AtomStructure::Grid, neighbours: NeighbourSearch::Grid, timing: false };
    let mut live = LiveScene::new(&ctx, scene, o).unwrap();
    for step in 1..=50 {
        live.step().unwrap();
        if step % 10 == 0 {
            let m = live.metrics().unwrap();
            eprintln!(
                "t {:.2}: count {} holes {:.4} % adherence rms {:.4} h_a, off-surface {} CV {:.3}",
                live.time,
                m.count,
                100.0 * m.hole_fraction,
                m.adherence_rms,
                m.off_surface,
                m.uniformity_cv
            );
            // Issue 10's bars for real sequences (per frame): adherence RMS ≤ 0.01 h_a, holes
            // ≤ 0.5 %, off-surface ≤ 0.1 %. Measured 2026-12-17 (lavapipe): 0.0008–0.0031 h_a,
            // ≤ 0.08 %, none.
            assert!(m.adherence_rms <= 0.01, "t {}: adherence {}", live.time, m.adherence_rms);
            assert!(m.hole_fraction <= 0.005, "t {}: holes {}", live.time, m.hole_fraction);
            assert!(1000 * m.off_surface <= m.count, "t {}: off {}", live.time, m.off_surface);
        }
    }
}

/// Each built-in scene at scale (`Scene::large_names`), coarsened to about 1,500 atoms
/// (`Scene::coarsened`), runs
/// 0.6 s live on the GPU, measured every 0.1 s from 0.2 s, with its surface on the fluid; its
/// camera looks at the fluid.
///
/// Holes: at most 2 % in a frame and 0.5 % on average, not issue 10's 0.5 % per frame: where
/// the coarsened double dam break's columns meet (0.3 s) the sheet they throw up grows faster
/// than fission fills it, and 1.05 % of it is uncovered (lavapipe, 2026-12-17; the CPU
/// reference 0.95 %). That is issue 10's open growth problem, at a resolution 5× coarser than
/// the scene's.
#[test]
fn every_scene_at_scale_runs_live_when_coarsened() {
    use metasurf_core::scene::Scene;
    use metasurf_gpu::live::LiveScene;
    use metasurf_gpu::GpuOptions;
    let ctx = ctx();
    for name in Scene::large_names() {
        let (scene, f) = Scene::load(name).unwrap().coarsened(1500.0);
        let mut live = LiveScene::new(&ctx, scene, GpuOptions::default()).unwrap();
        let cam = live.scene.camera.clone().unwrap();
        let (mut worst, mut mean) = (0.0f64, 0.0);
        for step in 1..=60 {
            live.step().unwrap();
            // Frames after the first 0.1 s (issue 10's rule: the placement settles first).
            if step % 10 != 0 || step < 20 {
                continue;
            }
            let m = live.metrics().unwrap();
            eprintln!(
                "{name} (÷{f:.1}) t {:.1}: count {}, holes {:.3} %, adherence {:.4} h_a, off {}",
                live.time,
                m.count,
                100.0 * m.hole_fraction,
                m.adherence_rms,
                m.off_surface
            );
            assert!(m.adherence_rms <= 0.01, "{name}: adherence {}", m.adherence_rms);
            assert!(1000 * m.off_surface <= m.count, "{name}: off {}", m.off_surface);
            worst = worst.max(m.hole_fraction);
            mean += m.hole_fraction / 5.0;
        }
        assert!(worst <= 0.02 && mean <= 0.005, "{name}: holes {worst} worst, {mean} mean");
        let atoms = live.atoms().unwrap();
        let (lo, hi) = atoms.bounds().unwrap();
        let view = (DVec3::from(cam.target) - DVec3::from(cam.eye)).normalize();
        let to_fluid = ((lo + hi) * 0.5 - DVec3::from(cam.eye)).normalize();
        let off = view.dot(to_fluid).clamp(-1.0, 1.0).acos().to_degrees();
        eprintln!(
            "{name}: {} atoms; the camera looks {off:.1}° off the fluid's centre",
            atoms.len()
        );
        assert!(off < 20.0, "{name}: the camera looks away from the fluid");
    }
}

/// A substep sorts the atoms by cell (`every_fluid_pass_matches_the_cpu_reference` checks that
/// `read` puts them back, atom by atom), and ids that are not a permutation (repeated, out of
/// range) are an error, not a silent mix-up.
#[test]
fn bad_atom_ids_are_an_error() {
    let ctx = ctx();
    let m = 500;
    let cpu = random_fluid(seed(), m, Container::Open, 1);
    let mut gpu = GpuFluid::new(&ctx.device, &cpu).unwrap();
    gpu.step(&ctx.device, &ctx.queue, cpu.pbf.substep);
    let (_, _, ids) = gpu.read_in_gpu_order(&ctx.device, &ctx.queue).unwrap();
    assert!(ids.iter().enumerate().any(|(i, &id)| id as usize != i), "the substep sorted them");
    assert!(gpu.read(&ctx.device, &ctx.queue).is_ok());
    for bad in [vec![0u32; m], (1..=m as u32).collect::<Vec<_>>()] {
        write(&ctx.queue, &gpu.ids, &bad);
        let e = gpu.read(&ctx.device, &ctx.queue).expect_err("bad ids").to_string();
        assert!(e.contains("not a permutation"), "{e}");
    }
}

/// A block of fluid at rest and one atom thrown off alone at 30 m/s (as the PBF solver throws
/// atoms off a dam break at full size, 7–35 m/s from fluid at ≤ 5 m/s): the speed over every
/// atom is the lone atom's, the speed of the dense atoms (at least half the rest density) is
/// the block's, and a live scene takes its surface substeps by the dense one (by default) or
/// by every atom's ([`SubstepSpeed::All`]).
#[test]
fn an_atom_thrown_off_alone_does_not_set_the_surface_substeps() {
    use metasurf_gpu::fluid::DENSE_FRACTION;
    use metasurf_gpu::live::{LiveScene, SubstepSpeed};
    use metasurf_gpu::{AtomStructure, GpuOptions, NeighbourSearch};
    let ctx = ctx();
    // The block at rest, then a fill of one lattice point (the box holds one at spacing 0.025).
    let scene = block_in_a_long_box(
        "spray",
        "fixed",
        "[[sph.fill]]\nshape = \"box\"\nmin = [1.0, 0.4, 0.08]\nmax = [1.026, 0.426, 0.106]\n\
         velocity = [30.0, 0.0, 0.0]\n",
    );
    let o =
        GpuOptions { atoms: AtomStructure::Grid, neighbours: NeighbourSearch::Grid, timing: false };
    let mut surface_steps = Vec::new();
    for rule in [SubstepSpeed::Dense, SubstepSpeed::All] {
        let mut live = LiveScene::new(&ctx, scene.clone(), o).unwrap();
        live.substep_speed = rule;
        let (d, q) = (&ctx.device, &ctx.queue);
        live.step().unwrap();
        let top = live.fluid.top_speed(d, true).expect("the speed came back");
        // The lone atom's |motion| and the fastest of the others', from the GPU's own buffers.
        let motion = live.fluid.read_motion(d, q).unwrap();
        let density: Vec<f32> = metasurf_gpu::device::read_buffer(
            d,
            q,
            &live.fluid.density,
            live.fluid.m as usize,
            "density",
        )
        .unwrap();
        let rest = scene.sph.as_ref().unwrap().fluid.rest_density;
        // 30 m/s, assumed 1.1 · 30 + g dt = 33.1 m/s: 9 fluid substeps of 1.1 ms (each at
        // most CFL 0.8 of h = 0.05), not the 2 of 1/120 s.
        assert_eq!(live.last_fluid_substeps, 9, "the lone atom's speed sets the fluid's substeps");
        let (mut dense, mut lone) = (0.0f64, 0.0f64);
        for (v, &rho) in motion.vel.iter().zip(&density) {
            if f64::from(rho) >= DENSE_FRACTION * rest {
                dense = dense.max(v.length());
            } else {
                lone = lone.max(v.length());
            }
        }
        eprintln!("{rule:?}: {top:?}; from the buffers: dense {dense:.4}, the others {lone:.4}");
        assert!(lone > 29.0, "the lone atom is not dense: {lone}");
        // The speeds read back are the largest over the step's substeps; the buffers hold the
        // last substep's motion and densities. The block settles from its lattice in the
        // first substeps (measured: 3.11 m/s at most, 2.02 in the last of the 9).
        assert!((top.all - lone).abs() <= 1e-4 * lone, "{top:?} against {lone}");
        assert!(top.dense >= dense * (1.0 - 1e-6), "{top:?}, {dense}");
        assert!(top.dense < 0.15 * top.all, "the lone atom is not among the dense: {top:?}");
        live.speeds = top;
        // The read above took the pending speed: the next step keeps this one.
        live.step().unwrap();
        let ks = live.last_surface_substeps;
        eprintln!("{rule:?}: {ks} surface steps per fluid substep");
        surface_steps.push(ks);
    }
    // 33 m/s assumed over a fluid substep of 1.1 ms is 0.74 h_a (atom_travel 0.25: 3 steps);
    // the block's 3.5 m/s is 0.08 h_a (1 step).
    assert_eq!(
        surface_steps,
        [1, 3],
        "surface steps per fluid substep, by the dense atoms and by all"
    );
}
