//! `metasurf render`: one PNG, a numbered PNG sequence or an MP4 of a scene, drawn by the
//! chapter's splats (points), marching cubes of the field, or the ray-traced exact field.
//!
//! How it works: the scene is stepped on the GPU (all of it, fluid included, for `[sph]` scenes
//! with `solver = "pbf"`: `args::GpuScene`); after `--warmup` simulated seconds, and then
//! every `--frame-interval`, the renderer draws the current particles (or atom grid) from the
//! scene's camera, or `--eye`/`--target`, and the image is saved as `-o`, whose `%04d` takes the
//! frame number. For `.mp4` the frames go to a temporary folder and through ffmpeg.
//!
//! The frame loop is pipelined: a frame's picture comes back asynchronously
//! ([`metasurf_gpu::render::Renderer::render_pending`]) and is collected after the next frame's
//! steps are queued, then encoded to PNG on worker threads ([`output::PngWriter`]), so the CPU's
//! work (the atoms of a file sequence, PNG encoding) overlaps the GPU's. The run ends with its
//! wall time per frame and where it went.

use crate::args::{parse_size, LookArgs, MethodArgs, SourceArgs};
use crate::output;
use anyhow::{bail, Context, Result};
use clap::Args;
use metasurf_gpu::GpuOptions;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct RenderArgs {
    #[command(flatten)]
    source: SourceArgs,
    #[command(flatten)]
    look: LookArgs,
    #[command(flatten)]
    method: MethodArgs,
    /// Image size WxH.
    #[arg(long, default_value = "512x512", value_parser = parse_size)]
    size: (u32, u32),
    /// Simulated seconds before the first frame (the particles start on spheres around the atoms
    /// and need about a second to spread over the surface).
    #[arg(long, default_value_t = 1.5)]
    warmup: f64,
    /// Frames to render, one per 1/fps-of-output seconds of simulation (--frame-interval).
    #[arg(long, default_value_t = 1)]
    frames: u32,
    /// Simulated seconds between frames.
    #[arg(long, default_value_t = 1.0 / 30.0)]
    frame_interval: f64,
    /// Camera position (x,y,z; `--eye 1,2,3` or `--eye=1,2,3`); default: framing the atoms from
    /// above and in front.
    #[arg(long, value_parser = crate::args::parse_point, allow_hyphen_values = true)]
    eye: Option<[f64; 3]>,
    /// Point the camera looks at (x,y,z); default: the atoms' centre.
    #[arg(long, value_parser = crate::args::parse_point, allow_hyphen_values = true)]
    target: Option<[f64; 3]>,
    /// Override the number of surface particles.
    #[arg(long)]
    particles: Option<usize>,
    /// Output PNG; for several frames a pattern with %04d (e.g. out_%04d.png).
    #[arg(short, long, default_value = "metasurf.png")]
    output: PathBuf,
    /// Threads that encode and write the PNGs while the GPU renders on (default: the cores but
    /// one, at most 8); 0 writes each frame before the next step.
    #[arg(long, value_parser = clap::value_parser!(u32).range(0..=64))]
    png_workers: Option<u32>,
    /// Read the render passes' GPU times back after every frame and print them at the end (a
    /// wait for the GPU per frame; the adapter needs timestamp queries).
    #[arg(long)]
    timing: bool,
}

pub fn run(args: RenderArgs, quiet: bool) -> Result<()> {
    let out_ext = args.output.extension().and_then(|e| e.to_str()).unwrap_or("").to_lowercase();
    let mp4 = out_ext == "mp4";
    if !mp4 && out_ext != "png" {
        bail!("{}: write .png (one frame, or a %04d pattern) or .mp4", args.output.display());
    }
    // MP4: frames go to a temporary folder as PNGs, then through ffmpeg.
    let ffmpeg_ok = || {
        std::process::Command::new("ffmpeg")
            .arg("-version")
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false)
    };
    if mp4 && !ffmpeg_ok() {
        bail!(
            "{}: writing MP4 needs ffmpeg on the PATH (apt-get install ffmpeg); or write PNG frames with -o out_%04d.png",
            args.output.display()
        );
    }
    let tmp = std::env::temp_dir().join(format!("metasurf-frames-{}", std::process::id()));
    let frames_pattern = if mp4 {
        std::fs::create_dir_all(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        tmp.join("frame_%04d.png")
    } else {
        args.output.clone()
    };
    if !(args.warmup >= 0.0) || !(args.frame_interval > 0.0) {
        bail!("--warmup must be ≥ 0 and --frame-interval > 0");
    }
    if let (Some(e), Some(t)) = (args.eye, args.target) {
        if e == t {
            bail!("--eye and --target coincide at {e:?}: the camera looks nowhere");
        }
    }
    if !(1..=1_000_000).contains(&args.frames) {
        bail!("--frames must be within 1..1000000, got {}", args.frames);
    }
    output::check_writable(&args.output)?;
    frame_path(&frames_pattern, 0, args.frames)?;
    let scene = args.source.load(args.particles)?;
    let method = args.method.method();
    let dt = scene.dt;
    let (ctx, mut sim) = crate::args::gpu_scene(scene, GpuOptions::default())?;
    let (w, h) = args.size;
    let mut renderer = metasurf_gpu::render::Renderer::new(&ctx, sim.surface(), w, h)?;
    args.look.apply(&mut renderer, sim.scene());
    renderer.read_times = args.timing;
    let warm = crate::args::steps_for(args.warmup, dt, "--warmup")?;
    let every = ((args.frame_interval / dt).round() as u64).max(1);
    let total = warm + every * args.frames.saturating_sub(1) as u64;
    let bar = output::step_progress(total, quiet);
    let mut written = 0u32;
    // PNGs are encoded on worker threads while the GPU goes on.
    let writer = output::PngWriter::new(
        args.png_workers.map_or_else(output::PngWriter::default_workers, |n| n as usize),
    );
    // Wall time from the first frame on (not the warm-up): steps, renders and PNGs.
    let mut first: Option<std::time::Instant> = None;
    // Where that wall time goes, from the first frame on: [steps, render and read-back, PNG
    // hand-off (the wait for a free worker)], seconds.
    let mut spent = [0.0f64; 3];
    // Of the steps' time, CPU hole filling's (file sequences), from the first frame on.
    let mut fill_before = 0.0;
    // And of the advance of the atom source (a file sequence's interpolation), and the waits
    // for the GPU (seconds, count) over the whole loop.
    let (mut source_before, mut waited_before) = (0.0, (0.0, 0));
    // And the CPU's recording, submissions and atom uploads of the surface steps.
    let mut cpu_before = sim.cpu_spent();
    // The frame rendered last, collected once the next frame's steps are queued, so that the
    // CPU prepares them while the GPU draws and copies it back.
    let mut pending: Option<(metasurf_gpu::render::PendingImage, PathBuf)> = None;
    let since = |t: std::time::Instant| t.elapsed().as_secs_f64();
    for s in 0..=total {
        if s > 0 {
            let t = std::time::Instant::now();
            sim.step()?;
            if first.is_some() {
                spent[0] += since(t);
            }
            bar.inc(1);
        }
        if s >= warm && (s - warm).is_multiple_of(every) && written < args.frames {
            if first.is_none() {
                first = Some(std::time::Instant::now());
                fill_before = sim.fill_seconds();
                source_before = sim.source_seconds();
                waited_before = metasurf_gpu::device::readback::waited();
                cpu_before = sim.cpu_spent();
            }
            let mut cam = sim.camera((w, h));
            // --eye and --target are in the files' units (`Units`).
            let units = sim.scene().units();
            if let Some(e) = args.eye {
                cam.eye = units.point(glam::DVec3::from_array(e));
            }
            if let Some(t) = args.target {
                cam.target = units.point(glam::DVec3::from_array(t));
            }
            if !((cam.eye - cam.target).length() > 1e-9 * cam.eye.length().max(1.0)) {
                bail!("--eye and --target coincide at {}: the camera looks nowhere", cam.eye);
            }
            let t = std::time::Instant::now();
            let next = renderer.render_pending(
                sim.prepare_render()?,
                &cam,
                method,
                metasurf_gpu::render::RenderFlags::empty(),
            )?;
            let path = frame_path(&frames_pattern, written, args.frames)?;
            let last = pending.replace((next, path));
            spent[1] += since(t);
            if let Some((frame, path)) = last {
                let t = std::time::Instant::now();
                let img = renderer.finish_frame(frame)?;
                spent[1] += since(t);
                let t = std::time::Instant::now();
                writer.write(img, path)?;
                spent[2] += since(t);
            }
            written += 1;
            bar.set_message(format!("{} frames", written));
        }
    }
    let t = std::time::Instant::now();
    if let Some((frame, path)) = pending.take() {
        writer.write(renderer.finish_frame(frame)?, path)?;
    }
    writer.finish()?;
    let finish = since(t);
    let wall = first.map_or(0.0, |t| t.elapsed().as_secs_f64());
    bar.finish_and_clear();
    if mp4 {
        let fps = format!("{}", 1.0 / args.frame_interval);
        let status = std::process::Command::new("ffmpeg")
            .args(["-y", "-loglevel", "error", "-framerate", &fps, "-i"])
            .arg(tmp.join("frame_%04d.png"))
            .args(["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p"])
            .arg(&args.output)
            .status()
            .context("running ffmpeg")?;
        std::fs::remove_dir_all(&tmp).ok();
        if !status.success() {
            bail!("ffmpeg failed ({status}) writing {}", args.output.display());
        }
    }
    if !quiet {
        let times: Vec<String> =
            renderer.last_times.iter().map(|(n, ms)| format!("{n} {ms:.3} ms")).collect();
        let per = |s: f64| 1e3 * s / f64::from(written.max(1));
        let waited = metasurf_gpu::device::readback::waited();
        let cpu = sim.cpu_spent();
        eprintln!(
            "{} frame(s) by {} at {w}x{h} on {} → {}{}; {:.1} ms wall per frame from the first (steps {:.1} with hole filling {:.1}, frame interpolation {:.1}, recording {:.1}, {:.1} submissions taking {:.1} and atom uploads {:.1}; render and read-back {:.1}, PNG hand-off {:.1}, the last frame and PNGs {:.1}; of all that, waits for the GPU {:.1} in {:.1} waits per frame)",
            written,
            method.label(),
            ctx.describe(),
            args.output.display(),
            if times.is_empty() { String::new() } else { format!(" (GPU: {})", times.join(", ")) },
            per(wall),
            per(spent[0]),
            per(sim.fill_seconds() - fill_before),
            per(sim.source_seconds() - source_before),
            per(cpu.record - cpu_before.record),
            (cpu.submissions - cpu_before.submissions) as f64 / f64::from(written.max(1)),
            per(cpu.submit - cpu_before.submit),
            per(cpu.upload - cpu_before.upload),
            per(spent[1]),
            per(spent[2]),
            per(finish),
            per(waited.0 - waited_before.0),
            (waited.1 - waited_before.1) as f64 / f64::from(written.max(1)),
        );
    }
    Ok(())
}

fn frame_path(pattern: &Path, k: u32, frames: u32) -> Result<PathBuf> {
    let s = pattern.to_string_lossy();
    if s.contains("%04d") {
        Ok(PathBuf::from(s.replace("%04d", &format!("{k:04}"))))
    } else if frames > 1 {
        bail!("{} renders {frames} frames: give a pattern with %04d", pattern.display())
    } else {
        Ok(pattern.to_path_buf())
    }
}
