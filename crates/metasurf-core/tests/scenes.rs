//! Every built-in scene against the quality bars, long runs for robustness, and Fig. 7-9.

use metasurf_core::scene::Scene;
use metasurf_core::sim::{Simulation, SurfaceStepper};

fn frames(
    name: &str,
    seconds: f64,
    every: f64,
    dispersion: bool,
) -> Vec<(f64, metasurf_core::quality::metrics::Metrics)> {
    let mut scene = Scene::load(name).expect("built-in scene");
    scene.surface.dispersion = dispersion;
    let mut sim = Simulation::new(scene).expect("scene builds");
    let steps = (seconds / sim.scene.dt).round() as u64;
    let every = (every / sim.scene.dt).round() as u64;
    let mut out = Vec::new();
    for s in 1..=steps {
        sim.step().unwrap();
        if s % every == 0 {
            out.push((sim.time, sim.metrics()));
        }
    }
    out
}

/// Converged particles, averaged over the frames after the first simulated second (to 3 s), hold
/// adherence RMS ≤ 0.01 h_a and a hole fraction under 1%, with none off the surface.
#[test]
fn every_scene_meets_the_quality_bars() {
    for name in Scene::builtin_names() {
        let f: Vec<_> =
            frames(name, 3.0, 0.25, true).into_iter().filter(|(t, _)| *t > 1.0 + 1e-9).collect();
        let n = f.len() as f64;
        let adh = f.iter().map(|(_, m)| m.adherence_rms).sum::<f64>() / n;
        let holes = f.iter().map(|(_, m)| m.hole_fraction).sum::<f64>() / n;
        let worst_off = f.iter().map(|(_, m)| m.off_surface).max().unwrap_or(0);
        eprintln!(
            "{name}: adherence rms {adh:.5} h_a, holes {:.3}%, max off-surface {worst_off}",
            100.0 * holes
        );
        assert!(adh <= 0.01, "{name}: adherence RMS {adh} h_a");
        assert!(holes < 0.01, "{name}: hole fraction {holes}");
        assert_eq!(worst_off, 0, "{name}: particles off the surface");
        assert!(
            f.iter().all(|(_, m)| m.reference_points > 10_000),
            "{name}: too few reference points"
        );
    }
}

/// Fig. 7-9 as a test: from the initial placement, repulsion plus dispersion spreads the particles
/// measurably faster than repulsion alone (nearest-neighbour CV after 0.5 s and 1 s).
#[test]
fn dispersion_converges_faster_than_repulsion_alone_on_the_cylinder() {
    let with = frames("cylinder", 1.0, 0.5, true);
    let without = frames("cylinder", 1.0, 0.5, false);
    assert_eq!((with.len(), without.len()), (2, 2), "frames at 0.5 s and 1 s");
    for ((t, a), (_, b)) in with.iter().zip(&without) {
        eprintln!("t {t}: cv with {:.4}, without {:.4}", a.uniformity_cv, b.uniformity_cv);
        assert!(
            a.uniformity_cv < 0.9 * b.uniformity_cv,
            "t {t}: {} vs {}",
            a.uniformity_cv,
            b.uniformity_cv
        );
        assert!(a.hole_fraction <= b.hole_fraction);
    }
}

/// 3,000 steps (30 s simulated) of every scene: no NaN, no lost particle. A quarter of the
/// scene's surface particles (the spacing scales to cover the same area) keeps the run short;
/// the atoms are the scene's own. The 10⁵-step runs of every scene are a benchmark, not a test
/// (docs/BENCHMARKS.md, "Long runs"): at 20–46 ms per CPU SPH step they take 30–80 min each.
#[test]
fn three_thousand_steps_on_every_scene_lose_nothing() {
    for name in Scene::builtin_names() {
        let mut scene = Scene::load(name).expect("built-in scene");
        scene.surface = scene.surface.with_count(scene.surface.count / 4);
        let n = scene.surface.count;
        let mut sim = Simulation::new(scene).expect("scene builds");
        for step in 1..=3_000u32 {
            sim.step().unwrap();
            if step % 500 == 0 {
                assert_eq!(sim.surface().len(), n);
                assert!(
                    sim.surface().pos.iter().all(|p| p.is_finite()),
                    "{name}: NaN at step {step}"
                );
                assert!(
                    sim.atoms().pos.iter().all(|p| p.is_finite()),
                    "{name}: atom NaN at step {step}"
                );
            }
        }
        let m = sim.metrics();
        eprintln!("{name}: after 3k steps {m:?}, rescued {}", sim.stepper.totals.rescued);
        assert_eq!(m.count, n);
        assert_eq!(m.off_surface, 0, "{name}: particles off the surface after 3k steps");
    }
}

/// `surface.fate_interval`: the fate pass runs after the step that completes each interval,
/// over the time since the last pass, and not between; 0 runs it after every step.
#[test]
fn the_fate_pass_runs_once_per_fate_interval() {
    use metasurf_core::surface::CountMode;
    for (interval, every) in [(0.0, 1), (0.03, 3)] {
        let mut scene = Scene::load("droplets").expect("built-in scene");
        scene.surface.count_mode = CountMode::Area;
        scene.surface.count = scene.surface.count.min(600);
        scene.surface.fate_interval = interval;
        let dt = scene.dt;
        assert!((dt - 0.01).abs() < 1e-12, "the test assumes steps of 0.01 s, got {dt}");
        let mut sim = Simulation::new(scene).expect("scene builds");
        let totals = |sim: &mut Simulation| {
            let f = sim.stepper.fate_totals().unwrap();
            (f.split, f.seeded, f.died_dense, f.died_trapped, f.crowded, f.spared)
        };
        let mut last = totals(&mut sim);
        let mut passes_that_did_something = 0;
        for step in 1..=12u32 {
            sim.step().unwrap();
            let due = step % every == 0;
            let want = if due { 0.0 } else { (step % every) as f64 * dt };
            assert!(
                (sim.fate_clock.elapsed - want).abs() < 1e-9,
                "interval {interval}, step {step}: {} s since the last pass, want {want}",
                sim.fate_clock.elapsed
            );
            let now = totals(&mut sim);
            if !due {
                assert_eq!(now, last, "interval {interval}, step {step}: a pass ran between");
            } else if now != last {
                passes_that_did_something += 1;
            }
            last = now;
        }
        assert!(passes_that_did_something > 0, "interval {interval}: no pass did anything");
    }
}
