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
    assert_eq!(gpu.len(), cpu.len(), "{what}: length");
    let scale = rms(cpu.iter().copied());
    let mut worst = 0.0f64;
    for (k, (g, c)) in gpu.iter().zip(cpu).enumerate() {
        if c.is_infinite() {
            assert!(g.is_infinite(), "{what}[{k}]: gpu {g}, cpu {c}");
            continue;
        }
        let err = (g - c).abs() / (1e-3 * c.abs() + 1e-3 * scale + 1e-30);
        assert!(err <= 1.0, "{what}[{k}]: gpu {g}, cpu {c}, scale {scale}");
        worst = worst.max(err);
    }
    eprintln!("{what}: {} elements, worst error {:.3} of tolerance", gpu.len(), worst);
}

pub fn check_vectors(what: &str, gpu: &[DVec3], cpu: &[DVec3]) {
    for a in 0..3 {
        let g: Vec<f64> = gpu.iter().map(|v| v[a]).collect();
        let c: Vec<f64> = cpu.iter().map(|v| v[a]).collect();
        check_scalars(&format!("{what}.{}", ["x", "y", "z"][a]), &g, &c);
    }
}
