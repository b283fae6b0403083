#![allow(clippy::unwrap_used)] // a test fails loudly where it unwraps
//! The viewer's frame loop driven headless: scripted egui input (pointer drags, the wheel,
//! keys) and actions, frame after frame, into the frame texture alone (no window), on whatever
//! adapter there is (lavapipe in CI). Each test checks that what the input asks for reaches
//! the GPU: the camera in the picture, the parameters in the step's uniform and its results.

use egui::{Event, Modifiers, PointerButton, Pos2, RawInput, Rect};
use metasurf_core::scene::Scene;
use metasurf_gpu::{GpuContext, GpuOptions};
use metasurf_viewer::orbit::TURN_PER_PIXEL;
use metasurf_viewer::{Action, FrameOutput, MethodChoice, Viewer, ViewerOptions};

const W: u32 = 96;
const H: u32 = 72;

fn viewer(paused: bool) -> Viewer {
    let ctx =
        GpuContext::new().expect("a GPU adapter (lavapipe: apt-get install mesa-vulkan-drivers)");
    eprintln!("adapter: {}", ctx.describe());
    let mut scene = Scene::load("glass").expect("the glass scene");
    scene.surface = scene.surface.with_count(2048);
    let options = ViewerOptions {
        size: (W, H),
        paused,
        steps_per_frame: Some(1),
        panels: false,
        ..Default::default()
    };
    Viewer::new(ctx, scene, GpuOptions::default(), options).expect("the viewer")
}

/// One frame's input: the screen and the events, at frame `k`'s time.
fn input(k: u32, events: Vec<Event>) -> RawInput {
    RawInput {
        screen_rect: Some(Rect::from_min_size(Pos2::ZERO, egui::vec2(W as f32, H as f32))),
        time: Some(f64::from(k) / 60.0),
        events,
        ..Default::default()
    }
}

fn button(x: f32, y: f32, button: PointerButton, pressed: bool) -> Event {
    Event::PointerButton { pos: Pos2::new(x, y), button, pressed, modifiers: Modifiers::NONE }
}

fn key(key: egui::Key) -> Vec<Event> {
    let k = |pressed| Event::Key {
        key,
        physical_key: None,
        pressed,
        repeat: false,
        modifiers: Modifiers::NONE,
    };
    vec![k(true), k(false)]
}

/// Runs frames, returning the last frame's output.
struct Script {
    v: Viewer,
    k: u32,
}

impl Script {
    fn frame(&mut self, events: Vec<Event>) -> FrameOutput {
        self.k += 1;
        self.v.frame(input(self.k, events)).expect("a frame")
    }

    /// A drag with `button` from the middle by `moves` steps of (dx, dy) points, one per frame.
    fn drag(&mut self, b: PointerButton, moves: u32, (dx, dy): (f32, f32)) {
        let (mut x, mut y) = (W as f32 / 2.0, H as f32 / 2.0);
        self.frame(vec![Event::PointerMoved(Pos2::new(x, y)), button(x, y, b, true)]);
        for _ in 0..moves {
            x += dx;
            y += dy;
            self.frame(vec![Event::PointerMoved(Pos2::new(x, y))]);
        }
        self.frame(vec![button(x, y, b, false)]);
    }

    fn picture(&self) -> Vec<u8> {
        self.v.read_frame().expect("the frame read back")
    }
}

/// Pixels that differ between two frames.
fn differing(a: &[u8], b: &[u8]) -> usize {
    a.chunks_exact(4).zip(b.chunks_exact(4)).filter(|(p, q)| p != q).count()
}

#[test]
fn scripted_pointer_and_keys_move_the_camera_and_the_playback() {
    let mut s = Script { v: viewer(true), k: 0 };
    s.frame(vec![]);
    let before = s.picture();
    let home = s.v.orbit;

    // A left drag of 5 × 8 points to the right orbits: the yaw falls by the pixels dragged
    // (egui may keep the first few points to tell a drag from a click), pitch and distance stay.
    s.drag(PointerButton::Primary, 5, (8.0, 0.0));
    let turned = (home.yaw - s.v.orbit.yaw) / TURN_PER_PIXEL;
    assert!(
        (24.0..=40.0 + 1e-9).contains(&turned),
        "a 40-pixel drag turned the yaw by {turned} pixels' worth"
    );
    assert_eq!(s.v.orbit.pitch, home.pitch);
    assert_eq!(s.v.orbit.distance, home.distance);
    s.frame(vec![]);
    let orbited = s.picture();
    let moved = differing(&before, &orbited);
    assert!(moved > (W * H / 20) as usize, "the orbit changed only {moved} pixels of the picture");

    // A right drag pans: the target moves, the view direction and distance stay.
    let o = s.v.orbit;
    s.drag(PointerButton::Secondary, 4, (0.0, 6.0));
    assert!((s.v.orbit.target - o.target).length() > 0.0, "the pan moved nothing");
    assert_eq!((s.v.orbit.yaw, s.v.orbit.pitch, s.v.orbit.distance), (o.yaw, o.pitch, o.distance));

    // The wheel zooms in (egui spreads a notch over a few frames).
    let d = s.v.orbit.distance;
    let at = Pos2::new(W as f32 / 2.0, H as f32 / 2.0);
    s.frame(vec![
        Event::PointerMoved(at),
        Event::MouseWheel {
            unit: egui::MouseWheelUnit::Point,
            delta: egui::vec2(0.0, 60.0),
            phase: egui::TouchPhase::Move,
            source: egui::MouseWheelSource::Wheel,
            modifiers: Modifiers::NONE,
        },
    ]);
    for _ in 0..20 {
        s.frame(vec![]);
    }
    assert!(
        s.v.orbit.distance < 0.95 * d,
        "the wheel left the distance at {} of {d}",
        s.v.orbit.distance
    );

    // C puts the camera back where it started; the picture is the first one again.
    s.frame(key(egui::Key::C));
    assert_eq!(s.v.orbit, home);
    s.frame(vec![]);
    assert_eq!(differing(&before, &s.picture()), 0, "reset camera, same time: the same picture");

    // Space plays: one scene step per frame (steps_per_frame 1); N steps once and pauses.
    let dt = s.v.sim.scene().dt;
    let t0 = s.v.sim.time();
    assert!(!s.v.playing);
    s.frame(key(egui::Key::Space));
    assert!(s.v.playing);
    for _ in 0..3 {
        s.frame(vec![]);
    }
    assert!(
        (s.v.sim.time() - (t0 + 4.0 * dt)).abs() < 1e-9,
        "time {} after 4 played frames from {t0}",
        s.v.sim.time()
    );
    s.frame(key(egui::Key::N));
    assert!(!s.v.playing);
    let t1 = s.v.sim.time();
    s.frame(vec![]);
    assert_eq!(s.v.sim.time(), t1, "paused after N: no steps");

    // Esc asks the window to close.
    assert!(s.frame(key(egui::Key::Escape)).quit);
}

#[test]
fn a_parameter_change_reaches_the_gpu_step_and_the_picture() {
    // Three viewers of one scene, stepped alike; one gets four times the repulsion and no
    // dispersion through the panel's action. The unchanged two agree with each other; the
    // changed one has the new constants in its step uniform and draws a different picture.
    let mut a = Script { v: viewer(false), k: 0 };
    let mut b = Script { v: viewer(false), k: 0 };
    let mut c = Script { v: viewer(false), k: 0 };
    let fp = b.v.sim.surface().sim_params().fp;
    let mut p = b.v.params.clone();
    p.repulsion *= 4.0;
    p.dispersion = false;
    p.feedback *= 0.5;
    b.v.apply(Action::Params(p.clone()), &mut FrameOutput::default()).expect("a live change");
    let sim = *b.v.sim.surface().sim_params();
    assert_eq!(sim.dispersion, 0);
    assert_eq!(sim.feedback, p.feedback as f32);
    assert!((sim.fp / fp - 4.0).abs() < 1e-5, "s_p went from {fp} to {}", sim.fp);
    assert_eq!(b.v.sim.scene().surface, p, "the scene's copy follows (its substeps use it)");
    for _ in 0..12 {
        a.frame(vec![]);
        b.frame(vec![]);
        c.frame(vec![]);
    }
    let (pa, pb, pc) = (a.picture(), b.picture(), c.picture());
    let same = differing(&pa, &pc);
    let changed = differing(&pa, &pb);
    eprintln!("pixels differing: unchanged twins {same}, changed {changed} of {}", W * H);
    assert!(
        changed > 10 * same + 20,
        "the change moved {changed} pixels, the twins differ by {same}"
    );

    // What sizes the buffers cannot change live: the action fails and says why; nothing moved.
    let mut q = b.v.params.clone();
    q.spacing *= 1.5;
    let e =
        b.v.apply(Action::Params(q), &mut FrameOutput::default()).expect_err("spacing is not live");
    assert!(e.to_string().contains("spacing"), "{e}");
    assert_eq!(b.v.params, p);

    // A new count takes effect on restart, from t = 0.
    b.v.apply(Action::Count(1024), &mut FrameOutput::default()).expect("count");
    b.v.apply(Action::Restart, &mut FrameOutput::default()).expect("restart");
    assert_eq!(b.v.params.count, 1024);
    assert_eq!(b.v.sim.surface().n, 1024);
    assert_eq!(b.v.sim.time(), 0.0);
    assert!(!b.v.params.dispersion, "the restart keeps the panel's parameters");
}

#[test]
fn the_split_view_shows_two_methods_and_their_flip_map() {
    let mut s = Script { v: viewer(true), k: 0 };
    s.frame(vec![]);
    let single = s.picture();
    s.v.apply(Action::SetMethodRight(MethodChoice::Raytrace), &mut FrameOutput::default()).unwrap();
    s.frame(vec![]);
    let split = s.picture();
    let half = (W / 2) as usize;
    let left_same = (0..H as usize).all(|y| {
        split[4 * (y * W as usize)..4 * (y * W as usize + half - 2)]
            == single[4 * (y * W as usize)..4 * (y * W as usize + half - 2)]
    });
    assert!(left_same, "the split's left half is the single picture's");
    // Right of the divider (two columns at W/2) the ray tracer's picture, not the points'.
    let right: usize = (0..H as usize)
        .map(|y| {
            let row = |img: &[u8]| {
                img[4 * (y * W as usize + half + 2)..4 * (y * W as usize + W as usize)].to_vec()
            };
            differing(&row(&split), &row(&single))
        })
        .sum();
    assert!(
        right > (H as usize * (half - 2)) / 50,
        "the ray tracer's half differs from the points' in {right} pixels"
    );
    s.v.apply(Action::ToggleFlip, &mut FrameOutput::default()).unwrap();
    s.frame(vec![]);
    let f = s.v.flip_mean.expect("a FLIP mean with the map on");
    assert!(f.is_finite() && (0.0..1.0).contains(&f), "FLIP {f}");
    assert!(differing(&s.picture(), &split) > 0, "the FLIP map replaced the right picture");
    eprintln!("FLIP of the ray tracer against the points: {f:.4}");
}

#[test]
fn screenshots_are_the_frame_and_a_resize_remakes_the_pictures() {
    let mut s = Script { v: viewer(true), k: 0 };
    let dir = std::env::temp_dir().join(format!("metasurf-view-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    s.v.options.out_dir = dir.clone();
    s.frame(vec![]);
    s.frame(key(egui::Key::P));
    let shot = dir.join("metasurf-view-0001.png");
    let png = image::open(&shot).expect("the screenshot").to_rgba8();
    assert_eq!(png.dimensions(), (W, H));
    // The key is handled before that frame is drawn: its screenshot is the frame before.
    s.frame(vec![]);
    assert_eq!(
        differing(png.as_raw(), &s.picture()),
        0,
        "a paused frame again is the same picture"
    );
    s.v.resize((64, 48)).unwrap();
    s.frame(vec![]);
    assert_eq!(s.v.read_frame().unwrap().len(), 64 * 48 * 4);
    assert_eq!((s.v.renderer().width, s.v.renderer().height), (64, 48));
    std::fs::remove_dir_all(&dir).ok();
}

/// The repository's drop sequence (SPlisHSPlasH, 25 fps, 31 frames), its first `frames`.
fn drop_files(frames: usize) -> Vec<std::path::PathBuf> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/splishsplash-drop-r0.025/bgeo");
    (1..=frames).map(|k| dir.join(format!("ParticleData_Fluid_{k}.bgeo"))).collect()
}

#[test]
fn a_file_sequence_plays_seeks_and_stops_at_its_end() {
    let ctx = GpuContext::new().expect("a GPU adapter");
    let scene = Scene::from_files(drop_files(6), 25.0, 1024, 2.0).expect("the drop frames");
    let options = ViewerOptions {
        size: (W, H),
        steps_per_frame: Some(4),
        panels: false,
        ..Default::default()
    };
    let mut s =
        Script { v: Viewer::new(ctx, scene, GpuOptions::default(), options).unwrap(), k: 0 };
    let d = s.v.sim.duration().expect("a sequence has a length");
    let dt = s.v.sim.scene().dt;
    assert!((d - 5.0 / 25.0).abs() < 1e-9, "6 frames at 25 fps last {d} s");
    s.frame(vec![]);
    assert!((s.v.sim.time() - 4.0 * dt).abs() < 1e-9);
    let early = s.picture();
    // The timeline: a jump to 0.16 s, the particles settled over the atoms there.
    s.v.apply(Action::Seek(0.16), &mut FrameOutput::default()).unwrap();
    assert!((s.v.sim.time() - 0.16).abs() <= 0.5 * dt, "seek to 0.16 s gave {}", s.v.sim.time());
    s.v.playing = false;
    s.frame(vec![]);
    assert!(differing(&early, &s.picture()) > 0, "the picture at 0.16 s is the one at 0.04 s");
    // Played on, it stops at the last frame; Space there starts it again from 0.
    s.v.playing = true;
    for _ in 0..8 {
        s.frame(vec![]);
    }
    assert!(!s.v.playing, "playback ran past the sequence's end");
    assert!(
        (s.v.sim.time() - d).abs() < 1e-9,
        "playback stops at the last frame, not past it: t = {}",
        s.v.sim.time()
    );
    s.frame(key(egui::Key::Space));
    assert!(
        s.v.playing && s.v.sim.time() <= 4.0 * dt + 1e-9,
        "Space at the end restarts from 0: t = {}",
        s.v.sim.time()
    );
    let m = {
        s.v.apply(Action::Measure, &mut FrameOutput::default()).unwrap();
        s.v.metrics.expect("metrics on demand")
    };
    assert!(m.hole_fraction.is_finite() && m.adherence_rms.is_finite(), "{m:?}");
}

#[test]
fn a_live_fluid_scene_runs_in_the_viewer() {
    let ctx = GpuContext::new().expect("a GPU adapter");
    let scene = Scene::load("double-dam-break").unwrap().coarsened(1500.0).0;
    let options = ViewerOptions {
        size: (W, H),
        steps_per_frame: Some(1),
        panels: false,
        ..Default::default()
    };
    let mut s =
        Script { v: Viewer::new(ctx, scene, GpuOptions::default(), options).unwrap(), k: 0 };
    assert!(matches!(s.v.sim, metasurf_gpu::sim::GpuScene::Live(_)), "a pbf scene runs live");
    let dt = s.v.sim.scene().dt;
    s.frame(vec![]);
    let first = s.picture();
    for _ in 0..5 {
        s.frame(vec![]);
    }
    assert!((s.v.sim.time() - 6.0 * dt).abs() < 1e-9, "t = {}", s.v.sim.time());
    assert!(differing(&first, &s.picture()) > 0, "the fluid moved and the picture did not");
    let mut p = s.v.params.clone();
    p.feedback *= 2.0;
    s.v.apply(Action::Params(p.clone()), &mut FrameOutput::default())
        .expect("live parameters on a live scene");
    assert_eq!(s.v.sim.surface().sim_params().feedback, p.feedback as f32);
}

#[test]
fn a_recording_is_an_mp4_of_the_frames_drawn() {
    let has_ffmpeg = std::process::Command::new("ffmpeg")
        .arg("-version")
        .output()
        .is_ok_and(|o| o.status.success());
    let mut s = Script { v: viewer(false), k: 0 };
    let dir = std::env::temp_dir().join(format!("metasurf-view-rec-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    s.v.options.out_dir = dir.clone();
    s.frame(key(egui::Key::O));
    if !has_ffmpeg {
        // Without ffmpeg the key says so and the viewer goes on.
        assert!(s.v.status.contains("ffmpeg"), "{}", s.v.status);
        eprintln!("SKIPPED the MP4 itself: no ffmpeg on this machine");
        return;
    }
    for _ in 0..4 {
        s.frame(vec![]);
    }
    s.frame(key(egui::Key::O));
    let mp4 = dir.join("metasurf-view-0001.mp4");
    assert!(s.v.status.contains("(5 frames)"), "{}", s.v.status);
    assert!(std::fs::metadata(&mp4).is_ok_and(|m| m.len() > 0), "no MP4 at {}", mp4.display());
    let probe = std::process::Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-count_frames",
            "-show_entries",
            "stream=nb_read_frames,width,height",
            "-of",
            "csv=p=0",
        ])
        .arg(&mp4)
        .output();
    if let Ok(out) = probe {
        let text = String::from_utf8_lossy(&out.stdout);
        assert_eq!(text.trim(), format!("{W},{H},5"), "ffprobe of the recording");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn with_the_panels_at_two_pixels_per_point_the_view_is_the_area_beside_them() {
    // A HiDPI screen: 2 physical pixels per point. The frame is W×H physical pixels, egui's
    // screen W/2 × H/2 points; the panel takes the right of it, and the renderers draw the rest
    // at its physical size.
    let ctx = GpuContext::new().expect("a GPU adapter");
    let mut scene = Scene::load("lava").unwrap();
    scene.surface = scene.surface.with_count(1024);
    let (w, h) = (480u32, 240u32);
    let options = ViewerOptions { size: (w, h), paused: true, panels: true, ..Default::default() };
    let mut v = Viewer::new(ctx, scene, GpuOptions::default(), options).unwrap();
    let input = || {
        let mut i = RawInput {
            screen_rect: Some(Rect::from_min_size(
                Pos2::ZERO,
                egui::vec2(w as f32 / 2.0, h as f32 / 2.0),
            )),
            ..Default::default()
        };
        i.viewports.entry(egui::ViewportId::ROOT).or_default().native_pixels_per_point = Some(2.0);
        i
    };
    v.frame(input()).unwrap();
    v.frame(input()).unwrap();
    let r = v.renderer();
    assert!(
        r.width < w && r.width > w / 4,
        "the view is {} of {w} pixels wide beside the panel",
        r.width
    );
    assert_eq!(r.height, h, "the view spans the height in physical pixels");
    // A left drag of 10 points turns by 20 pixels' worth.
    let yaw = v.orbit.yaw;
    let at = |x: f32| Pos2::new(x, 60.0);
    let mut frame = |events: Vec<Event>| {
        let mut i = input();
        i.events = events;
        v.frame(i).unwrap();
    };
    frame(vec![Event::PointerMoved(at(40.0)), button(40.0, 60.0, PointerButton::Primary, true)]);
    for k in 1..=5 {
        frame(vec![Event::PointerMoved(at(40.0 + 2.0 * k as f32))]);
    }
    frame(vec![button(50.0, 60.0, PointerButton::Primary, false)]);
    let turned = (yaw - v.orbit.yaw) / TURN_PER_PIXEL;
    assert!(
        turned > 0.0 && turned <= 20.0 + 1e-9,
        "10 points at 2 px/pt turned {turned} pixels' worth"
    );
}
