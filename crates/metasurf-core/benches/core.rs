//! CPU benchmarks of the model (criterion): SPH substeps, hash construction (inverted vs
//! traditional at three cell sizes) and one surface-particle step at the chapter's 16,384
//! particles. Run with `cargo bench -p metasurf-core`; figures go to docs/BENCHMARKS.md.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use metasurf_core::atoms::hash::{HashKind, HashParams, SpatialHash};
use metasurf_core::atoms::{AtomIndex, Atoms};
use metasurf_core::field::Field;
use metasurf_core::scene::{Fill, Scene};
use metasurf_core::sim::Simulation;
use metasurf_core::source::sph::{Container, SphFluid, SphParams};
use std::time::Duration;

const DX: f64 = 0.025;

/// A cube of `n` atoms (rounded to a cube number) on the fluid lattice.
fn lattice(n: usize) -> Atoms {
    let side = (n as f64).cbrt().round() * DX;
    Fill::Box { min: [0.0; 3], max: [side; 3], velocity: [0.0; 3] }.atoms(DX)
}

fn sph(c: &mut Criterion) {
    let mut g = c.benchmark_group("sph_substep");
    g.sample_size(10).measurement_time(Duration::from_secs(5));
    for n in [10_000, 100_000] {
        let atoms = lattice(n);
        let p: SphParams = toml::from_str(&format!(
            "spacing = {DX}\nstiffness = 40.0\nviscosity = 0.5\ngravity = [0.0, -9.81, 0.0]"
        ))
        .expect("valid params");
        let big = 2.0 * (n as f64).cbrt() * DX;
        let mut fluid =
            SphFluid::new(p, Container::Box { min: [0.0; 3], max: [big, big, big] }, atoms.clone());
        g.bench_with_input(BenchmarkId::from_parameter(atoms.len()), &atoms.len(), |b, _| {
            b.iter(|| fluid.step(1e-4)) // one substep: the stable step is larger than 1e-4 s
        });
    }
    g.finish();
}

fn hash(c: &mut Criterion) {
    let mut g = c.benchmark_group("hash_build");
    g.sample_size(10).measurement_time(Duration::from_secs(3));
    let h_a = 2.0 * DX;
    for n in [10_000, 100_000] {
        let atoms = lattice(n);
        for (label, cell) in [("h/4", h_a / 4.0), ("h/2", h_a / 2.0), ("h", h_a)] {
            for kind in [HashKind::Inverted, HashKind::Traditional] {
                let params = HashParams::with_cell_size(&atoms, h_a, cell);
                let built = SpatialHash::build(&atoms, h_a, kind, params);
                let id = format!(
                    "{kind:?}/{}atoms/cell {label} (pool {}, mean bucket {:.1})",
                    atoms.len(),
                    built.stats.pool_size,
                    built.stats.mean_bucket_len
                );
                g.bench_function(id, |b| b.iter(|| SpatialHash::build(&atoms, h_a, kind, params)));
            }
        }
    }
    g.finish();
}

fn surface(c: &mut Criterion) {
    let mut g = c.benchmark_group("surface_step");
    g.sample_size(10).measurement_time(Duration::from_secs(5));
    let mut scene = Scene::load("glass").expect("built-in");
    scene.surface = scene.surface.with_count(16_384);
    let mut sim = Simulation::new(scene).expect("scene");
    for _ in 0..50 {
        sim.step().unwrap(); // past the initial rescue, onto the surface
    }
    for lookup in ["inverted", "traditional"] {
        let index = match lookup {
            "inverted" => {
                AtomIndex::build_hash(sim.atoms(), sim.scene.field.h_a, HashKind::Inverted, None)
            }
            _ => {
                AtomIndex::build_hash(sim.atoms(), sim.scene.field.h_a, HashKind::Traditional, None)
            }
        };
        let field = Field::new(sim.scene.field, &index);
        let mut surf = sim.surface().clone();
        g.bench_function(format!("16384 particles, glass, {lookup} hash"), |b| {
            b.iter(|| surf.step(&field, 0.01, 0.0))
        });
    }
    g.finish();
}

criterion_group!(benches, sph, hash, surface);
criterion_main!(benches);
