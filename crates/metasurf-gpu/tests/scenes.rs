//! The whole GPU system on every built-in scene: the CPU path's quality bars (mean over the frames
//! after the first simulated second, every 0.5 s to 3 s: adherence RMS ≤ 0.01 h_a, holes under 1 %,
//! nothing off the surface at the end) and particle conservation, with the exact grid search and
//! with the chapter's raster search at 512² (whose per-step loss is printed: lost particles get no
//! repulsion that step, yet the bars must hold).

#![allow(clippy::unwrap_used)] // tests: a failed call is a failed test

use metasurf_core::scene::Scene;
use metasurf_gpu::sim::gpu_simulation;
use metasurf_gpu::{AtomStructure, GpuContext, GpuOptions, NeighbourSearch};

fn run(ctx: &GpuContext, name: &str, options: GpuOptions) {
    let scene = Scene::load(name).expect("built-in scene");
    let mut sim = gpu_simulation(scene, ctx, options).expect("GPU scene");
    let n = sim.stepper.gpu.n as usize;
    let dt = sim.scene.dt;
    let steps = (3.0 / dt).round() as u64;
    let every = (0.5 / dt).round() as u64;
    let (mut adh, mut holes, mut frames, mut lost, mut lost_steps) = (0.0, 0.0, 0, 0u64, 0u64);
    let mut last = None;
    for s in 1..=steps {
        sim.try_step().expect("GPU step");
        if options.neighbours != NeighbourSearch::Grid && s % 10 == 0 {
            lost += sim.stepper.gpu.counters().expect("counters").0.lost as u64;
            lost_steps += 1;
        }
        if s % every == 0 && sim.time > 1.0 + 1e-9 {
            let m = sim.try_metrics().expect("metrics");
            assert_eq!(m.count, n, "{name}: particle count");
            adh += m.adherence_rms;
            holes += m.hole_fraction;
            frames += 1;
            last = Some(m);
        }
    }
    let (adh, holes) = (adh / frames as f64, holes / frames as f64);
    let last = last.expect("frames");
    let loss = lost as f64 / (lost_steps.max(1) as f64 * n as f64);
    eprintln!(
        "{name} [{} / {}]: adherence rms {adh:.5} h_a, holes {:.3} %, off-surface at 3 s {}, raster loss {:.2} % per step",
        options.atoms.name(),
        options.neighbours.name(),
        100.0 * holes,
        last.off_surface,
        100.0 * loss
    );
    assert!(adh <= 0.01, "{name}: adherence RMS {adh} h_a");
    assert!(holes < 0.01, "{name}: hole fraction {holes}");
    assert_eq!(last.off_surface, 0, "{name}: particles off the surface");
    if options.neighbours != NeighbourSearch::Grid {
        // The raster search must lose some particles where sheets overlap in the view, and
        // never all of them.
        assert!(loss > 0.0 && loss < 0.9, "{name}: raster search lost {loss} per step");
    }
}

#[test]
fn every_scene_meets_the_quality_bars_on_the_gpu_with_the_exact_grid() {
    let ctx = GpuContext::new().expect("GPU adapter");
    eprintln!("adapter: {}", ctx.describe());
    for name in Scene::builtin_names() {
        run(&ctx, name, GpuOptions::default());
    }
}

#[test]
fn every_scene_meets_the_quality_bars_on_the_gpu_with_the_raster_search() {
    let ctx = GpuContext::new().expect("GPU adapter");
    eprintln!("adapter: {}", ctx.describe());
    for name in Scene::builtin_names() {
        let o =
            GpuOptions { neighbours: NeighbourSearch::Raster { size: 512 }, ..Default::default() };
        run(&ctx, name, o);
    }
}

/// The chapter's inverted hash and the traditional hash give the same quality as the GPU grid
/// (one scene each; the pass tests check them element by element).
#[test]
fn hash_uploads_meet_the_quality_bars() {
    let ctx = GpuContext::new().expect("GPU adapter");
    eprintln!("adapter: {}", ctx.describe());
    for atoms in [AtomStructure::InvertedHash, AtomStructure::TraditionalHash] {
        run(&ctx, "blob", GpuOptions { atoms, ..Default::default() });
    }
}
