//! `metasurf view`: the interactive viewer, the chapter's demo. A winit window with egui panels
//! over the same renderer as `metasurf render`: orbit, pan and zoom; play, pause, step,
//! restart and a timeline for files; the method (points by each splat back end, marching cubes,
//! the ray tracer) and a split view of two with the FLIP map between them; the chapter's
//! parameters applied live; fps and per-pass GPU times; screenshots and MP4 recording.
//!
//! How it works: [`viewer::Viewer`] is the frame loop without a window: it takes egui's input
//! for a frame and draws the frame into a texture ([`display`]). [`window`] feeds it winit's
//! events and presents the texture; the tests feed it scripted input into the texture alone.
//! [`orbit`] is the camera, [`controls`] the actions and keys, [`record`] screenshots and
//! recordings.

pub mod controls;
pub mod display;
pub mod orbit;
pub mod record;
pub mod viewer;
pub mod window;

pub use controls::{Action, MethodChoice};
pub use viewer::{FrameOutput, Viewer, ViewerOptions};
pub use window::{run, run_headless, HeadlessReport, WindowOptions};

use std::path::PathBuf;

/// What can stop the viewer.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ViewerError {
    #[error(transparent)]
    Gpu(#[from] metasurf_gpu::GpuError),
    #[error("{path}: {1}", path = .0.display())]
    File(PathBuf, String),
    #[error("metasurf view needs a display, and {0}. On a machine without one use `metasurf render`, or run the viewer under a virtual display: xvfb-run -a metasurf view …")]
    NoDisplay(String),
    #[error("the window: {0}")]
    Window(String),
}
