//! Snapshot tests of the renderers (128×128 on lavapipe): on every scene the chapter's splats must
//! stay within a FLIP error of the ray-traced exact field, both must match their reference PNGs in
//! `tests/snapshots/` (METASURF_UPDATE_SNAPSHOTS=1 rewrites them; a missing reference fails under
//! CI), and a splat pass broken on purpose must fail the points-vs-ray-traced bound.

#![allow(clippy::unwrap_used)] // tests: a failed call is a failed test

use metasurf_core::scene::Scene;
use metasurf_gpu::render::{flip_map, flip_mean, psnr, Camera, Image, Method, Renderer};
use metasurf_gpu::sim::GpuSimulation;
use metasurf_gpu::{GpuContext, GpuOptions};
use std::path::PathBuf;

/// Points against the ray-traced truth, mean FLIP. The worst scene on lavapipe (2026-12-13) is
/// listed in the README; the bound leaves room for other adapters' rounding.
const POINTS_VS_TRUTH: f32 = 0.04;
/// A render against its own reference PNG (same method, same scene): only rounding may differ.
const SAME_METHOD: f32 = 0.02;

const SIZE: u32 = 128;

fn snapshot_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/snapshots")
}

fn check_snapshot(name: &str, img: &Image) {
    let path = snapshot_dir().join(format!("{name}.png"));
    let update = std::env::var_os("METASURF_UPDATE_SNAPSHOTS").is_some();
    if update || (!path.exists() && std::env::var_os("CI").is_none()) {
        img.save_png(&path).unwrap();
        eprintln!("wrote {}", path.display());
        return;
    }
    let reference = Image::load_png(&path)
        .unwrap_or_else(|e| panic!("{}: missing or unreadable reference ({e})", path.display()));
    let f = flip_mean(&reference, img).unwrap();
    if f > SAME_METHOD {
        let out = std::env::temp_dir();
        img.save_png(&out.join(format!("{name}-actual.png"))).unwrap();
        flip_map(&reference, img)
            .unwrap()
            .save_png(&out.join(format!("{name}-difference.png")))
            .unwrap();
        panic!(
            "{name}: FLIP {f} against {} (> {SAME_METHOD}); actual and difference in {}",
            path.display(),
            out.display()
        );
    }
}

fn render_scene(ctx: &GpuContext, name: &str) -> (Image, Image, Image) {
    let scene = Scene::load(name).unwrap();
    let dt = scene.dt;
    let mut sim = GpuSimulation::new(scene, ctx, GpuOptions::default()).unwrap();
    for _ in 0..(1.0 / dt).round() as u32 {
        sim.step().unwrap();
    }
    sim.prepare_render().unwrap();
    let (lo, hi) = sim.sim.atoms().bounds().unwrap();
    let cam = Camera::framing(lo, hi);
    let mut r = Renderer::new(ctx, &sim.gpu, SIZE, SIZE).unwrap();
    let points = r.render(&sim.gpu, &cam, Method::Points, 0).unwrap();
    let truth = r.render(&sim.gpu, &cam, Method::Raytrace, 0).unwrap();
    let broken = r.render(&sim.gpu, &cam, Method::Points, 1).unwrap();
    (points, truth, broken)
}

#[test]
fn points_match_the_ray_traced_field_on_every_scene() {
    let ctx = GpuContext::new().expect("GPU adapter");
    eprintln!("adapter: {}", ctx.describe());
    for name in Scene::builtin_names() {
        let (points, truth, broken) = render_scene(&ctx, name);
        let f = flip_mean(&truth, &points).unwrap();
        let fb = flip_mean(&truth, &broken).unwrap();
        eprintln!(
            "{name}: points vs ray traced FLIP {f:.4} (PSNR {:.1} dB); broken shading FLIP {fb:.4}",
            psnr(&truth, &points)
        );
        check_snapshot(&format!("{name}-points"), &points);
        check_snapshot(&format!("{name}-raytrace"), &truth);
        assert!(f < POINTS_VS_TRUTH, "{name}: points vs ray traced FLIP {f}");
        assert!(fb > POINTS_VS_TRUTH, "{name}: the broken shading pass went unnoticed (FLIP {fb})");
    }
}
