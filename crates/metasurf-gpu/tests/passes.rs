//! Every GPU pass against the CPU reference (metasurf_core::surface) on fresh random inputs.
//!
//! Outputs are poisoned before each run and every element is checked. Integers (cell counts,
//! starts, sorted indices, dispersion decisions, counters) must match exactly. Floats are f32 on
//! the GPU against f64 on the CPU (from the same f32-rounded inputs) and must agree to a relative
//! error of 1e-3 of the element's magnitude plus 1e-3 of the array's RMS magnitude (a few hundred
//! f32 ulps, which sums over ~30–100 neighbours and Eq. 2's cancellation need); positions moved
//! by projection must agree to 1e-3 h_a.

#![allow(clippy::unwrap_used)] // tests: a failed call is a failed test

use glam::DVec3;
use metasurf_core::atoms::{AtomIndex, AtomStructure, Atoms};
use metasurf_core::field::{Field, FieldParams};
use metasurf_core::rng::Rng;
use metasurf_core::surface::{self, StepConstants, SurfaceParams, SurfaceParticles};
use metasurf_gpu::device::{dvec3s, read_buffer, storage_init, vec4s};
use metasurf_gpu::gpu_data::GridInfo;
use metasurf_gpu::grid::GridBuild;
use metasurf_gpu::{GpuContext, GpuOptions, GpuSurfaceParticles, NeighbourSearch, Pass};

mod common;
use common::{check_scalars, check_vectors, ctx, rms, round, seed};

/// Atoms in a box and field parameters with a surface among them.
fn scene(seed: u32, m: usize) -> (Atoms, FieldParams) {
    let atoms = Atoms::random_in_box(m, DVec3::ZERO, DVec3::new(1.0, 0.8, 0.6), seed);
    let atoms = Atoms { pos: round(&atoms.pos), vel: round(&atoms.vel) };
    let h_a = 0.12;
    // s_a so that one atom alone reaches iso at 0.6 h_a: the field has a surface where atoms thin.
    let iso = 0.5;
    let k = metasurf_core::kernels::Poly6::new(h_a);
    let s_a = iso / k.value_r2((0.6 * h_a) * (0.6 * h_a));
    (atoms, FieldParams { h_a, s_a, iso })
}

fn surface_params(n: usize, spacing: f64) -> SurfaceParams {
    SurfaceParams::new(n, spacing)
}

fn system(
    ctx: &GpuContext,
    p: &SurfaceParams,
    f: &FieldParams,
    pos: &[DVec3],
    atoms: &Atoms,
    atoms_kind: AtomStructure,
    neighbours: NeighbourSearch,
) -> GpuSurfaceParticles {
    let o = GpuOptions { atoms: atoms_kind, neighbours, timing: false };
    GpuSurfaceParticles::new(ctx, p, f, pos, atoms, 7, o).expect("GPU system")
}

/// Fills every particle buffer with NaN so that an unwritten element fails its check.
fn poison(gpu: &GpuSurfaceParticles) {
    let n = gpu.n as usize;
    let nan4 = vec![[f32::NAN; 4]; n];
    for b in [&gpu.vel, &gpu.d_rep, &gpu.force_sigma, &gpu.normal, &gpu.target] {
        gpu.queue().write_buffer(b, 0, bytemuck::cast_slice(&nan4));
    }
    gpu.queue().write_buffer(&gpu.distance, 0, bytemuck::cast_slice(&vec![f32::NAN; n]));
}

#[test]
fn grid_build_matches_a_cpu_counting_sort() {
    let ctx = ctx();
    let s = seed();
    let mut rng = Rng::new(s);
    // Clustered and spread points, a NaN-free set of n; two caps: roomy, and tight enough that the
    // cell must grow; and one with over SCAN_BLOCK² cells so that the scan runs three levels.
    // Each grid is built first over the points scaled by `first` (a larger grid, then a smaller
    // one in the first case; the reverse in the last), since a build zeroes only the cells that
    // the build before it wrote.
    for (n, cap, radius, first) in [
        (20_000u32, 200_000u32, 0.05f32, 2.0f32),
        (5_000, 300, 0.01, 0.5),
        (3_000, 12_000_000, 0.001, 0.1),
    ] {
        let pts: Vec<DVec3> = (0..n)
            .map(|k| {
                let c = if k % 3 == 0 { DVec3::splat(0.5) } else { DVec3::ZERO };
                c + rng.vec3() * if k % 3 == 0 { 0.1 } else { 1.3 }
            })
            .collect();
        let p4 = vec4s(&pts);
        let v4 = vec4s(&(0..n).map(|_| rng.vec3()).collect::<Vec<_>>());
        let scaled: Vec<[f32; 4]> =
            p4.iter().map(|p| [p[0] * first, p[1] * first, p[2] * first, 0.0]).collect();
        let buf = storage_init(&ctx.device, "points", &scaled);
        let vel = storage_init(&ctx.device, "vel", &v4);
        let grid =
            GridBuild::new(&ctx.device, "test.grid", &buf, Some(&vel), n, cap, radius).unwrap();
        let build = |grid: &GridBuild| {
            let mut timer = metasurf_gpu::device::PassTimer::new(&ctx.device, &ctx.queue, false, 1);
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            grid.encode(&mut enc, &mut timer, "grid");
            timer.end_pass();
            ctx.queue.submit([enc.finish()]);
        };
        build(&grid);
        let before: GridInfo =
            read_buffer(&ctx.device, &ctx.queue, &grid.info, 1, "info").unwrap()[0];
        ctx.queue.write_buffer(&buf, 0, bytemuck::cast_slice(&p4));
        // Every output poisoned, and the cell counts that the first build wrote (the second
        // zeroes them itself).
        let written = before.ncells as usize + 1;
        let poison = vec![0xdead_beefu32; (4 * n as usize).max(written)];
        ctx.queue.write_buffer(&grid.sorted, 0, bytemuck::cast_slice(&poison[..n as usize]));
        ctx.queue.write_buffer(&grid.cell_rank, 0, bytemuck::cast_slice(&poison[..2 * n as usize]));
        ctx.queue.write_buffer(&grid.cells, 0, bytemuck::cast_slice(&poison[..written]));
        for out in [&grid.sorted_pos, &grid.sorted_vel] {
            ctx.queue.write_buffer(out, 0, bytemuck::cast_slice(&poison[..4 * n as usize]));
        }
        build(&grid);
        let info: GridInfo =
            read_buffer(&ctx.device, &ctx.queue, &grid.info, 1, "info").unwrap()[0];
        let p32: Vec<[f32; 3]> = p4.iter().map(|p| [p[0], p[1], p[2]]).collect();
        for a in 0..3 {
            let lo = p32.iter().map(|p| p[a]).fold(f32::INFINITY, f32::min);
            let hi = p32.iter().map(|p| p[a]).fold(f32::NEG_INFINITY, f32::max);
            assert_eq!(info.origin[a], lo, "bounds min");
            assert_eq!(info.hi[a], hi, "bounds max");
        }
        assert!(info.cell >= radius && info.ncells <= cap, "{info:?}");
        assert_eq!(info.ncells, info.dims[0] * info.dims[1] * info.dims[2]);
        // What each case is there for: the first shrinks its grid, the tight cap grows the cell
        // past the radius, the last grows its grid to over SCAN_BLOCK² cells (three scan levels).
        if first > 1.0 {
            assert!(info.ncells < before.ncells, "the grid did not shrink: {before:?} {info:?}");
        }
        if cap == 300 {
            assert!(info.cell > radius, "the cell did not grow: {info:?}");
        }
        if cap == 12_000_000 {
            let block = metasurf_gpu::scan::SCAN_BLOCK;
            assert!(info.ncells > block * block, "too few cells for three levels: {info:?}");
            assert!(info.ncells > before.ncells, "the grid did not grow: {before:?} {info:?}");
        }
        // The CPU oracle with the same f32 cell arithmetic.
        let cell = |p: &[f32; 3]| -> usize {
            let mut c = [0usize; 3];
            for a in 0..3 {
                let v = ((p[a] - info.origin[a]) * info.inv_cell).floor() as i64;
                c[a] = v.clamp(0, info.dims[a] as i64 - 1) as usize;
            }
            c[0] + info.dims[0] as usize * (c[1] + info.dims[1] as usize * c[2])
        };
        let nc = info.ncells as usize;
        let mut counts = vec![0u32; nc + 1];
        let cells: Vec<usize> = p32.iter().map(cell).collect();
        for &c in &cells {
            counts[c] += 1;
        }
        let mut starts = vec![0u32; nc + 1];
        let mut acc = 0;
        for c in 0..=nc {
            starts[c] = acc;
            acc += counts[c];
        }
        let mut sorted: Vec<u32> = (0..n).collect();
        sorted.sort_by_key(|&i| (cells[i as usize], i));
        let g_cells: Vec<u32> =
            read_buffer(&ctx.device, &ctx.queue, &grid.cells, cap as usize + 1, "starts").unwrap();
        assert_eq!(g_cells[..=nc], starts, "cell starts (n {n}, cap {cap})");
        // The cells past the grid's are zero, as the next build needs them.
        if let Some(k) = (nc + 1..=cap as usize).find(|&k| g_cells[k] != 0) {
            panic!("cell {k} past the grid's {nc} holds {:#x} (n {n}, cap {cap})", g_cells[k]);
        }
        let g_sorted: Vec<u32> =
            read_buffer(&ctx.device, &ctx.queue, &grid.sorted, n as usize, "sorted").unwrap();
        if let Some(k) = (0..n as usize).find(|&k| g_sorted[k] != sorted[k]) {
            let bad = (0..n as usize).filter(|&k| g_sorted[k] != sorted[k]).count();
            let c = cells[sorted[k] as usize];
            let seg: Vec<u32> = g_sorted[starts[c] as usize..starts[c + 1] as usize].to_vec();
            let mut ss = seg.clone();
            ss.sort();
            let dup = ss.windows(2).filter(|w| w[0] == w[1]).count();
            let unsorted = seg.windows(2).filter(|w| w[0] > w[1]).count();
            let cpu_seg = &sorted[starts[c] as usize..starts[c + 1] as usize];
            panic!("sorted indices (n {n}, cap {cap}): {bad} differ, first at slot {k} in cell {c} of {nc}; segment len {}, dups {dup}, unsorted pairs {unsorted}, same set {}, tail {:?}", seg.len(), ss == cpu_seg, &seg[seg.len().saturating_sub(5)..]);
        }
        let g_pos: Vec<[f32; 4]> =
            read_buffer(&ctx.device, &ctx.queue, &grid.sorted_pos, n as usize, "sorted_pos")
                .unwrap();
        let g_vel: Vec<[f32; 4]> =
            read_buffer(&ctx.device, &ctx.queue, &grid.sorted_vel, n as usize, "sorted_vel")
                .unwrap();
        for (k, (p, v)) in g_pos.iter().zip(&g_vel).enumerate() {
            let j = sorted[k] as usize;
            assert_eq!([p[0], p[1], p[2]], p32[j]);
            assert_eq!(p[3].to_bits(), j as u32);
            assert_eq!(v, &v4[j], "velocity at slot {k}");
        }
        eprintln!("grid n {n} cap {cap}: {} cells of {:.4}, exact", nc, info.cell);
    }
}

/// Particles on spheres around random atoms, and a few exact duplicates.
fn particles(rng: &mut Rng, atoms: &Atoms, n: usize) -> Vec<DVec3> {
    let mut v = Vec::with_capacity(n);
    while v.len() < n {
        if v.len() % 50 == 7 {
            let last = *v.last().unwrap_or(&DVec3::ZERO);
            v.push(last);
            continue;
        }
        let a = atoms.pos[rng.below(atoms.len())];
        let d = metasurf_core::rng::unit_vector(rng.next_f64(), rng.next_f64());
        v.push(a + d * (0.05 + 0.04 * rng.next_f64()));
    }
    round(&v)
}

#[test]
fn repulsion_matches_the_cpu_reference() {
    let ctx = ctx();
    let s = seed();
    let mut rng = Rng::new(s);
    let (atoms, field) = scene(s, 400);
    let pos = particles(&mut rng, &atoms, 6000);
    let p = surface_params(pos.len(), 0.012);
    let mut gpu =
        system(&ctx, &p, &field, &pos, &atoms, AtomStructure::Grid, NeighbourSearch::Grid);
    poison(&gpu);
    gpu.run(&[Pass::ParticleGrid, Pass::Repulsion], 0.01).unwrap();
    let mut st = SurfaceParticles::from_positions(p.clone(), pos.clone(), 7);
    gpu.read_state(&mut st).unwrap();
    let (sigma, force) = surface::repulsion(&pos, p.h_p(), p.s_p());
    check_scalars("sigma", &st.sigma, &sigma);
    check_vectors("force", &st.force, &force);
}

/// Both accumulation formats: Rgba32Float (where the adapter blends it) and the chapter's 16-bit
/// fallback, forced here by clearing the context's flag.
#[test]
fn raster_search_matches_the_cpu_reference_where_it_does_not_lose_particles() {
    let mut ctx = ctx();
    let blend32 = ctx.float32_blend;
    for f32_blend in [blend32, false] {
        ctx.float32_blend = f32_blend;
        raster_case(&ctx);
    }
}

fn raster_case(ctx: &GpuContext) {
    let s = seed();
    let mut rng = Rng::new(s);
    let (atoms, field) = scene(s, 300);
    let pos = particles(&mut rng, &atoms, 4000);
    let p = surface_params(pos.len(), 0.012);
    let (sigma, force) = surface::repulsion(&pos, p.h_p(), p.s_p());
    for size in [256u32, 1024] {
        let mut gpu = system(
            ctx,
            &p,
            &field,
            &pos,
            &atoms,
            AtomStructure::Grid,
            NeighbourSearch::Raster { size },
        );
        poison(&gpu);
        gpu.run(&[Pass::ParticleGrid, Pass::Repulsion], 0.01).unwrap();
        let mut st = SurfaceParticles::from_positions(p.clone(), pos.clone(), 7);
        gpu.read_state(&mut st).unwrap();
        let (c, _) = gpu.counters().unwrap();
        // A lost particle gets exactly (0, 0, 0, own density) from the gather; so does a particle
        // with no neighbour, for which the CPU agrees. Every other particle must be exact.
        let own = p.s_p() * metasurf_core::kernels::Spiky::new(p.h_p()).value_r(0.0);
        let same = |a: f64| (a - own).abs() <= 1e-6 * own;
        let signature = |i: usize| st.force[i] == DVec3::ZERO && same(st.sigma[i]);
        let lost: Vec<usize> = (0..pos.len()).filter(|&i| signature(i)).collect();
        let truly_lost =
            lost.iter().filter(|&&i| force[i] != DVec3::ZERO || !same(sigma[i])).count();
        assert!(
            c.lost as usize >= truly_lost && c.lost as usize <= lost.len(),
            "counter {} vs {truly_lost}..{}",
            c.lost,
            lost.len()
        );
        let kept: Vec<usize> = (0..pos.len()).filter(|&i| !signature(i)).collect();
        // Coincident pairs are pushed apart on the CPU only (the raster pass skips r = 0).
        let tol = if ctx.float32_blend { 1.0 } else { 5.0 };
        let pick = |v: &[f64], idx: &[usize]| idx.iter().map(|&i| v[i]).collect::<Vec<f64>>();
        let free: Vec<usize> = kept
            .iter()
            .copied()
            .filter(|&i| pos.iter().enumerate().all(|(j, q)| j == i || *q != pos[i]))
            .collect();
        // The comparison below must cover a real share of the particles, not the few left over
        // by a pass that lost nearly all of them.
        assert!(4 * free.len() > pos.len(), "only {} of {} checked", free.len(), pos.len());
        let g = pick(&st.sigma, &free);
        let c_ = pick(&sigma, &free);
        let scale = rms(c_.iter().copied());
        for (k, (a, b)) in g.iter().zip(&c_).enumerate() {
            assert!(
                (a - b).abs() <= tol * (1e-3 * b.abs() + 1e-3 * scale),
                "sigma[{}] {a} vs {b}",
                free[k]
            );
        }
        let fscale = rms(force.iter().map(|f| f.length()));
        for &i in &free {
            let e = (st.force[i] - force[i]).length();
            assert!(
                e <= tol * (1e-3 * force[i].length() + 1e-3 * fscale),
                "force[{i}] {} vs {}",
                st.force[i],
                force[i]
            );
        }
        eprintln!(
            "raster {size}²: {} of {} particles lost ({:.2} %), {} checked exact, format {:?}",
            c.lost,
            pos.len(),
            100.0 * c.lost as f64 / pos.len() as f64,
            free.len(),
            gpu.raster_format()
        );
    }
}

/// Points near atoms (inside, near and outside the surface) and some far from all atoms (F = 0).
/// Points where |∇F| < 0.2 iso / h_a are left out: there ∇F is a sum of large terms that cancel,
/// so f32 cannot match f64 to a relative tolerance (the vanishing-gradient path itself is
/// covered by the CPU tests and by the far points, where ∇F = 0 exactly).
fn field_inputs(rng: &mut Rng, atoms: &Atoms, field: &Field, n: usize) -> Vec<DVec3> {
    let g_min = 0.2 * field.params.iso / field.params.h_a;
    let mut v = Vec::with_capacity(n);
    while v.len() < n {
        let x = if v.len() % 10 == 3 {
            DVec3::new(3.0, 3.0, 3.0) + rng.vec3()
        } else {
            let a = atoms.pos[rng.below(atoms.len())];
            a + (rng.vec3() - DVec3::splat(0.5)) * 0.25
        };
        let x = x.as_vec3().as_dvec3();
        let (f, g) = field.value_grad(x);
        if f == 0.0 || g.length() >= g_min {
            v.push(x);
        }
    }
    v
}

/// Random inputs of the constrain pass: 1500 atoms, 3000 particles at `field_inputs`' points
/// with random D_rep and repulsion forces (f32-rounded); the atoms' brute-force index for the
/// CPU's field, and the generator for more.
fn constrain_inputs(salt: u32) -> (Atoms, FieldParams, AtomIndex, SurfaceParticles, Rng) {
    let s = seed();
    let mut rng = Rng::new(s ^ salt);
    let (atoms, field) = scene(s, 1500);
    let n = 3000;
    let brute = AtomIndex::build(&atoms, field.h_a, AtomStructure::BruteForce);
    let pos = field_inputs(&mut rng, &atoms, &Field::new(field, &brute), n);
    let mut st = SurfaceParticles::from_positions(surface_params(n, 0.01), pos, 7);
    st.d_rep = round(&(0..n).map(|_| rng.vec3() - DVec3::splat(0.5)).collect::<Vec<_>>());
    st.force = round(&(0..n).map(|_| (rng.vec3() - DVec3::splat(0.5)) * 30.0).collect::<Vec<_>>());
    (atoms, field, brute, st, rng)
}

#[test]
fn constrain_matches_the_cpu_reference_for_every_atom_structure() {
    let ctx = ctx();
    let (atoms, field, brute, st, _) = constrain_inputs(0x55);
    let f = Field::new(field, &brute);
    let (n, p, pos) = (st.len(), st.params.clone(), st.pos.clone());
    let dt = 1.0 / 60.0;
    let k = StepConstants::new(&p, &field);
    let cpu: Vec<surface::Constrained> = (0..n)
        .map(|i| surface::constrain(&f, &p, &k, pos[i], st.d_rep[i], st.force[i], dt))
        .collect();
    for kind in AtomStructure::GPU {
        let mut gpu = system(&ctx, &p, &field, &pos, &atoms, kind, NeighbourSearch::Grid);
        poison(&gpu);
        gpu.write_state(&st).unwrap();
        gpu.run(&[Pass::AtomGrid, Pass::Constrain], dt).unwrap();
        let mut out = st.clone();
        gpu.read_state(&mut out).unwrap();
        eprintln!("atom structure {kind:?}");
        check_vectors("vel", &out.vel, &cpu.iter().map(|c| c.vel).collect::<Vec<_>>());
        check_vectors("d_rep", &out.d_rep, &cpu.iter().map(|c| c.d_rep).collect::<Vec<_>>());
        check_vectors("normal", &out.normal, &cpu.iter().map(|c| c.normal).collect::<Vec<_>>());
        check_scalars(
            "curvature",
            &out.curvature,
            &cpu.iter().map(|c| c.curvature).collect::<Vec<_>>(),
        );
        check_scalars(
            "distance",
            &out.distance,
            &cpu.iter().map(|c| c.distance).collect::<Vec<_>>(),
        );
    }
}

/// A tracking substep (`GpuSurfaceParticles::track` against `SurfaceParticles::track`): the
/// constraint with D_rep decaying (no repulsion impulse) and the integration, on random inputs
/// (particles inside, on and off the surface, random D_rep and forces). Velocities, D_rep and
/// distances as the constrain test checks them, displacements to the same tolerance; the
/// forces, σ, timers and the step index must come through unchanged (bit for bit: nothing
/// else runs).
#[test]
fn a_tracking_substep_matches_the_cpu_reference() {
    let ctx = ctx();
    let (atoms, field, brute, mut st, mut rng) = constrain_inputs(0x77);
    let f = Field::new(field, &brute);
    let (n, p, pos) = (st.len(), st.params.clone(), st.pos.clone());
    st.sigma = (0..n).map(|_| (rng.next_f64() as f32) as f64).collect();
    st.timer = st.timer.iter().map(|&t| (t as f32) as f64).collect();
    st.step_index = 41;
    let (dt, travel) = (1.0 / 240.0, 0.3 * field.h_a);
    let mut gpu =
        system(&ctx, &p, &field, &pos, &atoms, AtomStructure::Grid, NeighbourSearch::Grid);
    poison(&gpu);
    gpu.write_state(&st).unwrap();
    gpu.set_atom_travel(travel);
    gpu.track(dt, true).unwrap();
    let mut out = st.clone();
    gpu.read_state(&mut out).unwrap();
    let mut cpu = st.clone();
    cpu.track(&f, dt, travel);
    check_vectors("vel", &out.vel, &cpu.vel);
    check_vectors("d_rep", &out.d_rep, &cpu.d_rep);
    check_scalars("distance", &out.distance, &cpu.distance);
    let moved = |q: &[DVec3]| q.iter().zip(&pos).map(|(a, b)| *a - *b).collect::<Vec<_>>();
    check_vectors("displacement", &moved(&out.pos), &moved(&cpu.pos));
    assert!(moved(&cpu.pos).iter().any(|d| d.length() > 1e-3 * field.h_a), "the particles move");
    assert!(out.force == st.force && out.sigma == st.sigma, "the forces and σ stay");
    assert!(out.timer == st.timer, "the timers stay");
    assert_eq!((out.step_index, cpu.step_index), (41, 41), "the step index stays");
}

/// A scene step's surface substeps over moving atoms in one submission
/// (`GpuSurfaceParticles::moving_steps`, what a file sequence's steps do) against the same
/// substeps one by one over atoms placed on the CPU (`Simulation::try_step`'s loop): substep j's
/// atoms are those at the step's start moved on by their velocities for j·Δt. The atoms'
/// positions of the last substep, written by `move_atoms` over poisoned ones, match the CPU's to
/// the constrain test's tolerance; so do the particles' displacements, velocities and D_rep after
/// a whole step and two tracking substeps, and the step index is the one-by-one one.
#[test]
fn batched_substeps_over_moving_atoms_match_one_by_one() {
    let ctx = ctx();
    let (atoms, field, _, st, _) = constrain_inputs(0x99);
    let atoms =
        Atoms { vel: round(&atoms.vel.iter().map(|v| *v * 3.0).collect::<Vec<_>>()), ..atoms };
    let (p, pos, m) = (st.params.clone(), st.pos.clone(), atoms.len());
    let (k, dt) = (3u32, 1.0 / 240.0);
    let travel = atoms.max_speed() * dt;
    let at = |j: u32| Atoms {
        pos: round(
            &atoms
                .pos
                .iter()
                .zip(&atoms.vel)
                .map(|(x, v)| *x + *v * (f64::from(j) * dt))
                .collect::<Vec<_>>(),
        ),
        vel: atoms.vel.clone(),
    };
    let new = || system(&ctx, &p, &field, &pos, &atoms, AtomStructure::Grid, NeighbourSearch::Grid);
    let mut batched = new();
    poison(&batched);
    let nan4 = vec![[f32::NAN; 4]; m];
    batched.queue().write_buffer(batched.atoms.positions().0, 0, bytemuck::cast_slice(&nan4));
    batched.write_state(&st).unwrap();
    batched.set_atom_travel(travel);
    assert!(batched.moving_steps(&atoms, k, dt, true).unwrap(), "the grid structure batches");
    let (buf, count) = batched.atoms.positions();
    assert_eq!(count as usize, m);
    let last: Vec<[f32; 4]> =
        read_buffer(batched.device(), batched.queue(), buf, m, "atoms").unwrap();
    check_vectors("the last substep's atoms", &dvec3s(&last), &at(k - 1).pos);
    let mut one = new();
    poison(&one);
    one.write_state(&st).unwrap();
    for j in 0..k {
        one.upload_atoms(&at(j)).unwrap();
        one.set_atom_travel(travel);
        if j == 0 {
            one.step(dt).unwrap();
        } else {
            one.track(dt, true).unwrap();
        }
    }
    let (mut a, mut b) = (st.clone(), st.clone());
    batched.read_state(&mut a).unwrap();
    one.read_state(&mut b).unwrap();
    let moved = |q: &[DVec3]| q.iter().zip(&pos).map(|(x, y)| *x - *y).collect::<Vec<_>>();
    check_vectors("displacement", &moved(&a.pos), &moved(&b.pos));
    assert!(moved(&b.pos).iter().any(|d| d.length() > 1e-3 * field.h_a), "the particles move");
    check_vectors("vel", &a.vel, &b.vel);
    check_vectors("d_rep", &a.d_rep, &b.d_rep);
    assert_eq!((a.step_index, b.step_index), (st.step_index + 1, st.step_index + 1));
}

#[test]
fn disperse_and_integrate_match_the_cpu_reference() {
    let ctx = ctx();
    let s = seed();
    let mut rng = Rng::new(s ^ 0x99);
    let (atoms, field) = scene(s, 1500);
    let brute = AtomIndex::build(&atoms, field.h_a, AtomStructure::BruteForce);
    let f = Field::new(field, &brute);
    let h_a = field.h_a;
    // Start from particles on the surface (projected on the CPU), then perturb the inputs.
    let n = 4000;
    let mut pos = Vec::new();
    while pos.len() < n {
        let k = pos.len();
        if k % 20 == 11 {
            pos.push(DVec3::new(4.0, 4.0, 4.0) + rng.vec3()); // no atom near: rescue via border
            continue;
        }
        let a = atoms.pos[rng.below(atoms.len())];
        let x = a + metasurf_core::rng::unit_vector(rng.next_f64(), rng.next_f64()) * 0.06;
        let (y, ok) = f.project(x, 0.25 * h_a, 1e-9 * h_a, 30);
        if ok {
            pos.push(y + (rng.vec3() - DVec3::splat(0.5)) * 0.2 * h_a);
        }
    }
    let pos = round(&pos);
    let p = surface_params(n, 0.01);
    let mut st = SurfaceParticles::from_positions(p.clone(), pos.clone(), 11);
    let threshold = p.dispersion_threshold();
    let k = StepConstants::new(&p, &field);
    for i in 0..n {
        let c = surface::constrain(&f, &p, &k, pos[i], DVec3::ZERO, DVec3::ZERO, 0.01);
        st.normal[i] = c.normal.as_vec3().as_dvec3();
        // Every tenth on-surface particle is marked off the surface (rescue by local projection).
        st.distance[i] = if i % 10 == 5 { 10.0 * h_a } else { (c.distance as f32) as f64 };
        st.sigma[i] = ((rng.next_f64() * 3.0 * threshold) as f32) as f64;
        st.timer[i] = (((rng.next_f64() - 0.3) * 0.1) as f32) as f64;
        st.vel[i] = ((rng.vec3() - DVec3::splat(0.5)) * 2.0).as_vec3().as_dvec3();
        st.d_rep[i] = (rng.vec3() - DVec3::splat(0.5)).as_vec3().as_dvec3();
    }
    st.step_index = rng.below(1000) as u32;
    let dt = 1.0 / 60.0;
    let mut gpu =
        system(&ctx, &p, &field, &pos, &atoms, AtomStructure::Grid, NeighbourSearch::Grid);
    poison(&gpu);
    gpu.write_state(&st).unwrap();
    gpu.run(&[Pass::AtomGrid, Pass::Disperse, Pass::Integrate], dt).unwrap();
    let mut out = st.clone();
    gpu.read_state(&mut out).unwrap();
    let (c, _) = gpu.counters().unwrap();
    let mut cpu = st.clone();
    let stats = cpu.disperse(&f, &k, dt);
    let landed = cpu.pos.clone();
    let vel_after = cpu.vel.clone();
    surface::integrate(&mut cpu.pos, &vel_after, dt, k.max_step);
    let bad: Vec<String> = (0..n)
        .filter(|&i| out.moved[i] != cpu.moved[i])
        .take(8)
        .map(|i| {
            format!(
                "{i}: gpu {} cpu {} distance {} timer {} sigma {}",
                out.moved[i], cpu.moved[i], st.distance[i], st.timer[i], st.sigma[i]
            )
        })
        .collect();
    assert!(bad.is_empty(), "moved flags differ: {bad:#?}");
    assert_eq!(
        (c.dispersed as usize, c.rescued as usize, c.unprojected as usize),
        (stats.dispersed, stats.rescued, stats.unprojected),
        "counters"
    );
    assert!(
        stats.dispersed > 50 && stats.rescued > 50,
        "the inputs exercise both moves: {stats:?}"
    );
    check_scalars("timer", &out.timer, &cpu.timer);
    // Unmoved particles: the same Euler step on both sides. Moved ones: the same landing point
    // (the GPU's target), and from it the GPU's own Euler step with the GPU's velocity, which is
    // checked below against Eq. 2 at that point. (Their final positions are not compared with
    // the CPU's directly: where |∇F| is small at the landing point, the 1e-3 h_a by which the two
    // projections may differ becomes a velocity difference through Eq. 2's feedback; seed
    // 500983989 has a rescued particle whose two velocities differ by 0.1 m/s there.)
    let targets = dvec3s(&read_buffer(&ctx.device, &ctx.queue, &gpu.target, n, "targets").unwrap());
    for i in 0..n {
        let (got, want) = if cpu.moved[i] {
            let mut x = [targets[i]];
            surface::integrate(&mut x, &[out.vel[i]], dt, k.max_step);
            // Both projections stop where their iterations end (within the tolerance of F =
            // iso, or after the last iteration for the unprojected ones, which both sides count
            // the same), not at the same point: within 2e-3 h_a of each other (seed 500983989:
            // an unprojected rescue 1.2e-3 h_a apart).
            let e = (targets[i] - landed[i]).length();
            assert!(e <= 2e-3 * h_a, "landing[{i}] gpu {} cpu {}", targets[i], landed[i]);
            assert_eq!(out.d_rep[i], DVec3::ZERO);
            (out.pos[i], x[0])
        } else {
            (out.pos[i], cpu.pos[i])
        };
        let e = (got - want).length();
        assert!(e <= 1e-3 * h_a, "pos[{i}] moved {} gpu {got} want {want}", cpu.moved[i]);
    }
    // A moved particle's velocity is Eq. 2's at its new point: evaluated on the CPU at the point
    // the GPU moved it to, f32 field sums against f64.
    let moved: Vec<usize> = (0..n).filter(|&i| cpu.moved[i]).collect();
    let want: Vec<DVec3> = moved
        .iter()
        .map(|&i| {
            let s = f.sample(targets[i]);
            surface::constrained_velocity(
                s.grad,
                s.fq_qdot,
                s.f - k.iso,
                s.d_env,
                p.feedback,
                k.eps,
            )
        })
        .collect();
    let got: Vec<DVec3> = moved.iter().map(|&i| out.vel[i]).collect();
    check_vectors("vel of moved particles", &got, &want);
    eprintln!("disperse: {stats:?}, positions and landing points within 1e-3 h_a");
}

/// Marching cubes (render/mc.rs) against metasurf_core::quality::marching_cubes on random atoms: the grid
/// over the atoms' bounds grown by h_a, F at every vertex (float tolerance), every cell's
/// triangle count and offset (exact, recomputed from the GPU's own F values so that f32/f64
/// disagreements at F ≈ iso cannot flip a case), and every vertex position and normal, in the
/// same order as the CPU's cell-by-cell polygonise.
#[test]
fn marching_cubes_matches_the_cpu_reference() {
    use metasurf_core::quality::isosurface::ScalarGrid;
    use metasurf_core::quality::marching_cubes::{polygonise, triangle_count, CORNERS};
    use metasurf_gpu::render::{Camera, Method, RenderFlags, Renderer};
    let ctx = ctx();
    let s = seed();
    let (atoms, field) = scene(s, 300);
    let atoms = Atoms { pos: round(&atoms.pos), vel: atoms.vel.clone() };
    let mut rng = Rng::new(s ^ 0x77);
    let pos: Vec<DVec3> = round(&(0..64).map(|_| rng.vec3()).collect::<Vec<_>>());
    let p = surface_params(pos.len(), 0.01);
    let mut gpu =
        system(&ctx, &p, &field, &pos, &atoms, AtomStructure::Grid, NeighbourSearch::Grid);
    gpu.run(&[Pass::AtomGrid], 0.01).unwrap();
    let res = 23;
    let mut r = Renderer::new(&ctx, &gpu, 48, 32).unwrap();
    r.prepare_mc(&gpu, res).unwrap();
    {
        let mc = r.mc().unwrap();
        let q = gpu.queue();
        let nan = vec![f32::NAN; (res as usize + 1).pow(3)];
        q.write_buffer(&mc.values, 0, bytemuck::cast_slice(&nan));
        q.write_buffer(
            &mc.counts,
            0,
            bytemuck::cast_slice(&vec![0xdead_beefu32; res.pow(3) as usize + 1]),
        );
        let nan4 = vec![[f32::NAN; 4]; 6 * mc.cap_tris as usize];
        q.write_buffer(&mc.verts, 0, bytemuck::cast_slice(&nan4));
    }
    let (lo, hi) = atoms.bounds().unwrap();
    r.render(&gpu, &Camera::framing(lo, hi), Method::Mc(res), RenderFlags::empty()).unwrap();
    let mc = r.mc().unwrap();
    let (d, q) = (gpu.device(), gpu.queue());
    let info: GridInfo = read_buffer(d, q, &mc.info, 1, "info").unwrap()[0];
    let dims = info.dims.map(|v| v as usize);
    let origin = DVec3::from(info.origin.map(f64::from));
    let cell = info.cell as f64;
    let ext = hi - lo + DVec3::splat(2.0 * field.h_a);
    assert!((origin - (lo - DVec3::splat(field.h_a))).abs().max_element() < 1e-5);
    assert!((cell - ext.max_element() / res as f64).abs() < 1e-6 * ext.max_element());
    assert_eq!(*dims.iter().max().unwrap(), res as usize + 1);
    for a in 0..3 {
        assert!((dims[a] - 1) as f64 * cell >= ext[a] - 1e-5, "the grid covers axis {a}");
    }
    let nv = dims[0] * dims[1] * dims[2];
    let values: Vec<f32> = read_buffer(d, q, &mc.values, nv, "values").unwrap();
    let brute = AtomIndex::build(&atoms, field.h_a, AtomStructure::BruteForce);
    let f = Field::new(field, &brute);
    let vertex = |i: usize, j: usize, k: usize| {
        (
            info.origin[0] + i as f32 * info.cell,
            info.origin[1] + j as f32 * info.cell,
            info.origin[2] + k as f32 * info.cell,
        )
    };
    let cpu_values: Vec<f64> = (0..nv)
        .map(|n| {
            let (x, y, z) = vertex(n % dims[0], (n / dims[0]) % dims[1], n / (dims[0] * dims[1]));
            f.value_grad(DVec3::new(x as f64, y as f64, z as f64)).0
        })
        .collect();
    check_scalars("mc field", &values.iter().map(|&v| v as f64).collect::<Vec<_>>(), &cpu_values);
    // Counts and offsets, exact.
    let grid =
        ScalarGrid { origin, cell, dims, values: values.iter().map(|&v| v as f64).collect() };
    let cells = (dims[0] - 1) * (dims[1] - 1) * (dims[2] - 1);
    let mut offsets = Vec::with_capacity(res.pow(3) as usize + 1);
    let mut total = 0u32;
    for c in 0..res.pow(3) as usize {
        offsets.push(total);
        if c < cells {
            let (i, j, k) = (
                c % (dims[0] - 1),
                (c / (dims[0] - 1)) % (dims[1] - 1),
                c / ((dims[0] - 1) * (dims[1] - 1)),
            );
            let case = (0..8).fold(0u8, |m, v| {
                let o = CORNERS[v];
                m | (u8::from(grid.node(i + o[0], j + o[1], k + o[2]).1 > field.iso) << v)
            });
            total += triangle_count(case) as u32;
        }
    }
    offsets.push(total);
    let gpu_offsets: Vec<u32> = read_buffer(d, q, &mc.counts, offsets.len(), "counts").unwrap();
    let bad = gpu_offsets.iter().zip(&offsets).filter(|(a, b)| a != b).count();
    assert_eq!(bad, 0, "{bad} of {} cell offsets differ", offsets.len());
    assert_eq!(r.last_triangles, total);
    assert!(total > 100, "the random atoms give a surface ({total} triangles)");
    // Vertices and normals, in order.
    let mesh = polygonise(&grid, field.iso);
    assert_eq!(mesh.triangles.len(), total as usize);
    let verts: Vec<[f32; 4]> = read_buffer(d, q, &mc.verts, 6 * total as usize, "verts").unwrap();
    let (mut worst_p, mut worst_n) = (0.0f64, 0.0f64);
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for (k, v) in tri.iter().enumerate() {
            let g = verts[2 * (3 * t + k)];
            let gn = verts[2 * (3 * t + k) + 1];
            let gp = DVec3::new(g[0] as f64, g[1] as f64, g[2] as f64);
            let e = (gp - *v).length() / cell;
            assert!(e < 1e-3, "triangle {t} vertex {k}: gpu {gp}, cpu {v}");
            worst_p = worst_p.max(e);
            let (_, grad) = f.value_grad(*v);
            if grad.length() > 0.2 * field.iso / field.h_a {
                let en = (DVec3::new(gn[0] as f64, gn[1] as f64, gn[2] as f64) + grad.normalize())
                    .length();
                assert!(
                    en < 1e-3,
                    "triangle {t} vertex {k}: normal {gn:?} vs {}",
                    -grad.normalize()
                );
                worst_n = worst_n.max(en);
            }
        }
    }
    eprintln!("mc: {total} triangles, worst vertex error {worst_p:.2e} cells, worst normal error {worst_n:.2e}");
}

/// The fate pass (surface/fate.rs) against metasurf_core::surface::fate on random inputs: σ
/// from sparse to dense, particles off the surface (trapped), not finite, off the surface though
/// the step's constrain pass measured them on it (the atoms moved since), on it though it
/// measured them off (dispersion moved them back), and particles on only part of the surface so
/// that probes seed the rest.
/// Both compact in place in the same order, so survivors must match exactly, slot by slot, and
/// children (after them) within 1e-3 h_a. Seeds come from
/// projections of probes in f32 against f64, and a probe within a few ulps of a probe-table cell
/// face or of the coverage radius may be decided the other way: a seed of one side with no seed
/// of the other within 1e-3 h_a must be such a boundary case (or share its probe-table slot with
/// one), and there may be at most 1 % (and 2) of them. Dense particles whose death would open a
/// hole are spared on both sides, exactly. The second run, with
/// sparser particles and no room for more, checks that what does not fit is dropped in order.
#[test]
fn fate_matches_the_cpu_reference() {
    let ctx = ctx();
    let s = seed();
    let mut rng = Rng::new(s ^ 0xfa7e);
    let (atoms, field) = scene(s, 1500);
    let brute = AtomIndex::build(&atoms, field.h_a, AtomStructure::BruteForce);
    let f = Field::new(field, &brute);
    let h_a = field.h_a;
    let n = 3000;
    let mut pos = Vec::new();
    while pos.len() < n {
        let k = pos.len();
        if k % 50 == 7 {
            pos.push(DVec3::new(4.0, 4.0, 4.0) + rng.vec3()); // far from every atom: trapped
            continue;
        }
        // Only atoms with x < 0.5 get particles: the rest of the surface is bare.
        let a = atoms.pos[rng.below(atoms.len())];
        if a.x > 0.5 {
            continue;
        }
        let x = a + metasurf_core::rng::unit_vector(rng.next_f64(), rng.next_f64()) * 0.06;
        let (y, ok) = f.project(x, 0.25 * h_a, 1e-9 * h_a, 30);
        if ok {
            pos.push(y);
        }
    }
    pos[13] = DVec3::splat(f64::NAN);
    let pos = round(&pos);
    let mut p = surface_params(n, 0.01);
    p.count_mode = surface::CountMode::Area;
    let sigma_even = p.even_sigma();
    let k = StepConstants::new(&p, &field);
    let mut st = SurfaceParticles::from_positions(p.clone(), pos.clone(), 11);
    for i in 0..n {
        let c = surface::constrain(&f, &p, &k, pos[i], DVec3::ZERO, DVec3::ZERO, 0.01);
        st.normal[i] = c.normal.as_vec3().as_dvec3();
        st.curvature[i] = (c.curvature as f32) as f64;
        st.distance[i] = (c.distance as f32) as f64;
        st.sigma[i] = ((rng.next_f64() * 2.5 * sigma_even) as f32) as f64;
        st.timer[i] = ((rng.next_f64() * 0.1) as f32) as f64;
        st.vel[i] = rng.vec3().as_vec3().as_dvec3();
        st.d_rep[i] = rng.vec3().as_vec3().as_dvec3();
        // Moved onto the surface by the step's disperse pass after its constrain pass measured
        // it off the surface: not trapped.
        st.moved[i] = i % 97 == 3;
        if st.moved[i] {
            st.distance[i] = ((0.4 * h_a) as f32) as f64;
        }
        // Measured on the surface, but the surface moved 0.3 h_a away since: trapped.
        if i % 89 == 5 && c.distance < 1e-3 * h_a {
            let y = pos[i] - c.normal * (0.3 * h_a);
            st.pos[i] = y.as_vec3().as_dvec3();
            st.distance[i] = 0.0;
        }
    }
    let left_behind = (0..n)
        .filter(|&i| i % 89 == 5 && st.distance[i] == 0.0)
        .filter(|&i| surface::fate::surface_distance(&f, &k, st.pos[i]) > 0.15 * h_a)
        .count();
    assert!(left_behind > 20, "{left_behind} particles left behind by the surface");
    st.step_index = rng.below(1000) as u32;
    st.fate_index = rng.below(1000) as u32;
    let dt = 0.01;
    let mut capacity = 3 * n;
    let mut flips = 0;
    for _ in 0..2 {
        let mut q = p.clone();
        q.budget = capacity;
        st.params = q.clone();
        let mut gpu =
            system(&ctx, &q, &field, &pos, &atoms, AtomStructure::Grid, NeighbourSearch::Grid);
        assert_eq!(gpu.capacity as usize, capacity);
        poison(&gpu);
        gpu.write_state(&st).unwrap();
        gpu.run(&[Pass::AtomGrid], dt).unwrap();
        gpu.fate(dt).unwrap();
        let mut out = st.clone();
        gpu.read_state(&mut out).unwrap();
        let got = gpu.fate_totals().unwrap();
        let mut cpu = st.clone();
        let want = cpu.fate(&f, &atoms, &k, dt, capacity);
        eprintln!("capacity {capacity}: cpu {want:?}, gpu {got:?}");
        assert_eq!(
            (got.split, got.crowded, got.died_dense, got.died_trapped, got.spared),
            (want.split, want.crowded, want.died_dense, want.died_trapped, want.spared),
            "fission (placed and crowded), death and spares"
        );
        assert!(want.spared > 50 || capacity == n, "{want:?}");
        assert!(want.split > 50 && want.crowded > 20);
        assert!(want.died_trapped >= n / 50 + left_behind, "{want:?}");
        assert!(want.died_dense > 50 || capacity == n);
        // Survivors: the same particles in the same slots, every field copied exactly.
        let survivors = n - want.died_dense - want.died_trapped;
        let key = |s: &SurfaceParticles, i: usize| {
            let (p, v, d) = (s.pos[i].as_vec3(), s.vel[i].as_vec3(), s.d_rep[i].as_vec3());
            let (f, nrm) = (s.force[i].as_vec3(), s.normal[i].as_vec3());
            let scalars = [s.timer[i], s.sigma[i], s.distance[i], s.curvature[i]].map(|x| x as f32);
            ([p, v, d, f, nrm], scalars, s.moved[i])
        };
        for i in 0..survivors {
            assert_eq!(key(&out, i), key(&cpu, i), "survivor in slot {i}");
        }
        // Children, in the same order (all of them when there is room): within 1e-3 h_a, with
        // their parent's normal, curvature and σ, and the same timer (interval · u, to an f32
        // rounding).
        let born = (survivors + want.split).min(capacity);
        for i in survivors..born {
            let (x, y) = (out.pos[i], cpu.pos[i]);
            assert!((x - y).length() <= 1e-3 * h_a, "child in slot {i}: GPU {x}, CPU {y}");
            let (g, c) = (key(&out, i).1, key(&cpu, i).1);
            assert_eq!(g[1..], c[1..], "child in slot {i}: σ, distance, curvature");
            assert!((g[0] - c[0]).abs() <= 1e-6, "child in slot {i}: timer {g:?} {c:?}");
            assert_eq!(out.normal[i].as_vec3(), cpu.normal[i].as_vec3(), "child in slot {i}");
        }
        // Seeds: near-equal sets. A seed of one side with none of the other near must be a
        // boundary case: its nearest particle within 1e-4 h_p of the coverage radius h_p, or the
        // point within 1e-4 of a probe-table cell face; or (the other side's winner of that
        // slot then differs) share its slot with such a seed of either side. The seed radius is
        // tested against the survivors and the children.
        let slack = (want.seeded / 100).max(2);
        assert!(got.seeded.abs_diff(want.seeded) <= slack, "seeds {got:?} {want:?}");
        if capacity > 2 * n {
            assert!(want.seeded > 20 && want.dropped == 0, "{want:?}");
            let r = surface::FATE_SEED_RADIUS * p.spacing;
            let before = metasurf_core::grid::PointGrid::build(&cpu.pos[..born], k.h_p);
            let boundary = |x: DVec3| {
                let mut nearest = f64::INFINITY;
                before.for_each_within(x, 2.0 * r, |_, _, d2| nearest = nearest.min(d2.sqrt()));
                let c = x / surface::fate::seed_cell(p.spacing);
                let face = (c - c.floor()).min_element().min((c.ceil() - c).min_element());
                (nearest - r).abs() <= 1e-4 * r || face <= 1e-4
            };
            let unmatched = |a: &[DVec3], b: &[DVec3]| -> Vec<DVec3> {
                a.iter()
                    .copied()
                    .filter(|x| !b.iter().any(|y| (*x - *y).length() <= 1e-3 * h_a))
                    .collect()
            };
            let (g_only, c_only) = (
                unmatched(&out.pos[born..], &cpu.pos[born..]),
                unmatched(&cpu.pos[born..], &out.pos[born..]),
            );
            assert!(g_only.len() + c_only.len() <= slack, "unmatched seeds {g_only:?} {c_only:?}");
            let len = surface::fate::probe_table_len(atoms.len());
            let slot =
                |x: DVec3| surface::fate::probe_slot(x, surface::fate::seed_cell(p.spacing), len);
            // Every boundary seed of either side, matched or not: one on a cell face may hash
            // into another slot on the other side, and leave a seed of the slot it left there
            // (seed 650005443: atom 1423's seed 4.5e-6 cells from a face is on both sides, and
            // atom 45, whose slot it shared on the CPU only, seeds on the GPU only).
            let flipped: Vec<DVec3> = out.pos[born..]
                .iter()
                .chain(&cpu.pos[born..])
                .copied()
                .filter(|x| boundary(*x))
                .collect();
            for x in g_only.iter().chain(&c_only) {
                let explained = boundary(*x) || flipped.iter().any(|y| slot(*y) == slot(*x));
                assert!(explained, "seed {x} on one side only, and not a boundary case");
            }
            flips = g_only.len() + c_only.len();
            if flips == 0 {
                assert_eq!(got.seeded, want.seeded);
            }
        } else {
            // The same particles probe the same surface as in the first run, so the seeds that
            // were boundary cases there are the only drops that may differ.
            assert_eq!((got.seeded, want.seeded), (0, 0), "at capacity");
            assert!(got.dropped.abs_diff(want.dropped) <= flips, "at capacity {got:?} {want:?}");
            assert!(want.dropped > 0);
        }
        // Everything but the seeds exactly; the seeds as above.
        assert_eq!(out.len() - got.seeded, cpu.len() - want.seeded, "count");
        assert_eq!(gpu.count().unwrap() as usize, out.len());
        // Next: no particle dense, room for no more than there are, so most children and
        // every seed are dropped.
        capacity = n;
        for x in &mut st.sigma {
            *x *= 0.4;
        }
    }
}

/// The copy benchmark asked for more than one storage binding may hold (lavapipe: 128 MiB)
/// copies what fits instead of failing the bind group (a wgpu panic before), and measures a
/// finite, positive bandwidth.
#[test]
fn the_copy_benchmark_fits_the_binding_limit() {
    let ctx = ctx();
    let limit = ctx.device.limits().max_storage_buffer_binding_size;
    let mib = (limit / (1024 * 1024) + 64) as u32;
    let bw = metasurf_gpu::bench::copy_bandwidth(&ctx, mib).unwrap();
    assert!(bw.is_finite() && bw > 0.0, "bandwidth {bw}");
}
