//! Snapshot tests of the renderers (128×128 on lavapipe): on every scene the chapter's splats must
//! stay within a FLIP error of the ray-traced exact field, both must match their reference PNGs in
//! `tests/snapshots/` (METASURF_UPDATE_SNAPSHOTS=1 rewrites them; a missing reference fails under
//! CI), and a splat pass broken on purpose (the shading, or the visibility test) must fail the
//! points-vs-ray-traced bound. Marching cubes at 64³ is held to its own bound and snapshot, and
//! the atomic and hardware-raster splat back ends must agree with the default tiled one.

#![allow(clippy::unwrap_used)] // tests: a failed call is a failed test

use metasurf_core::scene::Scene;
use metasurf_gpu::compare::{flip_map, flip_mean, psnr, Image};
use metasurf_gpu::render::{Camera, Method, RenderFlags, Renderer, SplatBackend, TestSwitches};
use metasurf_gpu::sim::{gpu_simulation, GpuSimulation, GpuSimulationExt};
use metasurf_gpu::{GpuContext, GpuOptions};
use std::path::PathBuf;

/// Points against the ray-traced truth, mean FLIP. The worst scene on lavapipe (2026-12-13) is
/// listed in the README; the bound leaves room for other adapters' rounding.
const POINTS_VS_TRUTH: f32 = 0.04;
/// A render against its own reference PNG (same method, same scene): only rounding may differ.
const SAME_METHOD: f32 = 0.02;

const SIZE: u32 = 128;
/// Marching cubes at this resolution against the ray tracer, mean FLIP.
const MC_VS_TRUTH: f32 = 0.04;
const MC_RES: u32 = 64;
/// The atomic and raster splat back ends against the tiled one: the same passes (the atomic one
/// with the same 16.16 fixed-point sums, the raster one summing floats in the blender).
const BACKENDS_AGREE: f32 = 0.01;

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

/// Every picture the test takes of one scene.
struct Shots {
    points: Image,
    truth: Image,
    /// The other splat back ends (atomic, raster), which must agree with the default (tiled).
    backends: Vec<(SplatBackend, Image)>,
    mc: Image,
    broken_shading: Image,
    broken_visibility: Image,
}

fn render_scene(ctx: &GpuContext, name: &str) -> Shots {
    let scene = Scene::load(name).unwrap();
    let glass = scene.glass.as_ref().map(Into::into);
    let (sim, cam) = settled(ctx, scene, 1.0);
    let mut r = Renderer::new(ctx, &sim.stepper.gpu, SIZE, SIZE).unwrap();
    r.glass = glass;
    assert_eq!(r.backend, SplatBackend::Tiled, "the default splat back end");
    let picture = RenderFlags::empty();
    let mut switched = |switches| {
        r.render_with_test_switches(&sim.stepper.gpu, &cam, Method::Points, picture, switches)
            .unwrap()
    };
    let broken_shading = switched(TestSwitches::BREAK_SHADING);
    let broken_visibility = switched(TestSwitches::BREAK_VISIBILITY);
    // The footprint bound must not cut any disk: 3× wider footprints give the same image.
    let wide = switched(TestSwitches::WIDE_FOOTPRINTS);
    let points = r.render(&sim.stepper.gpu, &cam, Method::Points, picture).unwrap();
    let truth = r.render(&sim.stepper.gpu, &cam, Method::Raytrace, picture).unwrap();
    let mc = r.render(&sim.stepper.gpu, &cam, Method::Mc(MC_RES), picture).unwrap();
    assert!(wide == points, "{name}: wider splat footprints change the image");
    let mut backends = Vec::new();
    for b in [SplatBackend::Atomic, SplatBackend::Raster] {
        r.backend = b;
        backends.push((b, r.render(&sim.stepper.gpu, &cam, Method::Points, picture).unwrap()));
    }
    Shots { points, truth, backends, mc, broken_shading, broken_visibility }
}

#[test]
fn points_match_the_ray_traced_field_on_every_scene() {
    let ctx = GpuContext::new().expect("GPU adapter");
    eprintln!("adapter: {}", ctx.describe());
    for name in Scene::builtin_names() {
        let s = render_scene(&ctx, name);
        let f = flip_mean(&s.truth, &s.points).unwrap();
        let fm = flip_mean(&s.truth, &s.mc).unwrap();
        let fs = flip_mean(&s.truth, &s.broken_shading).unwrap();
        let fv = flip_mean(&s.truth, &s.broken_visibility).unwrap();
        eprintln!(
            "{name}: points vs ray traced FLIP {f:.4} (PSNR {:.1} dB), mc {MC_RES}³ {fm:.4}; broken shading {fs:.4}, broken visibility {fv:.4}",
            psnr(&s.truth, &s.points)
        );
        check_snapshot(&format!("{name}-points"), &s.points);
        check_snapshot(&format!("{name}-raytrace"), &s.truth);
        check_snapshot(&format!("{name}-mc"), &s.mc);
        assert!(f < POINTS_VS_TRUTH, "{name}: points vs ray traced FLIP {f}");
        assert!(fm < MC_VS_TRUTH, "{name}: marching cubes vs ray traced FLIP {fm}");
        // A broken pass must fail this test: the bound against the ray tracer, or the points'
        // stored snapshot (the reference check_snapshot compares with).
        let reference = Image::load_png(&snapshot_dir().join(format!("{name}-points.png")))
            .unwrap_or_else(|_| s.points.clone());
        for (what, img, ft) in
            [("shading", &s.broken_shading, fs), ("visibility", &s.broken_visibility, fv)]
        {
            let fr = flip_mean(&reference, img).unwrap();
            eprintln!("{name}: broken {what}: FLIP {ft:.4} vs ray traced, {fr:.4} vs the snapshot");
            assert!(
                ft > POINTS_VS_TRUTH || fr > SAME_METHOD,
                "{name}: the broken {what} pass went unnoticed (FLIP {ft} vs ray traced, {fr} vs the snapshot)"
            );
        }
        for (b, img) in &s.backends {
            if *b == SplatBackend::Atomic {
                // The same 16.16 fixed-point sums with integer atomics: the same image.
                assert!(*img == s.points, "{name}: the atomic back end differs from the tiled one");
            }
            let fb = flip_mean(&s.points, img).unwrap();
            eprintln!("{name}: {} back end vs tiled FLIP {fb:.4}", b.name());
            assert!(
                fb < BACKENDS_AGREE,
                "{name}: the {} splat back end differs (FLIP {fb})",
                b.name()
            );
        }
    }
}

/// `scene` stepped on the GPU for `seconds`, ready to render, and a camera framing its atoms.
fn settled(ctx: &GpuContext, scene: Scene, seconds: f64) -> (GpuSimulation, Camera) {
    let dt = scene.dt;
    let mut sim = gpu_simulation(scene, ctx, GpuOptions::default()).unwrap();
    for _ in 0..(seconds / dt).round() as u32 {
        sim.try_step().unwrap();
    }
    sim.prepare_render().unwrap();
    let (lo, hi) = sim.atoms().bounds().unwrap();
    (sim, Camera::framing(lo, hi))
}

/// The adaptive splat size (radius × √(σ_even/σ), up to 2×) fills the gaps of a sampling with a
/// third of the particles its spacing needs: image-space holes (pixels where the ray tracer finds
/// the surface and the points do not) must drop to less than half.
#[test]
fn adaptive_splat_size_fills_gaps() {
    use metasurf_gpu::compare::hole_fraction;
    const MASK: RenderFlags = RenderFlags::MASK;
    let ctx = GpuContext::new().expect("GPU adapter");
    let mut scene = Scene::load("blob").unwrap();
    scene.surface.count /= 3; // same spacing: gaps
    let (sim, cam) = settled(&ctx, scene, 0.5);
    let mut r = Renderer::new(&ctx, &sim.stepper.gpu, SIZE, SIZE).unwrap();
    let truth = r.render(&sim.stepper.gpu, &cam, Method::Raytrace, MASK).unwrap();
    let fixed =
        hole_fraction(&truth, &r.render(&sim.stepper.gpu, &cam, Method::Points, MASK).unwrap());
    r.adaptive_size = 2.0;
    let adaptive =
        hole_fraction(&truth, &r.render(&sim.stepper.gpu, &cam, Method::Points, MASK).unwrap());
    let (fixed, adaptive) = (fixed.unwrap(), adaptive.unwrap());
    eprintln!("holes: fixed size {:.2} %, adaptive {:.2} %", 100.0 * fixed, 100.0 * adaptive);
    assert!(fixed > 0.01, "a third of the particles leaves holes ({fixed})");
    assert!(adaptive < 0.5 * fixed, "adaptive {adaptive} vs fixed {fixed}");
}

/// The tiled back end at an image size that is not a multiple of its 16-pixel tiles, and with
/// tile lists far too small at first: the frame drawn with them (its cut tiles walk every
/// splat) and the next one (the renderer grew the lists when the first frame's total came
/// back) must both equal the atomic back end's, pixel for pixel.
#[test]
fn tiled_splats_handle_partial_tiles_and_list_overflow() {
    let ctx = GpuContext::new().expect("GPU adapter");
    let (sim, cam) = settled(&ctx, Scene::load("blob").unwrap(), 0.5);
    let mut r = Renderer::new(&ctx, &sim.stepper.gpu, 100, 75).unwrap();
    r.backend = SplatBackend::Atomic;
    let atomic = r.render(&sim.stepper.gpu, &cam, Method::Points, RenderFlags::empty()).unwrap();
    r.backend = SplatBackend::Tiled;
    r.prepare_splats(&sim.stepper.gpu, Some(16)).unwrap();
    assert_eq!(r.tile_list_capacity(), Some(16));
    let short = r.render(&sim.stepper.gpu, &cam, Method::Points, RenderFlags::empty()).unwrap();
    assert!(short == atomic, "tiled (its lists cut short) differs from atomic");
    let tiled = r.render(&sim.stepper.gpu, &cam, Method::Points, RenderFlags::empty()).unwrap();
    let grown = r.tile_list_capacity().unwrap();
    assert!(grown > 16, "the tile lists were not grown ({grown})");
    assert!(tiled == atomic, "tiled (after growing its lists) differs from atomic");
}

/// A frame rendered without waiting (`render_pending`) is the picture of the particles as they
/// were when it was queued, though the surface steps on and two more frames are queued before
/// it is collected: every byte equals the blocking `render` of the same state, for each frame,
/// collected in order, with the staging buffers reused.
#[test]
fn a_pending_frame_is_the_picture_of_its_own_step() {
    let ctx = GpuContext::new().expect("GPU adapter");
    let (mut sim, cam) = settled(&ctx, Scene::load("droplets").unwrap(), 0.3);
    let mut r = Renderer::new(&ctx, &sim.stepper.gpu, 64, 48).unwrap();
    let mut blocking = Vec::new();
    let mut pending = std::collections::VecDeque::new();
    let mut collected = Vec::new();
    for frame in 0..5 {
        let g = &sim.stepper.gpu;
        blocking.push(r.render(g, &cam, Method::Points, RenderFlags::empty()).unwrap());
        pending.push_back(r.render_pending(g, &cam, Method::Points, RenderFlags::empty()).unwrap());
        for _ in 0..3 {
            sim.try_step().unwrap();
        }
        sim.prepare_render().unwrap();
        if frame >= 2 {
            collected.push(r.finish(pending.pop_front().unwrap()).unwrap());
        }
    }
    collected.extend(pending.into_iter().map(|p| r.finish(p).unwrap()));
    assert!(blocking.windows(2).all(|w| w[0] != w[1]), "the frames differ: the surface moved");
    for (k, (a, b)) in blocking.iter().zip(&collected).enumerate() {
        assert!(a == b, "frame {k}: the pending picture is not its own step's");
    }
}

/// A frame left in its mapped staging buffer (`finish_frame`, as `render` hands frames to the
/// PNG workers) holds the bytes of the blocking `render` of the same state; past
/// `Renderer::MAX_MAPPED` frames held at once the next ones come copied; once the mapped ones
/// are dropped (one of them read and dropped on another thread, as the PNG workers do), all
/// their buffers come back: as many frames are mapped again at once, still right; and a frame
/// that outlives its renderer can still be read and dropped.
#[test]
fn a_mapped_frame_holds_the_picture_and_gives_its_buffer_back() {
    use metasurf_gpu::render::Frame;
    let ctx = GpuContext::new().expect("GPU adapter");
    let (mut sim, cam) = settled(&ctx, Scene::load("droplets").unwrap(), 0.1);
    let mut r = Renderer::new(&ctx, &sim.stepper.gpu, 32, 24).unwrap();
    let shoot = |sim: &mut GpuSimulation, r: &mut Renderer| {
        sim.try_step().unwrap();
        sim.prepare_render().unwrap();
        let g = &sim.stepper.gpu;
        let blocking = r.render(g, &cam, Method::Points, RenderFlags::empty()).unwrap();
        let pending = r.render_pending(g, &cam, Method::Points, RenderFlags::empty()).unwrap();
        (blocking, r.finish_frame(pending).unwrap())
    };
    let check = |k: usize, blocking: &Image, frame: &Frame| {
        assert_eq!(frame.size(), (blocking.width, blocking.height), "frame {k}");
        let same = frame.with_rgba(|b| b == blocking.rgba.as_slice()).unwrap();
        assert!(same, "frame {k}: not the picture of its own step");
    };
    let held: Vec<(Image, Frame)> =
        (0..Renderer::MAX_MAPPED + 2).map(|_| shoot(&mut sim, &mut r)).collect();
    for (k, (blocking, frame)) in held.iter().enumerate() {
        check(k, blocking, frame);
        let mapped = matches!(frame, Frame::Mapped(_));
        assert_eq!(mapped, k < Renderer::MAX_MAPPED, "frame {k}: mapped {mapped}");
    }
    assert!(held.windows(2).any(|w| w[0].0 != w[1].0), "the frames differ: the surface moved");
    let mut held = held.into_iter();
    let (blocking, frame) = held.next().unwrap();
    std::thread::spawn(move || check(0, &blocking, &frame)).join().expect("read on a thread");
    drop(held);
    let again: Vec<(Image, Frame)> =
        (0..Renderer::MAX_MAPPED).map(|_| shoot(&mut sim, &mut r)).collect();
    for (k, (blocking, frame)) in again.iter().enumerate() {
        check(k, blocking, frame);
        assert!(matches!(frame, Frame::Mapped(_)), "after the drop, frame {k} is copied");
    }
    drop(r);
    for (k, (blocking, frame)) in again.iter().enumerate() {
        check(k, blocking, frame);
    }
    drop(again);
}

/// Field-normal shading of the tiled points (`field_shade.wgsl`): the coverage (mask) is the
/// splats' own, pixel for pixel; every covered pixel may change and no uncovered one does; and
/// the picture comes nearer the ray-traced truth than the splats' blended normals, by at least
/// half, and nearer than marching cubes at [`MC_RES`]³, on every built-in scene.
#[test]
fn field_normals_keep_the_coverage_and_approach_the_truth() {
    let ctx = GpuContext::new().expect("GPU adapter");
    for name in Scene::builtin_names() {
        let scene = Scene::load(name).unwrap();
        let (sim, cam) = settled(&ctx, scene, 1.0);
        let mut r = Renderer::new(&ctx, &sim.stepper.gpu, SIZE, SIZE).unwrap();
        let g = &sim.stepper.gpu;
        let (mask, picture) = (RenderFlags::MASK, RenderFlags::empty());
        let truth = r.render(g, &cam, Method::Raytrace, picture).unwrap();
        let mc = r.render(g, &cam, Method::Mc(MC_RES), picture).unwrap();
        let splat_mask = r.render(g, &cam, Method::Points, mask).unwrap();
        let splats = r.render(g, &cam, Method::Points, picture).unwrap();
        r.field_normals = true;
        let field_mask = r.render(g, &cam, Method::Points, mask).unwrap();
        let field = r.render(g, &cam, Method::Points, picture).unwrap();
        assert!(field_mask == splat_mask, "{name}: field normals changed the coverage");
        // Only covered pixels may differ.
        let covered = |i: usize| splat_mask.rgba[4 * i] != 0;
        let changed = (0..(SIZE * SIZE) as usize)
            .filter(|&i| field.rgba[4 * i..4 * i + 4] != splats.rgba[4 * i..4 * i + 4])
            .inspect(|&i| assert!(covered(i), "{name}: uncovered pixel {i} changed"))
            .count();
        let (fs, ff, fm) = (
            flip_mean(&truth, &splats).unwrap(),
            flip_mean(&truth, &field).unwrap(),
            flip_mean(&truth, &mc).unwrap(),
        );
        eprintln!(
            "{name}: FLIP vs ray traced: splat normals {fs:.4}, field normals {ff:.4}, mc {MC_RES}³ {fm:.4}; {changed} pixels changed"
        );
        assert!(changed > 0, "{name}: the field-normal pass changed nothing");
        assert!(ff < 0.5 * fs, "{name}: field normals {ff} vs splat normals {fs}");
        assert!(ff < fm, "{name}: field normals {ff} vs marching cubes {fm}");
    }
}
