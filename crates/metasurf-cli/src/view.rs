//! `metasurf view`: the interactive viewer (metasurf-viewer) on a scene or particle files.
//!
//! How it works: the scene is loaded as for `render` ([`SourceArgs`]), the look and the first
//! method come from the same flags, and the window runs until it is closed, or for `--frames`
//! frames (then `--screenshot` writes the last one: how CI checks the window against `render`).

use crate::args::{parse_size, LookArgs, MethodArgs, SourceArgs};
use anyhow::{bail, Result};
use clap::Args;
use metasurf_gpu::render::Method;
use metasurf_viewer::controls::{KEYS, MOUSE};
use metasurf_viewer::{MethodChoice, ViewerOptions, WindowOptions};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ViewArgs {
    #[command(flatten)]
    source: SourceArgs,
    #[command(flatten)]
    look: LookArgs,
    /// The first method (M and B switch live).
    #[command(flatten)]
    method: MethodArgs,
    /// The window's inner size WxH in physical pixels.
    #[arg(long, default_value = "1280x720", value_parser = parse_size)]
    size: (u32, u32),
    /// Simulated seconds stepped before the window opens.
    #[arg(long, default_value_t = 0.0)]
    warmup: f64,
    /// Start paused (Space plays).
    #[arg(long)]
    paused: bool,
    /// Scene steps per frame while playing, whatever the wall time (default: play in real
    /// time, at most 8 steps a frame).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1000))]
    steps_per_frame: Option<u32>,
    /// Override the number of surface particles.
    #[arg(long)]
    particles: Option<usize>,
    /// Start with the panels hidden (H shows them).
    #[arg(long)]
    no_panels: bool,
    /// Camera position x,y,z (default: the scene's camera).
    #[arg(long, value_parser = crate::args::parse_point, allow_hyphen_values = true)]
    eye: Option<[f64; 3]>,
    /// Point the camera looks at x,y,z.
    #[arg(long, value_parser = crate::args::parse_point, allow_hyphen_values = true)]
    target: Option<[f64; 3]>,
    /// Close after this many frames.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    frames: Option<u64>,
    /// Write the last frame to this PNG when the viewer closes (with --frames, Esc or the window's close).
    #[arg(long)]
    screenshot: Option<PathBuf>,
    /// Folder for screenshots (P) and recordings (O).
    #[arg(long, default_value = ".")]
    out_dir: PathBuf,
    /// No window: run the frame loop into its texture for --frames frames (default 100) as
    /// fast as it goes and print the wall time per frame (for a machine without a display).
    #[arg(long)]
    headless: bool,
    /// Print the keys and exit.
    #[arg(long)]
    keys: bool,
}

pub fn run(args: ViewArgs) -> Result<()> {
    if args.keys {
        for (_, name, what) in KEYS {
            println!("{name:<22} {what}");
        }
        for (name, what) in MOUSE {
            println!("{name:<22} {what}");
        }
        return Ok(());
    }
    if !(args.warmup >= 0.0 && args.warmup.is_finite()) {
        bail!("--warmup must be a non-negative number of seconds, got {}", args.warmup);
    }
    if let (Some(e), Some(t)) = (args.eye, args.target) {
        if e == t {
            bail!("--eye and --target coincide at {e:?}: the camera looks nowhere");
        }
    }
    if let Some(p) = &args.screenshot {
        crate::output::check_writable(p)?;
    }
    if !args.out_dir.is_dir() {
        bail!("--out-dir {}: not a folder", args.out_dir.display());
    }
    let scene = args.source.load(args.particles)?;
    crate::args::steps_for(args.warmup, scene.dt, "--warmup")?;
    let method = match args.method.method() {
        Method::Raytrace => MethodChoice::Raytrace,
        Method::Mc(res) => MethodChoice::Mc(res),
        Method::Points => MethodChoice::Points(args.look.splats),
    };
    let viewer = ViewerOptions {
        size: args.size,
        warmup: args.warmup,
        paused: args.paused,
        steps_per_frame: args.steps_per_frame,
        panels: !args.no_panels,
        method,
        adaptive_size: args.look.adaptive_size,
        glass: !args.look.no_glass,
        field_normals: !args.look.splat_normals,
        timing: true,
        out_dir: args.out_dir,
        // In the files' units (`Units`), as `render` reads them.
        eye: args.eye.map(|e| scene.units().point(glam::DVec3::from_array(e))),
        target: args.target.map(|t| scene.units().point(glam::DVec3::from_array(t))),
    };
    let options = WindowOptions { viewer, frames: args.frames, screenshot: args.screenshot };
    let gpu = metasurf_gpu::GpuOptions { timing: true, ..Default::default() };
    if args.headless {
        let r = metasurf_viewer::run_headless(scene, gpu, options)?;
        println!(
            "view --headless: {} frames at {}x{} on {}: {:.2} ms per frame median (steps {:.2}, render and composition {:.2}), p95 {:.2}",
            r.frames, r.size.0, r.size.1, r.adapter, r.median_ms, r.step_ms, r.render_ms, r.p95_ms
        );
        return Ok(());
    }
    metasurf_viewer::run(scene, gpu, options)?;
    Ok(())
}
