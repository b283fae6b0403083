//! The viewer's window: winit's event loop, egui-winit's input, a wgpu surface.
//!
//! How it works: when the event loop starts, the window opens at the asked size (physical
//! pixels), the wgpu instance is made with the window system's display and the device on an
//! adapter that can present to the window ([`GpuContext::for_surface`]), and the scene is built
//! ([`Viewer::new`]). Every redraw takes egui's input from egui-winit, runs one
//! [`Viewer::frame`], and copies the frame texture onto the window's next texture
//! ([`Present`]). While the scene plays (or records, or egui animates) the loop asks for the
//! next redraw at once, so the viewer runs as fast as the GPU and the display's refresh allow;
//! paused, it waits for input, and an event that egui says needs a repaint asks for one. A resize remakes the surface's configuration and the
//! viewer's renderers at the new physical size; the scale factor (HiDPI) goes to egui, so the
//! panels keep their size in points while the pictures use every pixel.

use crate::display::Present;
use crate::viewer::{Viewer, ViewerOptions};
use crate::ViewerError;
use metasurf_core::scene::Scene;
use metasurf_gpu::bench::stats::median_p95;
use metasurf_gpu::device::context::instance_for_display;
use metasurf_gpu::{GpuContext, GpuOptions};
use std::path::PathBuf;
use std::sync::Arc;
use winit::application::ApplicationHandler;
use winit::event::WindowEvent;
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::window::{Window, WindowId};

/// How the window runs.
#[derive(Debug, Clone, Default)]
pub struct WindowOptions {
    pub viewer: ViewerOptions,
    /// Close after this many frames (scripted runs, CI).
    pub frames: Option<u64>,
    /// Write the last frame to this PNG before closing (with `frames`, or on quit).
    pub screenshot: Option<PathBuf>,
}

/// Opens the window on `scene` and runs until it is closed. Without a display, says so.
pub fn run(scene: Scene, gpu: GpuOptions, options: WindowOptions) -> Result<(), ViewerError> {
    check_display()?;
    let event_loop = EventLoop::new().map_err(|e| {
        ViewerError::NoDisplay(format!("the window system could not be reached ({e})"))
    })?;
    event_loop.set_control_flow(ControlFlow::Wait);
    let mut app = App { scene: Some(scene), gpu, options, running: None, error: None };
    event_loop.run_app(&mut app).map_err(|e| ViewerError::Window(e.to_string()))?;
    if let Some(run) = app.running.as_ref().filter(|r| !r.times.is_empty()) {
        let (median, p95) = median_p95(run.times.clone());
        let (w, h) = run.viewer.size();
        eprintln!(
            "view: {} frames at {w}x{h} on {}: {median:.2} ms per frame median, p95 {p95:.2} (the window's whole frame: UI, steps, render, present)",
            run.times.len(),
            run.viewer.ctx.describe(),
        );
    }
    match app.error {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// Wall times of a headless run ([`run_headless`]), ms per frame.
#[derive(Debug, Clone)]
pub struct HeadlessReport {
    pub adapter: String,
    pub size: (u32, u32),
    pub frames: u64,
    pub median_ms: f64,
    pub p95_ms: f64,
    /// Medians of the frames' scene steps, and of their render with composition.
    pub step_ms: f64,
    pub render_ms: f64,
}

/// The viewer's frame loop without a window, for `options.frames` frames (default 100) into
/// its frame texture, as fast as it goes: what a frame costs where no display can be had (a
/// GPU server). `options.screenshot` gets the last frame.
pub fn run_headless(
    scene: Scene,
    gpu: GpuOptions,
    options: WindowOptions,
) -> Result<HeadlessReport, ViewerError> {
    let ctx = GpuContext::new()?;
    let adapter = ctx.describe();
    let size = options.viewer.size;
    let mut viewer = Viewer::new(ctx, scene, gpu, options.viewer)?;
    let frames = options.frames.unwrap_or(100).max(1);
    let start = std::time::Instant::now();
    let mut times = Vec::with_capacity(frames.min(1 << 20) as usize);
    for _ in 0..frames {
        let input = egui::RawInput {
            screen_rect: Some(egui::Rect::from_min_size(
                egui::Pos2::ZERO,
                egui::vec2(size.0 as f32, size.1 as f32),
            )),
            time: Some(start.elapsed().as_secs_f64()),
            ..Default::default()
        };
        let t = std::time::Instant::now();
        viewer.frame(input)?;
        // The frame is done when the GPU is: wait, as presenting would.
        viewer
            .ctx
            .device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| ViewerError::Window(e.to_string()))?;
        let ms = 1e3 * t.elapsed().as_secs_f64();
        times.push([ms, viewer.stats.step_ms, viewer.stats.render_ms]);
    }
    if let Some(path) = &options.screenshot {
        viewer.screenshot(path)?;
    }
    let column = |k: usize| median_p95(times.iter().map(|t| t[k]).collect());
    let (median_ms, p95_ms) = column(0);
    Ok(HeadlessReport {
        adapter,
        size,
        frames,
        median_ms,
        p95_ms,
        step_ms: column(1).0,
        render_ms: column(2).0,
    })
}

/// On Linux and the BSDs a window needs X11's `DISPLAY` or Wayland's `WAYLAND_DISPLAY`.
fn check_display() -> Result<(), ViewerError> {
    if cfg!(all(unix, not(target_os = "macos"))) {
        let set = |v: &str| std::env::var_os(v).is_some_and(|s| !s.is_empty());
        if !set("DISPLAY") && !set("WAYLAND_DISPLAY") {
            return Err(ViewerError::NoDisplay(
                "neither DISPLAY nor WAYLAND_DISPLAY is set".into(),
            ));
        }
    }
    Ok(())
}

struct App {
    scene: Option<Scene>,
    gpu: GpuOptions,
    options: WindowOptions,
    running: Option<Running>,
    error: Option<ViewerError>,
}

struct Running {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    present: Present,
    viewer: Viewer,
    egui: egui_winit::State,
    /// Wall ms of each redraw.
    times: Vec<f64>,
    /// egui's next timed repaint, when nothing else asks for one.
    repaint_after: Option<std::time::Duration>,
}

impl App {
    fn start(&mut self, event_loop: &ActiveEventLoop) -> Result<(), ViewerError> {
        let Some(scene) = self.scene.take() else { return Ok(()) };
        let (w, h) = self.options.viewer.size;
        let attrs = Window::default_attributes()
            .with_title(format!("metasurf view: {}", scene.name))
            .with_inner_size(winit::dpi::PhysicalSize::new(w, h));
        let window = Arc::new(
            event_loop.create_window(attrs).map_err(|e| ViewerError::Window(e.to_string()))?,
        );
        let instance = instance_for_display(Box::new(event_loop.owned_display_handle()));
        let surface = instance
            .create_surface(window.clone())
            .map_err(|e| ViewerError::Window(format!("a GPU surface for the window: {e}")))?;
        let ctx = GpuContext::for_surface(instance, Some(&surface))?;
        let caps = surface.get_capabilities(&ctx.adapter);
        // The frame texture holds sRGB-encoded bytes: a plain format shows them as they are.
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| {
                matches!(f, wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Rgba8Unorm)
            })
            .or_else(|| caps.formats.first().copied())
            .ok_or_else(|| {
                ViewerError::Window(format!("{} cannot present to this window", ctx.describe()))
            })?;
        let size = window.inner_size();
        let config = wgpu::SurfaceConfiguration {
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            format,
            color_space: wgpu::SurfaceColorSpace::Auto,
            width: size.width.max(1),
            height: size.height.max(1),
            present_mode: wgpu::PresentMode::AutoVsync,
            desired_maximum_frame_latency: 2,
            alpha_mode: caps.alpha_modes.first().copied().unwrap_or(wgpu::CompositeAlphaMode::Auto),
            view_formats: vec![],
        };
        surface.configure(&ctx.device, &config);
        let present = Present::new(&ctx.device, format);
        let max_side = ctx.device.limits().max_texture_dimension_2d as usize;
        let mut options = self.options.viewer.clone();
        options.size = (config.width, config.height);
        let viewer = Viewer::new(ctx, scene, self.gpu, options)?;
        let egui = egui_winit::State::new(
            viewer.egui_context().clone(),
            egui::ViewportId::ROOT,
            &window,
            Some(window.scale_factor() as f32),
            None,
            Some(max_side),
        );
        window.request_redraw();
        let times = Vec::new();
        let repaint_after = None;
        self.running =
            Some(Running { window, surface, config, present, viewer, egui, times, repaint_after });
        Ok(())
    }

    fn fail(&mut self, event_loop: &ActiveEventLoop, e: ViewerError) {
        self.error = Some(e);
        event_loop.exit();
    }
}

impl Running {
    /// One frame, presented. Returns whether to close, and whether to draw again at once.
    fn redraw(
        &mut self,
        last: bool,
        screenshot: Option<&PathBuf>,
    ) -> Result<(bool, bool), ViewerError> {
        let start = std::time::Instant::now();
        let input = self.egui.take_egui_input(&self.window);
        let out = self.viewer.frame(input)?;
        self.egui.handle_platform_output(&self.window, out.platform);
        let mut again = out.again;
        let texture = match self.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t)
            | wgpu::CurrentSurfaceTexture::Suboptimal(t) => Some(t),
            // Not shown: configure again (outdated, lost) and try the next frame at once.
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                self.surface.configure(&self.viewer.ctx.device, &self.config);
                again = true;
                None
            }
            wgpu::CurrentSurfaceTexture::Timeout => {
                again = true;
                None
            }
            // Occluded (minimised, hidden) and the rest: wait for the window system's events.
            _ => None,
        };
        if let Some(texture) = texture {
            let device = &self.viewer.ctx.device;
            let mut enc = device.create_command_encoder(&Default::default());
            let frame = self.viewer.frame_texture().create_view(&Default::default());
            let target = texture.texture.create_view(&Default::default());
            self.present.encode(device, &mut enc, &frame, &target);
            self.viewer.ctx.queue.submit([enc.finish()]);
            self.window.pre_present_notify();
            self.viewer.ctx.queue.present(texture);
        }
        self.times.push(1e3 * start.elapsed().as_secs_f64());
        let close = out.quit || last;
        if close {
            if let Some(path) = screenshot {
                self.viewer.screenshot(path)?;
            }
        }
        self.repaint_after = out.repaint_after;
        Ok((close, again))
    }

    fn resize(&mut self, size: winit::dpi::PhysicalSize<u32>) -> Result<(), ViewerError> {
        if size.width == 0 || size.height == 0 {
            return Ok(()); // minimised
        }
        self.config.width = size.width;
        self.config.height = size.height;
        self.surface.configure(&self.viewer.ctx.device, &self.config);
        self.viewer.resize((size.width, size.height))
    }
}

impl ApplicationHandler for App {
    fn new_events(&mut self, _event_loop: &ActiveEventLoop, cause: winit::event::StartCause) {
        // egui's timed repaint (WaitUntil) came due.
        if let (winit::event::StartCause::ResumeTimeReached { .. }, Some(run)) =
            (cause, &self.running)
        {
            run.window.request_redraw();
        }
    }

    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if let Err(e) = self.start(event_loop) {
            self.fail(event_loop, e);
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let Some(run) = self.running.as_mut() else { return };
        let response = run.egui.on_window_event(&run.window, &event);
        // egui asks to repaint after every redraw too: only input may ask here.
        if response.repaint && !matches!(event, WindowEvent::RedrawRequested) {
            run.window.request_redraw();
        }
        let result = match event {
            // As Esc: the recording is finished and --screenshot written.
            WindowEvent::CloseRequested => {
                let mut out = crate::FrameOutput::default();
                let quit = run.viewer.apply(crate::Action::Quit, &mut out);
                let shot = self.options.screenshot.as_ref().map(|p| run.viewer.screenshot(p));
                event_loop.exit();
                quit.and(shot.unwrap_or(Ok(())))
            }
            WindowEvent::Resized(size) => run.resize(size),
            WindowEvent::RedrawRequested => {
                let counted = self.options.frames.is_some();
                let last = self.options.frames.is_some_and(|n| run.viewer.frames + 1 >= n);
                match run.redraw(last, self.options.screenshot.as_ref()) {
                    Ok((true, _)) => {
                        event_loop.exit();
                        Ok(())
                    }
                    Ok((false, again)) => {
                        // A counted run (--frames) draws on whether or not anything moves.
                        if again || counted {
                            run.window.request_redraw();
                            event_loop.set_control_flow(ControlFlow::Wait);
                        } else if let Some(d) = run.repaint_after {
                            let at = std::time::Instant::now() + d;
                            event_loop.set_control_flow(ControlFlow::WaitUntil(at));
                        } else {
                            event_loop.set_control_flow(ControlFlow::Wait);
                        }
                        Ok(())
                    }
                    Err(e) => Err(e),
                }
            }
            _ => Ok(()),
        };
        if let Err(e) = result {
            self.fail(event_loop, e);
        }
    }
}
