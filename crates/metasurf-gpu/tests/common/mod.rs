//! Helpers shared by the GPU tests that check passes against the CPU reference: the adapter,
//! a fresh seed per run, f32 rounding, and the element-by-element comparisons (see the
//! tolerance in `passes.rs`).
#![allow(dead_code)] // each test binary uses its own subset

use glam::DVec3;
use metasurf_gpu::GpuContext;

pub fn ctx() -> GpuContext {
    let ctx =
        GpuContext::new().expect("a GPU adapter (lavapipe: apt-get install mesa-vulkan-drivers)");
    eprintln!("adapter: {}", ctx.describe());
    ctx
}

pub fn seed() -> u32 {
    // Fresh inputs every run; the seed is printed so a failure can be replayed.
    let s = std::env::var("METASURF_TEST_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or_else(
        || {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .subsec_nanos()
        },
    );
    eprintln!("METASURF_TEST_SEED={s}");
    s
}

/// f32-rounded copy, so that CPU and GPU see the same inputs.
pub fn round(v: &[DVec3]) -> Vec<DVec3> {
    v.iter().map(|p| p.as_vec3().as_dvec3()).collect()
}

pub fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) =
        v.fold((0.0, 0usize), |(s, n), x| if x.is_finite() { (s + x * x, n + 1) } else { (s, n) });
    (s / n.max(1) as f64).sqrt()
}

pub fn check_scalars(what: &str, gpu: &[f64], cpu: &[f64]) {
    check_scalars_within(what, gpu, cpu, &vec![0.0; cpu.len()]);
}

/// As [`check_scalars`], each element also allowed `slack[k]`: for results whose conditioning
/// varies from element to element (iterated solvers), the spread of the CPU reference itself
/// when its inputs move by their f32 rounding (see `fluid.rs`).
pub fn check_scalars_within(what: &str, gpu: &[f64], cpu: &[f64], slack: &[f64]) {
    assert_eq!(gpu.len(), cpu.len(), "{what}: length");
    assert_eq!(slack.len(), cpu.len(), "{what}: slack length");
    let scale = rms(cpu.iter().copied());
    let mut worst = 0.0f64;
    for (k, (g, c)) in gpu.iter().zip(cpu).enumerate() {
        if c.is_infinite() {
            assert!(g.is_infinite(), "{what}[{k}]: gpu {g}, cpu {c}");
            continue;
        }
        let tol = 1e-3 * c.abs() + 1e-3 * scale + slack[k] + 1e-30;
        let err = (g - c).abs() / tol;
        assert!(err <= 1.0, "{what}[{k}]: gpu {g}, cpu {c}, scale {scale}, slack {}", slack[k]);
        worst = worst.max(err);
    }
    eprintln!("{what}: {} elements, worst error {:.3} of tolerance", gpu.len(), worst);
}

pub fn check_vectors(what: &str, gpu: &[DVec3], cpu: &[DVec3]) {
    check_vectors_within(what, gpu, cpu, &vec![DVec3::ZERO; cpu.len()]);
}

/// As [`check_vectors`], with a per-element, per-axis slack (see [`check_scalars_within`]).
pub fn check_vectors_within(what: &str, gpu: &[DVec3], cpu: &[DVec3], slack: &[DVec3]) {
    for a in 0..3 {
        let axis = |v: &[DVec3]| v.iter().map(|v| v[a]).collect::<Vec<f64>>();
        let what = format!("{what}.{}", ["x", "y", "z"][a]);
        check_scalars_within(&what, &axis(gpu), &axis(cpu), &axis(slack));
    }
}
