//! The viewer's frame loop, without a window: [`Viewer::frame`] takes one frame's input as egui
//! sees it (`egui::RawInput`: pointer, wheel, keys, the screen's size and scale) and draws the
//! frame into its frame texture. The window (`window.rs`) and the headless tests drive it the
//! same way.
//!
//! How it works, per frame:
//! 1. egui runs the panels (playback, timeline, methods, the chapter's parameters, look,
//!    metrics) and the overlay (fps, per-pass GPU times); the 3D view is the central area
//!    under them: a left drag orbits, a right or middle drag pans, the wheel zooms
//!    ([`crate::orbit::Orbit`]). Keys and buttons become [`Action`]s, applied after the UI.
//! 2. The scene steps: while playing, as many scene steps as the wall time since the last
//!    frame times the speed holds (at most [`MAX_STEPS_PER_FRAME`]; the overlay says when the
//!    GPU is slower than real time), or a fixed number per frame where the options ask.
//! 3. The renderer of `metasurf render` draws the picture in place ([`Renderer::render_in_place`]),
//!    and a second one the split view's right picture; with the FLIP map on, both are read
//!    back and the map (nv-flip, on the CPU) replaces the right picture.
//! 4. The pictures go into the frame texture ([`crate::display::Compose`]), egui's panels over
//!    them, all in one submission; a screenshot or a recording reads the frame texture back.

use crate::controls::{action_for, Action, MethodChoice, KEYS, MOUSE};
use crate::display::{frame_texture, read_frame, Compose, FRAME_FORMAT};
use crate::orbit::Orbit;
use crate::record::{next_free, save_png, Recorder};
use crate::ViewerError;
use metasurf_core::quality::metrics::Metrics;
use metasurf_core::scene::Scene;
use metasurf_core::surface::SurfaceParams;
use metasurf_gpu::compare::flip_map_and_mean;
use metasurf_gpu::device::storage;
use metasurf_gpu::render::{Camera, RenderFlags, Renderer, SplatBackend};
use metasurf_gpu::sim::GpuScene;
use metasurf_gpu::{GpuContext, GpuOptions};
use std::path::PathBuf;
use std::time::Instant;

/// The most scene steps one frame takes while playing: past it playback runs slower than
/// real time rather than the frame rate falling further.
pub const MAX_STEPS_PER_FRAME: u32 = 8;
/// Frames per second that recordings are written at.
pub const RECORD_FPS: u32 = 30;

/// How the viewer starts.
#[derive(Debug, Clone)]
pub struct ViewerOptions {
    /// The frame's size in physical pixels (a window's inner size).
    pub size: (u32, u32),
    /// Simulated seconds stepped before the first frame (as `render --warmup`).
    pub warmup: f64,
    pub paused: bool,
    /// Scene steps per frame while playing, whatever the wall time (None: follow the wall
    /// clock). Scripted runs use it to be reproducible.
    pub steps_per_frame: Option<u32>,
    pub panels: bool,
    pub method: MethodChoice,
    pub adaptive_size: f64,
    pub glass: bool,
    pub field_normals: bool,
    /// Per-pass GPU times in the overlay (the adapter's timestamps; a wait per pass group).
    pub timing: bool,
    /// Where screenshots and recordings go.
    pub out_dir: PathBuf,
    /// The camera's position and aim instead of the scene's (as `render --eye/--target`).
    pub eye: Option<glam::DVec3>,
    pub target: Option<glam::DVec3>,
}

impl Default for ViewerOptions {
    fn default() -> Self {
        Self {
            size: (1280, 720),
            warmup: 0.0,
            paused: false,
            steps_per_frame: None,
            panels: true,
            method: MethodChoice::Points(SplatBackend::Tiled),
            adaptive_size: 1.0,
            glass: true,
            field_normals: true,
            timing: true,
            out_dir: PathBuf::from("."),
            eye: None,
            target: None,
        }
    }
}

/// What the window does after a frame.
#[derive(Default)]
#[allow(missing_debug_implementations)] // egui's PlatformOutput has no Debug
pub struct FrameOutput {
    /// egui's requests to the platform (cursor, clipboard, …).
    pub platform: egui::PlatformOutput,
    pub quit: bool,
    /// Draw the next frame at once (playing, recording, or egui animating); else the window
    /// waits for input, or for `repaint_after` (egui's next timed repaint: a tooltip, a caret).
    pub again: bool,
    pub repaint_after: Option<std::time::Duration>,
}

/// Wall times of the last frame and a running frame rate.
#[derive(Debug, Clone, Default)]
pub struct FrameStats {
    pub fps: f64,
    pub frame_ms: f64,
    pub step_ms: f64,
    pub render_ms: f64,
    /// Scene steps in the last frame.
    pub steps: u32,
    /// Simulated seconds per wall second asked of the playback that it could not keep up.
    pub behind: bool,
    /// GPU ms per pass of the last render, and of the surface's last step.
    pub render_passes: Vec<(&'static str, f64)>,
    pub step_passes: Vec<(&'static str, f64)>,
}

/// The viewer: a scene on the GPU, its camera and the renderers, drawn into a frame texture.
pub struct Viewer {
    pub ctx: GpuContext,
    /// The scene as loaded, for restarts (its surface parameters follow the panel).
    scene: Scene,
    gpu: GpuOptions,
    pub sim: GpuScene,
    pub orbit: Orbit,
    home: Orbit,
    pub options: ViewerOptions,
    pub playing: bool,
    /// Playback speed: simulated seconds per wall second.
    pub speed: f64,
    /// The split view's right method, when on.
    pub split: Option<MethodChoice>,
    /// Split column as a fraction of the width.
    pub split_at: f32,
    pub flip: bool,
    pub help: bool,
    /// Each pass's GPU time in the overlay (else the totals).
    pub pass_times: bool,
    /// The panel's surface parameters (applied live where they can be).
    pub params: SurfaceParams,
    /// The particle count the next restart takes.
    pub count: usize,
    pub metrics: Option<Metrics>,
    pub flip_mean: Option<f32>,
    /// The last message for the user (an error, a file written).
    pub status: String,
    pub stats: FrameStats,
    pub frames: u64,
    size: (u32, u32),
    /// The 3D view's area in the frame, physical pixels (x0, y0, width, height): the frame
    /// less the panels. The renderers draw at its size.
    view: (u32, u32, u32, u32),
    left: Renderer,
    right: Option<Renderer>,
    flip_buffer: Option<wgpu::Buffer>,
    compose: Compose,
    frame: wgpu::Texture,
    egui: egui::Context,
    egui_renderer: egui_wgpu::Renderer,
    recorder: Option<Recorder>,
    /// Simulated seconds owed to the playback (wall time × speed not yet stepped).
    owed: f64,
    last_time: Option<f64>,
    last_frame: Option<Instant>,
    queued_steps: u32,
    /// The 3D area the last UI pass laid out.
    next_view: (u32, u32, u32, u32),
}

impl std::fmt::Debug for Viewer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Viewer")
            .field("scene", &self.scene.name)
            .field("size", &self.size)
            .field("orbit", &self.orbit)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

impl Viewer {
    /// The scene on `ctx`, stepped `options.warmup` seconds, and the renderers at `options.size`.
    pub fn new(
        ctx: GpuContext,
        scene: Scene,
        gpu: GpuOptions,
        options: ViewerOptions,
    ) -> Result<Self, ViewerError> {
        let mut sim = GpuScene::new(&ctx, scene.clone(), gpu)?;
        let dt = scene.dt;
        let warm = (options.warmup.max(0.0) / dt).round() as u64;
        for _ in 0..warm {
            sim.step()?;
        }
        let size = (options.size.0.clamp(1, 8192), options.size.1.clamp(1, 8192));
        let mut camera = sim.camera(size);
        camera.eye = options.eye.unwrap_or(camera.eye);
        camera.target = options.target.unwrap_or(camera.target);
        let orbit = Orbit::from_camera(&camera);
        let left = Renderer::new(&ctx, sim.surface(), size.0, size.1)?;
        let compose = Compose::new(&ctx.device);
        let frame = frame_texture(&ctx.device, size);
        let egui_renderer = egui_wgpu::Renderer::new(&ctx.device, FRAME_FORMAT, Default::default());
        let params = scene.surface.clone();
        let count = params.count;
        let mut viewer = Self {
            scene,
            gpu,
            sim,
            orbit,
            home: orbit,
            playing: !options.paused,
            speed: 1.0,
            split: None,
            split_at: 0.5,
            flip: false,
            help: false,
            pass_times: false,
            params,
            count,
            metrics: None,
            flip_mean: None,
            status: String::new(),
            stats: FrameStats::default(),
            frames: 0,
            size,
            view: (0, 0, size.0, size.1),
            left,
            right: None,
            flip_buffer: None,
            compose,
            frame,
            egui: egui::Context::default(),
            egui_renderer,
            recorder: None,
            owed: 0.0,
            last_time: None,
            last_frame: None,
            queued_steps: 0,
            next_view: (0, 0, size.0, size.1),
            options,
            ctx,
        };
        viewer.look();
        Ok(viewer)
    }

    /// The egui context the frame loop runs (a window's egui-winit state shares it).
    pub fn egui_context(&self) -> &egui::Context {
        &self.egui
    }

    /// The frame texture (what the window shows and screenshots read).
    pub fn frame_texture(&self) -> &wgpu::Texture {
        &self.frame
    }

    /// The frame size in physical pixels.
    pub fn size(&self) -> (u32, u32) {
        self.size
    }

    pub fn camera(&self) -> Camera {
        self.orbit.camera()
    }

    /// The left picture's renderer (the one `metasurf render` would use).
    pub fn renderer(&self) -> &Renderer {
        &self.left
    }

    /// The frame texture read back, RGBA8 rows (waits for the GPU).
    pub fn read_frame(&self) -> Result<Vec<u8>, ViewerError> {
        read_frame(&self.ctx.device, &self.ctx.queue, &self.frame)
    }

    /// A new frame size (physical pixels): the renderers and the frame texture are made again.
    /// A recording of the old size ends.
    pub fn resize(&mut self, size: (u32, u32)) -> Result<(), ViewerError> {
        let size = (size.0.clamp(1, 8192), size.1.clamp(1, 8192));
        if size == self.size {
            return Ok(());
        }
        if self.recorder.is_some() {
            self.stop_recording("the window's size changed");
        }
        self.size = size;
        self.frame = frame_texture(&self.ctx.device, size);
        // The 3D area follows from the next frame's layout (beside the panels); until then it
        // is what fits of the old one.
        let (x0, y0) = (self.view.0.min(size.0 - 1), self.view.1.min(size.1 - 1));
        let (w, h) = (self.view.2.min(size.0 - x0), self.view.3.min(size.1 - y0));
        if !self.options.panels {
            return self.set_view((0, 0, size.0, size.1));
        }
        self.set_view((x0, y0, w, h))
    }

    /// A new 3D area (physical pixels): the renderers are made again at its size.
    /// Where the adapter cannot hold pictures of the new size, the old renderers stay (drawn
    /// at the old size in the new area's corner) and the status line says why.
    fn set_view(&mut self, view: (u32, u32, u32, u32)) -> Result<(), ViewerError> {
        let (w, h) = (view.2.clamp(1, 8192), view.3.clamp(1, 8192));
        if (w, h) != (self.left.width, self.left.height) {
            match Renderer::new(&self.ctx, self.sim.surface(), w, h) {
                Ok(r) => {
                    self.left = r;
                    self.right = None;
                    self.flip_buffer = None;
                    self.look();
                }
                Err(e) => {
                    self.status = format!(
                        "{w}x{h}: {e}; the pictures stay at {}x{}",
                        self.left.width, self.left.height
                    );
                    self.view = (view.0, view.1, self.left.width, self.left.height);
                    return Ok(());
                }
            }
        }
        self.view = (view.0, view.1, w, h);
        Ok(())
    }

    /// One frame: the UI over `input`, the actions, the steps, the render (module docs).
    pub fn frame(&mut self, input: egui::RawInput) -> Result<FrameOutput, ViewerError> {
        let start = Instant::now();
        let wall_dt = match (input.time, self.last_time, self.last_frame) {
            (Some(t), Some(last), _) => (t - last).max(0.0),
            (None, _, Some(last)) => last.elapsed().as_secs_f64(),
            _ => 0.0,
        };
        self.last_time = input.time;
        self.last_frame = Some(start);
        // A recording plays at RECORD_FPS: each recorded frame is 1/RECORD_FPS of wall time.
        let wall_dt = if self.recorder.is_some() { 1.0 / f64::from(RECORD_FPS) } else { wall_dt };
        let ctx = self.egui.clone();
        let mut actions = Vec::new();
        let full = ctx.run_ui(input, |ui| self.ui(ui, &mut actions));
        let delay = full.viewport_output.values().map(|v| v.repaint_delay).min();
        let mut out = FrameOutput {
            platform: full.platform_output,
            quit: false,
            again: delay.is_some_and(|d| d.is_zero()),
            repaint_after: delay.filter(|d| *d < std::time::Duration::from_secs(3600)),
        };
        if self.next_view != self.view {
            self.set_view(self.next_view)?;
        }
        for a in actions {
            if let Err(e) = self.apply(a, &mut out) {
                self.status = e.to_string();
            }
        }
        let t = Instant::now();
        self.advance(wall_dt)?;
        self.stats.step_ms = 1e3 * t.elapsed().as_secs_f64();
        let t = Instant::now();
        self.draw()?;
        self.stats.render_ms = 1e3 * t.elapsed().as_secs_f64();
        self.paint(&full.shapes, &full.textures_delta, ctx.pixels_per_point())?;
        if self.recorder.is_some() {
            let rgba = self.read_frame()?;
            if let Some(Err(e)) = self.recorder.as_mut().map(|r| r.push(&rgba)) {
                self.status = e.to_string();
                self.recorder = None;
            }
        }
        out.again |= self.playing || self.recorder.is_some() || self.queued_steps > 0;
        self.frames += 1;
        let ms = 1e3 * start.elapsed().as_secs_f64();
        self.stats.frame_ms = ms;
        let fps = if wall_dt > 0.0 { 1.0 / wall_dt } else { 1e3 / ms.max(1e-3) };
        self.stats.fps = if self.stats.fps > 0.0 { 0.9 * self.stats.fps + 0.1 * fps } else { fps };
        Ok(out)
    }

    /// Applies one action (keys, buttons, scripts).
    pub fn apply(&mut self, action: Action, out: &mut FrameOutput) -> Result<(), ViewerError> {
        match action {
            Action::TogglePlay => {
                self.playing = !self.playing;
                if self.playing && self.at_end() {
                    self.sim.seek(0.0)?;
                }
            }
            Action::Step => {
                self.playing = false;
                self.queued_steps += 1;
            }
            Action::Restart => self.restart()?,
            Action::ResetCamera => self.orbit = self.home,
            Action::Faster => self.speed = (self.speed * 2.0).min(16.0),
            Action::Slower => self.speed = (self.speed * 0.5).max(1.0 / 64.0),
            Action::NextMethod => self.options.method = self.options.method.next(),
            Action::NextMethodRight => {
                self.split = Some(self.split.map_or(MethodChoice::Raytrace, MethodChoice::next))
            }
            Action::ToggleSplit => match self.split {
                Some(_) => {
                    self.split = None;
                    self.right = None;
                    self.flip = false;
                }
                None => self.split = Some(MethodChoice::Raytrace),
            },
            Action::ToggleFlip => {
                self.flip = !self.flip;
                if self.flip && self.split.is_none() {
                    self.split = Some(MethodChoice::Raytrace);
                }
            }
            Action::TogglePanels => self.options.panels = !self.options.panels,
            Action::ToggleHelp => self.help = !self.help,
            Action::TogglePassTimes => self.pass_times = !self.pass_times,
            Action::Measure => self.metrics = Some(self.sim.metrics()?),
            Action::Screenshot => {
                let path = next_free(&self.options.out_dir, "png");
                self.screenshot(&path)?;
                self.status = format!("wrote {}", path.display());
            }
            Action::ToggleRecording => match self.recorder.take() {
                Some(r) => {
                    let frames = r.frames;
                    let path = r.finish()?;
                    self.status = format!("wrote {} ({frames} frames)", path.display());
                }
                None => {
                    let path = next_free(&self.options.out_dir, "mp4");
                    self.recorder = Some(Recorder::start(path.clone(), self.size, RECORD_FPS)?);
                    self.status = format!("recording {}", path.display());
                }
            },
            Action::Quit => {
                if self.recorder.is_some() {
                    self.stop_recording("quitting");
                }
                out.quit = true;
            }
            Action::Params(p) => {
                self.sim.set_surface_params(&p)?;
                self.params = p;
            }
            Action::Seek(t) => {
                self.sim.seek(t)?;
            }
            Action::Count(n) => self.count = n.clamp(1, metasurf_core::scene::MAX_PARTICLES),
            Action::SetMethod(m) => self.options.method = m,
            Action::SetMethodRight(m) => self.split = Some(m),
            Action::AdaptiveSize(f) => {
                self.options.adaptive_size = f.clamp(1.0, 4.0);
                self.look();
            }
            Action::Glass(on) => {
                self.options.glass = on;
                self.look();
            }
            Action::FieldNormals(on) => {
                self.options.field_normals = on;
                self.look();
            }
        }
        Ok(())
    }

    /// Writes the frame as drawn last (panels included) to `path`.
    pub fn screenshot(&self, path: &std::path::Path) -> Result<(), ViewerError> {
        save_png(path, self.size, self.read_frame()?)
    }

    fn stop_recording(&mut self, why: &str) {
        if let Some(r) = self.recorder.take() {
            self.status = match r.finish() {
                Ok(p) => format!("{why}: the recording stopped, wrote {}", p.display()),
                Err(e) => e.to_string(),
            };
        }
    }

    /// The scene from its start, with the panel's parameters and particle count.
    fn restart(&mut self) -> Result<(), ViewerError> {
        let mut scene = self.scene.clone();
        scene.surface = self.params.clone();
        if self.count != scene.surface.count {
            scene.surface = scene.surface.with_count(self.count);
        }
        let sim = GpuScene::new(&self.ctx, scene.clone(), self.gpu)?;
        self.params = scene.surface.clone();
        self.count = self.params.count;
        self.scene = scene;
        self.sim = sim;
        // The renderers bind the surface's buffers: make them again.
        self.left = Renderer::new(&self.ctx, self.sim.surface(), self.view.2, self.view.3)?;
        self.right = None;
        self.look();
        self.metrics = None;
        self.owed = 0.0;
        Ok(())
    }

    /// The renderers' look from the options (their splat back ends follow each frame's methods).
    fn look(&mut self) {
        let glass =
            self.options.glass.then(|| self.sim.scene().glass.as_ref().map(Into::into)).flatten();
        let timing = self.options.timing;
        for r in std::iter::once(&mut self.left).chain(self.right.as_mut()) {
            r.glass = glass;
            r.adaptive_size = self.options.adaptive_size;
            r.field_normals = self.options.field_normals;
            r.read_times = timing;
        }
    }

    /// Scene steps left to a frame sequence's last frame (None for other sources).
    fn steps_left(&self) -> Option<u32> {
        let dt = self.sim.scene().dt;
        self.sim.duration().map(|d| ((d - self.sim.time()) / dt).round().max(0.0) as u32)
    }

    fn at_end(&self) -> bool {
        self.steps_left() == Some(0)
    }

    /// The scene steps of this frame (module docs, step 2).
    fn advance(&mut self, wall_dt: f64) -> Result<(), ViewerError> {
        let dt = self.sim.scene().dt;
        let mut steps = std::mem::take(&mut self.queued_steps);
        self.stats.behind = false;
        if self.playing {
            if self.at_end() {
                self.playing = false;
            } else {
                match self.options.steps_per_frame {
                    Some(k) => steps += k,
                    None => {
                        self.owed += wall_dt.min(0.25) * self.speed;
                        let want = (self.owed / dt).floor() as u32;
                        let take = want.min(MAX_STEPS_PER_FRAME);
                        self.stats.behind = want > take;
                        self.owed = if want > take { 0.0 } else { self.owed - take as f64 * dt };
                        steps += take;
                    }
                }
            }
        }
        // A sequence plays to its last frame, not past it.
        if let Some(left) = self.steps_left() {
            steps = steps.min(left);
        }
        for _ in 0..steps {
            self.sim.step()?;
        }
        self.stats.steps = steps;
        self.stats.step_passes = self.sim.surface().last_times.clone();
        Ok(())
    }

    /// The pictures of this frame (module docs, step 3) and their composition.
    fn draw(&mut self) -> Result<(), ViewerError> {
        let cam = self.orbit.camera();
        if self.split.is_some() && self.right.is_none() {
            let (w, h) = (self.view.2, self.view.3);
            self.right = Some(Renderer::new(&self.ctx, self.sim.surface(), w, h)?);
            self.look();
        }
        let flags = RenderFlags::empty();
        let surface = self.sim.prepare_render()?;
        let left = self.options.method;
        if let MethodChoice::Points(b) = left {
            self.left.backend = b;
        }
        match (self.split, self.right.as_mut()) {
            (Some(r), Some(rr)) => {
                if let MethodChoice::Points(b) = r {
                    rr.backend = b;
                }
                if self.flip {
                    let a = self.left.render(surface, &cam, left.method(), flags)?;
                    let b = rr.render(surface, &cam, r.method(), flags)?;
                    let (map, mean) = flip_map_and_mean(&a, &b)?;
                    self.flip_mean = Some(mean);
                    let bytes = 4 * u64::from(self.view.2) * u64::from(self.view.3);
                    if self.flip_buffer.as_ref().is_none_or(|f| f.size() != bytes) {
                        let d = &self.ctx.device;
                        self.flip_buffer = Some(storage(d, "metasurf.view.flip", bytes));
                    }
                    if let Some(f) = &self.flip_buffer {
                        self.ctx.queue.write_buffer(f, 0, &map.rgba);
                    }
                } else {
                    self.left.render_in_place(surface, &cam, left.method(), flags)?;
                    rr.render_in_place(surface, &cam, r.method(), flags)?;
                    self.flip_mean = None;
                }
            }
            _ => {
                self.left.render_in_place(surface, &cam, left.method(), flags)?;
                self.flip_mean = None;
            }
        }
        let mut passes = self.left.last_times.clone();
        if let Some(rr) = &self.right {
            passes.extend(rr.last_times.iter().copied());
        }
        self.stats.render_passes = passes;
        let split = (self.split_at.clamp(0.0, 1.0) * self.view.2 as f32) as u32;
        let view = self.frame.create_view(&Default::default());
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        // The split's right half: the FLIP map, or the right picture.
        let right_buffer = match (self.split, self.flip) {
            (Some(_), true) => self.flip_buffer.as_ref(),
            (Some(_), false) => self.right.as_ref().map(Renderer::image_buffer),
            (None, _) => None,
        };
        let b = right_buffer.map(|b| (b, split));
        self.compose.encode(
            &self.ctx.device,
            &self.ctx.queue,
            &mut enc,
            &view,
            self.view,
            self.left.image_buffer(),
            b,
        );
        self.ctx.queue.submit([enc.finish()]);
        Ok(())
    }

    /// egui's shapes over the frame texture.
    fn paint(
        &mut self,
        shapes: &[egui::epaint::ClippedShape],
        textures: &egui::TexturesDelta,
        ppp: f32,
    ) -> Result<(), ViewerError> {
        let (device, queue) = (&self.ctx.device, &self.ctx.queue);
        for (id, deltas) in &textures.set {
            for delta in deltas {
                self.egui_renderer.update_texture(device, queue, *id, delta);
            }
        }
        let jobs = self.egui.tessellate(shapes.to_vec(), ppp);
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: [self.size.0, self.size.1],
            pixels_per_point: ppp,
        };
        let mut enc = device.create_command_encoder(&Default::default());
        let extra = self.egui_renderer.update_buffers(device, queue, &mut enc, &jobs, &screen);
        let view = self.frame.create_view(&Default::default());
        {
            let pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("metasurf.view.egui"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations { load: wgpu::LoadOp::Load, store: wgpu::StoreOp::Store },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            let mut pass = pass.forget_lifetime();
            self.egui_renderer.render(&mut pass, &jobs, &screen);
        }
        queue.submit(extra.into_iter().chain([enc.finish()]));
        for id in &textures.free {
            self.egui_renderer.free_texture(id);
        }
        Ok(())
    }

    /// The panels, the overlay, the help, and the 3D view's pointer (module docs, step 1).
    fn ui(&mut self, ui: &mut egui::Ui, actions: &mut Vec<Action>) {
        let ctx = ui.ctx().clone();
        if !ctx.egui_wants_keyboard_input() {
            // Presses only (no auto-repeat: holding O must not start and stop ffmpeg), and
            // none with Ctrl, Alt or Command (egui's own zoom keys); Shift makes + and ?.
            ctx.input(|i| {
                for e in &i.events {
                    if let egui::Event::Key {
                        key, pressed: true, repeat: false, modifiers, ..
                    } = e
                    {
                        if !(modifiers.ctrl
                            || modifiers.alt
                            || modifiers.command
                            || modifiers.mac_cmd)
                        {
                            actions.extend(action_for(*key));
                        }
                    }
                }
            });
        }
        if self.options.panels {
            // At most 40 % of a small window at first, so it keeps a 3D view (a drag widens it).
            let half = 0.5 * ui.max_rect().width();
            let panel = egui::Panel::right("metasurf.panel").resizable(true);
            panel.default_size(260.0f32.min(0.8 * half)).show(ui, |ui| {
                egui::ScrollArea::both().show(ui, |ui| self.panel(ui, actions));
            });
            self.overlay(&ctx);
        }
        if self.help {
            let mut open = true;
            egui::Window::new("Keys").open(&mut open).collapsible(false).show(&ctx, |ui| {
                egui::Grid::new("keys").striped(true).show(ui, |ui| {
                    for (_, name, what) in KEYS {
                        ui.monospace(*name);
                        ui.label(*what);
                        ui.end_row();
                    }
                    for (name, what) in MOUSE {
                        ui.monospace(*name);
                        ui.label(*what);
                        ui.end_row();
                    }
                });
            });
            self.help = open;
        }
        egui::CentralPanel::no_frame().show(ui, |ui| {
            let rect = ui.max_rect();
            let ppp = ui.ctx().pixels_per_point();
            let px = |v: f32| (v * ppp).round().max(0.0) as u32;
            let (x0, y0) =
                (px(rect.min.x).min(self.size.0 - 1), px(rect.min.y).min(self.size.1 - 1));
            let w = px(rect.width()).clamp(1, self.size.0 - x0);
            let h = px(rect.height()).clamp(1, self.size.1 - y0);
            self.next_view = (x0, y0, w, h);
            let response = ui.allocate_rect(rect, egui::Sense::click_and_drag());
            let ppp = f64::from(ui.ctx().pixels_per_point());
            let d = response.drag_delta();
            let (dx, dy) = (f64::from(d.x) * ppp, f64::from(d.y) * ppp);
            if response.dragged_by(egui::PointerButton::Primary) {
                self.orbit.rotate(dx, dy);
            } else if response.dragged_by(egui::PointerButton::Secondary)
                || response.dragged_by(egui::PointerButton::Middle)
            {
                self.orbit.pan(dx, dy, f64::from(self.view.3));
            }
            if response.hovered() {
                let scroll = ui.input(|i| i.smooth_scroll_delta.y);
                if scroll != 0.0 {
                    self.orbit.zoom(f64::from(scroll) / 50.0);
                }
            }
        });
    }

    fn overlay(&self, ctx: &egui::Context) {
        let s = &self.stats;
        egui::Area::new(egui::Id::unique("metasurf.overlay"))
            .anchor(egui::Align2::LEFT_TOP, egui::vec2(8.0, 8.0))
            .interactable(false)
            .show(ctx, |ui| {
                egui::Frame::popup(ui.style()).show(ui, |ui| {
                    ui.label(format!(
                        "{:.0} fps · frame {:.1} ms (steps {:.1}, render {:.1})",
                        s.fps, s.frame_ms, s.step_ms, s.render_ms
                    ));
                    ui.label(format!(
                        "t = {:.3} s · {} step(s) this frame · ×{}{}",
                        self.sim.time(),
                        s.steps,
                        self.speed,
                        if s.behind { " (the GPU is slower than this)" } else { "" }
                    ));
                    if let Some(f) = self.flip_mean {
                        ui.label(format!("FLIP (right against left): {f:.4}"));
                    }
                    for (title, passes) in
                        [("render", &s.render_passes), ("surface step", &s.step_passes)]
                    {
                        if !passes.is_empty() {
                            let total: f64 = passes.iter().map(|p| p.1).sum();
                            ui.label(format!("GPU {title}: {total:.3} ms"));
                            if self.pass_times {
                                for (name, ms) in passes.iter() {
                                    ui.small(format!("  {name} {ms:.3}"));
                                }
                            }
                        }
                    }
                    if self.recorder.is_some() {
                        ui.colored_label(egui::Color32::RED, "REC: recording");
                    }
                });
            });
    }

    fn panel(&mut self, ui: &mut egui::Ui, actions: &mut Vec<Action>) {
        ui.heading(&self.scene.name);
        ui.label(self.ctx.describe());
        ui.horizontal(|ui| {
            if ui.button(if self.playing { "Pause" } else { "Play" }).clicked() {
                actions.push(Action::TogglePlay);
            }
            if ui.button("Step").clicked() {
                actions.push(Action::Step);
            }
            if ui.button("Restart").clicked() {
                actions.push(Action::Restart);
            }
        });
        let mut speed = self.speed;
        if ui
            .add(egui::Slider::new(&mut speed, 1.0 / 64.0..=16.0).logarithmic(true).text("speed"))
            .changed()
        {
            self.speed = speed;
        }
        if let Some(d) = self.sim.duration() {
            let mut t = self.sim.time();
            let r = ui.add(egui::Slider::new(&mut t, 0.0..=d).text("time (s)"));
            if r.drag_stopped() || (r.changed() && !r.dragged()) {
                actions.push(Action::Seek(t));
            }
        }
        ui.separator();
        ui.label("Method");
        method_combo(ui, "left", self.options.method, |m| actions.push(Action::SetMethod(m)));
        let mut split = self.split.is_some();
        if ui.checkbox(&mut split, "split view").changed() {
            actions.push(Action::ToggleSplit);
        }
        if let Some(r) = self.split {
            method_combo(ui, "right", r, |m| actions.push(Action::SetMethodRight(m)));
            ui.add(egui::Slider::new(&mut self.split_at, 0.05..=0.95).text("split"));
            let mut flip = self.flip;
            if ui.checkbox(&mut flip, "FLIP error map on the right").changed() {
                actions.push(Action::ToggleFlip);
            }
        }
        ui.separator();
        ui.label("The chapter's parameters");
        let mut p = self.params.clone();
        ui.add(egui::Slider::new(&mut p.feedback, 0.0..=100.0).text("φ feedback (1/s)"));
        ui.add(egui::Slider::new(&mut p.repulsion, 0.0..=400.0).text("repulsion k_rep (1/s²)"));
        ui.add(egui::Slider::new(&mut p.damping, 0.0..=50.0).text("D_rep damping (1/s)"));
        ui.checkbox(&mut p.dispersion, "dispersion (§7.4)");
        ui.add(
            egui::Slider::new(&mut p.threshold_scale, 0.25..=4.0).text("dispersion threshold × T"),
        );
        ui.add(egui::Slider::new(&mut p.splat_factor, 0.5..=2.0).text("splat radius × d"));
        ui.checkbox(&mut p.tracking_substeps, "tracking substeps (fast atoms)").on_hover_text(
            "a step's surface substeps after its first: the constraint and the integration alone",
        );
        if p != self.params {
            actions.push(Action::Params(p));
        }
        let mut count = self.count;
        ui.horizontal(|ui| {
            ui.label("particles");
            if ui
                .add(
                    egui::DragValue::new(&mut count)
                        .range(64..=metasurf_core::scene::MAX_PARTICLES)
                        .speed(64.0),
                )
                .changed()
            {
                actions.push(Action::Count(count));
            }
            if ui.button("apply (restarts)").clicked() {
                actions.push(Action::Restart);
            }
        });
        ui.small(format!(
            "spacing d = {:.4} (follows the count), mode {:?}",
            self.params.spacing, self.params.count_mode
        ));
        ui.separator();
        ui.label("Look");
        let mut a = self.options.adaptive_size;
        if ui.add(egui::Slider::new(&mut a, 1.0..=4.0).text("adaptive splat size")).changed() {
            actions.push(Action::AdaptiveSize(a));
        }
        let mut g = self.options.glass;
        if ui.checkbox(&mut g, "glass").changed() {
            actions.push(Action::Glass(g));
        }
        let mut f = self.options.field_normals;
        if ui.checkbox(&mut f, "field normals (tiled points)").changed() {
            actions.push(Action::FieldNormals(f));
        }
        ui.separator();
        if ui.button("Measure quality (Q)").clicked() {
            actions.push(Action::Measure);
        }
        if let Some(m) = &self.metrics {
            metrics_grid(ui, m);
        }
        ui.separator();
        ui.horizontal(|ui| {
            if ui.button("Screenshot (P)").clicked() {
                actions.push(Action::Screenshot);
            }
            let rec = if self.recorder.is_some() { "Stop recording (O)" } else { "Record (O)" };
            if ui.button(rec).clicked() {
                actions.push(Action::ToggleRecording);
            }
        });
        ui.horizontal(|ui| {
            if ui.button("Keys (?)").clicked() {
                actions.push(Action::ToggleHelp);
            }
            let mut t = self.pass_times;
            if ui.checkbox(&mut t, "each pass's GPU time (T)").changed() {
                actions.push(Action::TogglePassTimes);
            }
        });
        if !self.status.is_empty() {
            ui.separator();
            ui.label(&self.status);
        }
    }
}

fn method_combo(
    ui: &mut egui::Ui,
    id: &str,
    current: MethodChoice,
    mut pick: impl FnMut(MethodChoice),
) {
    egui::ComboBox::from_id_salt(id).selected_text(current.label()).show_ui(ui, |ui| {
        for m in MethodChoice::CYCLE {
            if ui.selectable_label(m == current, m.label()).clicked() && m != current {
                pick(m);
            }
        }
    });
}

fn metrics_grid(ui: &mut egui::Ui, m: &Metrics) {
    let rows = serde_json::to_value(m).ok();
    egui::Grid::new("metrics").striped(true).show(ui, |ui| {
        if let Some(serde_json::Value::Object(map)) = rows {
            for (k, v) in map {
                ui.label(k);
                ui.label(match v {
                    serde_json::Value::Number(n) => {
                        n.as_f64().map_or(n.to_string(), |x| format!("{x:.5}"))
                    }
                    other => other.to_string(),
                });
                ui.end_row();
            }
        }
    });
}
