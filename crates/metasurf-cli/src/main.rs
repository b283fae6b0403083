//! The `metasurf` command line.
//!
//! How it works: clap parses a subcommand; each subcommand is a `run_*` function returning
//! `anyhow::Result`, so every failure reaches the user as one message with its context chain.

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use metasurf_core::atoms::AtomLookup;
use metasurf_core::metrics::Metrics;
use metasurf_core::ply::{rows_vec2, write_ply};
use metasurf_core::scene::{Scene, BUILTIN, DEFAULT_SCENE};
use metasurf_core::sim::Simulation;
use metasurf_gpu::sim::GpuSimulation;
use metasurf_gpu::{AtomStructure, GpuContext, GpuOptions, NeighbourSearch};
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Parser, Debug)]
#[command(
    name = "metasurf",
    version,
    about = "Point-based visualisation of metaballs and SPH fluids"
)]
struct Cli {
    /// Print less (no progress bar).
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    quiet: bool,
    /// Print more: the effective settings (JSON) on standard error before running.
    #[arg(short, long, global = true)]
    verbose: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a scene (CPU reference, or --gpu) and print surface-quality metrics over simulated time.
    Simulate(SimulateArgs),
    /// List the GPU adapters, their features, and the one metasurf chooses.
    Info {
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Time every GPU pass (median, p95) for every atom structure and neighbour search, beside
    /// the card's copy bandwidth.
    Bench(BenchArgs),
    /// Render a scene to PNG: the chapter's splats (points) or the ray-traced exact field.
    Render(RenderArgs),
    /// Render one scene by every method from the same view; report each one's FLIP and PSNR
    /// against the ray-traced image and its GPU time; write them side by side.
    Compare(CompareArgs),
    /// List the built-in scenes, or print one as TOML to copy and edit.
    Scenes {
        /// Print this scene's TOML.
        #[arg(long)]
        show: Option<String>,
    },
}

/// Where the atoms come from (simulate, render, compare): a scene, or particle files.
#[derive(Args, Debug)]
struct SourceArgs {
    /// A built-in scene name or a path to a scene TOML file.
    #[arg(long, default_value = DEFAULT_SCENE, conflicts_with = "input")]
    scene: String,
    /// Particle files, one per frame: legacy VTK (.vtk), VTK XML (.vtu) or BGEO (.bgeo, .bgeo.gz), as
    /// SPlisHSPlasH and partio write them, taken in the order of the number in their names. The
    /// field settings are derived from the data.
    #[arg(long, num_args = 1.., value_name = "FILE", help_heading = "Input files")]
    input: Vec<PathBuf>,
    /// Frames per second of the --input sequence.
    #[arg(long, default_value_t = 25.0, help_heading = "Input files")]
    fps: f64,
    /// h_a as a multiple of the input's median particle spacing.
    #[arg(long, default_value_t = 2.0, help_heading = "Input files")]
    smoothing: f64,
}

impl SourceArgs {
    fn load(&self, particles: Option<usize>) -> Result<Scene> {
        load_scene(&self.scene, &self.input, self.fps, self.smoothing, particles)
    }
}

/// How the points and the scenery are drawn (render, compare).
#[derive(Args, Debug)]
struct LookArgs {
    /// Splat back end of the points: tiled (compute, screen tiles in workgroup memory), atomic
    /// (compute, one thread per splat with global atomics) or raster (hardware quads and blending,
    /// the chapter's way).
    #[arg(long, value_parser = parse_backend, default_value = "tiled")]
    splats: metasurf_gpu::render::SplatBackend,
    /// Adaptive splat size: splats of particles with fewer neighbours than an even sampling grow
    /// by √(σ_even/σ), up to this factor, 1 to 4 (1: every splat has the spacing's radius).
    #[arg(long, default_value_t = 1.0, value_parser = parse_factor)]
    adaptive_size: f64,
    /// Leave out the scene's glass container.
    #[arg(long)]
    no_glass: bool,
}

impl LookArgs {
    fn apply(&self, r: &mut metasurf_gpu::render::Renderer, scene: &Scene) {
        r.glass = scene.glass.as_ref().filter(|_| !self.no_glass).map(Into::into);
        r.backend = self.splats;
        r.adaptive_size = self.adaptive_size;
    }
}

fn parse_factor(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(f) if (1.0..=4.0).contains(&f) => Ok(f),
        _ => Err(format!("'{s}': give a factor from 1 to 4")),
    }
}

#[derive(Args, Debug)]
struct SimulateArgs {
    #[command(flatten)]
    source: SourceArgs,
    /// Number of steps to run.
    #[arg(long, conflicts_with = "seconds", help_heading = "Duration")]
    steps: Option<u64>,
    /// Simulated seconds to run (default 3, or the length of the --input sequence).
    #[arg(long, help_heading = "Duration")]
    seconds: Option<f64>,
    /// Seconds of simulated time between reported frames.
    #[arg(long, default_value_t = 0.1, help_heading = "Duration")]
    frame_interval: f64,
    /// Turn global dispersion (§7.4) off: repulsion alone spreads the particles.
    #[arg(long, help_heading = "Method")]
    no_dispersion: bool,
    /// Fill holes every S seconds: uncovered points of the true surface get the densest particles
    /// (an extension for surfaces that split off; 0 = off, the scene's setting by default).
    #[arg(long, value_name = "S", help_heading = "Method")]
    fill_interval: Option<f64>,
    /// Override the number of surface particles (the spacing scales to cover the same area).
    #[arg(long, help_heading = "Method")]
    particles: Option<usize>,
    /// Atom lookup: inverted (the chapter's), traditional or brute-force.
    #[arg(long, value_parser = parse_lookup, help_heading = "Method")]
    lookup: Option<AtomLookup>,
    /// Print one JSON object instead of a table.
    #[arg(long, help_heading = "Output")]
    json: bool,
    /// Write the table or JSON to this file instead of standard output.
    #[arg(short, long, value_name = "FILE", help_heading = "Output")]
    output: Option<PathBuf>,
    /// Write surface_NNNN.ply, atoms_NNNN.ply per frame and params.json into this folder.
    #[arg(long, value_name = "DIR", help_heading = "Output")]
    export: Option<PathBuf>,
    /// Step the surface particles on the GPU (wgpu; lavapipe where there is no GPU).
    #[arg(long, help_heading = "GPU")]
    gpu: bool,
    /// GPU atom structure: grid (built on the GPU), inverted-hash (the chapter's, built on the
    /// CPU and uploaded) or traditional-hash.
    #[arg(long, value_parser = parse_structure, default_value = "grid", help_heading = "GPU")]
    atoms: AtomStructure,
    /// GPU neighbour search for σ and the repulsion force: grid (exact) or raster (the chapter's
    /// two-pass method, which loses hidden particles).
    #[arg(long, value_parser = ["grid", "raster"], default_value = "grid", help_heading = "GPU")]
    neighbours: String,
    /// Viewport of the raster neighbour search (pixels per side).
    #[arg(long, default_value_t = 1024, help_heading = "GPU")]
    raster_size: u32,
}

#[derive(Args, Debug)]
struct BenchArgs {
    /// Print JSON instead of Markdown tables.
    #[arg(long)]
    json: bool,
    /// Small sizes only (16k particles, 10k atoms, few steps): a smoke run for lavapipe.
    #[arg(long)]
    quick: bool,
    /// Surface-particle counts (default 16384,65536,262144,1048576,4194304).
    #[arg(long, value_delimiter = ',')]
    particles: Option<Vec<u32>>,
    /// Atom counts (default 10000,100000).
    #[arg(long, value_delimiter = ',')]
    atoms: Option<Vec<u32>>,
    /// Timed steps per configuration.
    #[arg(long)]
    steps: Option<u32>,
    /// Write the report to this file instead of standard output.
    #[arg(short, long, value_name = "FILE")]
    output: Option<PathBuf>,
    /// Also write the report as JSON to this file.
    #[arg(long, value_name = "FILE")]
    save_json: Option<PathBuf>,
    /// Time the renderers instead, at 1920x1080 over the same ball of atoms: the points by each
    /// splat back end, marching cubes at each --mc-res, the ray tracer; with each image's FLIP
    /// against the ray-traced one (--particles sets N, default 1048576; --atoms M, default
    /// 100000).
    #[arg(long)]
    render: bool,
    /// Marching-cubes resolutions of --render (default 64,96,128,256,512; --quick 32,64).
    #[arg(long, value_delimiter = ',')]
    mc_res: Option<Vec<u32>>,
}

fn parse_structure(s: &str) -> Result<AtomStructure, String> {
    AtomStructure::ALL
        .into_iter()
        .find(|a| a.name() == s)
        .ok_or_else(|| format!("'{s}' is not one of grid, inverted-hash, traditional-hash"))
}

fn parse_lookup(s: &str) -> Result<AtomLookup, String> {
    match s {
        "inverted" => Ok(AtomLookup::Inverted),
        "traditional" => Ok(AtomLookup::Traditional),
        "brute-force" => Ok(AtomLookup::BruteForce),
        _ => Err(format!("'{s}' is not one of inverted, traditional, brute-force")),
    }
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate(args) => run_simulate(args, cli.quiet, cli.verbose),
        Command::Scenes { show } => run_scenes(show),
        Command::Info { json } => run_info(json),
        Command::Bench(args) => run_bench(args, cli.quiet),
        Command::Render(args) => run_render(args, cli.quiet),
        Command::Compare(args) => run_compare(args, cli.quiet),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run_info(json: bool) -> Result<()> {
    let (adapters, chosen) = metasurf_gpu::context::list_adapters();
    if json {
        let v = serde_json::json!({ "adapters": adapters, "chosen": chosen });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    if adapters.is_empty() {
        bail!("no GPU adapter found (without a GPU, install Mesa's lavapipe: apt-get install -y mesa-vulkan-drivers)");
    }
    for (k, a) in adapters.iter().enumerate() {
        let mark = if Some(k) == chosen { "  <- chosen" } else { "" };
        println!("[{k}] {} ({}, {}){mark}", a.name, a.backend, a.device_type);
        println!("    driver: {} {}", a.driver, a.driver_info);
        println!(
            "    timestamp queries: {}, Rgba32Float blending: {}, max storage binding {} MiB, max buffer {} MiB",
            a.timestamp_query,
            a.float32_blendable,
            a.max_storage_buffer_binding_size >> 20,
            a.max_buffer_size >> 20
        );
        println!("    features: {}", a.features.join(", "));
    }
    if chosen.is_none() {
        println!("METASURF_ADAPTER matches no adapter");
    }
    Ok(())
}

fn run_bench(args: BenchArgs, quiet: bool) -> Result<()> {
    let ctx = GpuContext::new().context("opening the GPU")?;
    let mut cfg = if args.quick {
        metasurf_gpu::bench::BenchConfig::quick()
    } else {
        metasurf_gpu::bench::BenchConfig::full()
    };
    if let Some(p) = args.particles.clone() {
        cfg.particles = p;
    }
    if let Some(a) = args.atoms.clone() {
        cfg.atoms = a;
    }
    if let Some(s) = args.steps {
        cfg.steps = s.max(1);
    }
    if cfg.particles.iter().chain(&cfg.atoms).any(|&v| v == 0) {
        bail!("--particles and --atoms must be positive");
    }
    if !quiet {
        eprintln!("bench on {}", ctx.describe());
    }
    if args.render {
        let particles = args.particles.clone().unwrap_or_else(|| vec![1 << 20]);
        let m = args.atoms.as_ref().and_then(|a| a.first().copied()).unwrap_or(100_000);
        let size = if args.quick { (320, 180) } else { (1920, 1080) };
        if let Some(res) = args.mc_res.iter().flatten().find(|r| !(2..=1024).contains(*r)) {
            bail!("--mc-res {res}: resolutions must be 2..1024");
        }
        let mc_res = args.mc_res.clone().unwrap_or_else(|| {
            if args.quick {
                vec![32, 64]
            } else {
                vec![64, 96, 128, 256, 512]
            }
        });
        let rows = metasurf_gpu::bench::run_render(
            &ctx,
            &particles,
            m,
            size,
            &mc_res,
            20,
            args.steps.unwrap_or(10),
            |l| {
                if !quiet {
                    eprintln!("{l}");
                }
            },
        )
        .context("running the render benchmark")?;
        let text = if args.json {
            serde_json::to_string_pretty(&rows)? + "\n"
        } else {
            metasurf_gpu::bench::render_markdown(&ctx.describe(), &rows)
        };
        match &args.output {
            Some(path) => {
                std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?
            }
            None => print!("{text}"),
        }
        return Ok(());
    }
    let report = metasurf_gpu::bench::run(&ctx, &cfg, |line| {
        if !quiet {
            eprintln!("{line}");
        }
    })
    .context("running the benchmark")?;
    if let Some(path) = &args.save_json {
        let json = serde_json::to_string_pretty(&report)?;
        std::fs::write(path, json).with_context(|| format!("writing {}", path.display()))?;
    }
    let text = if args.json {
        serde_json::to_string_pretty(&report)? + "\n"
    } else {
        metasurf_gpu::bench::markdown(&report)
    };
    match &args.output {
        Some(path) => {
            std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?
        }
        None => print!("{text}"),
    }
    Ok(())
}

/// A built-in or TOML scene, or one made from particle files.
fn load_scene(
    name: &str,
    input: &[PathBuf],
    fps: f64,
    smoothing: f64,
    particles: Option<usize>,
) -> Result<Scene> {
    if input.is_empty() {
        return Scene::load(name).context("loading the scene");
    }
    if !(fps > 0.0) || !(smoothing > 0.0) {
        bail!("--fps and --smoothing must be positive");
    }
    let mut paths = input.to_vec();
    paths.sort_by_key(|p| natural_key(p));
    Scene::from_files(paths, fps, particles.unwrap_or(8192), smoothing)
        .context("reading the input files")
}

#[derive(Args, Debug)]
struct RenderArgs {
    #[command(flatten)]
    source: SourceArgs,
    #[command(flatten)]
    look: LookArgs,
    /// points (the chapter's splats), raytrace (the exact field, ground truth) or mc (marching
    /// cubes of the field at --mc-res).
    #[arg(long, value_parser = ["points", "raytrace", "mc"], default_value = "points")]
    method: String,
    /// Marching-cubes cells along the longest axis of the atoms' bounds.
    #[arg(long, default_value_t = 128, value_parser = clap::value_parser!(u32).range(2..=1024))]
    mc_res: u32,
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
    /// Camera position (x,y,z); default: framing the atoms from above and in front.
    #[arg(long, value_delimiter = ',', num_args = 3)]
    eye: Option<Vec<f64>>,
    /// Point the camera looks at (x,y,z); default: the atoms' centre.
    #[arg(long, value_delimiter = ',', num_args = 3)]
    target: Option<Vec<f64>>,
    /// Override the number of surface particles.
    #[arg(long)]
    particles: Option<usize>,
    /// Output PNG; for several frames a pattern with %04d (e.g. out_%04d.png).
    #[arg(short, long, default_value = "metasurf.png")]
    output: PathBuf,
}

#[derive(Args, Debug)]
struct CompareArgs {
    #[command(flatten)]
    source: SourceArgs,
    #[command(flatten)]
    look: LookArgs,
    /// Image size WxH (each panel).
    #[arg(long, default_value = "512x512", value_parser = parse_size)]
    size: (u32, u32),
    /// Simulated seconds before the picture.
    #[arg(long, default_value_t = 1.5)]
    warmup: f64,
    /// Marching-cubes resolutions to compare (cells along the longest axis).
    #[arg(long, value_delimiter = ',', default_value = "64,128,256")]
    mc_res: Vec<u32>,
    /// The PNG: points | marching cubes (each resolution) | ray traced, and below each its FLIP
    /// error map against the ray-traced image.
    #[arg(short, long, default_value = "compare.png")]
    output: PathBuf,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct CompareRow {
    method: String,
    flip_mean: f32,
    psnr_db: f64,
    /// Pixels where the ray tracer finds the surface and this method does not, in %.
    holes_pct: f64,
    gpu_ms: Option<f64>,
}

fn run_compare(args: CompareArgs, quiet: bool) -> Result<()> {
    use metasurf_gpu::render::{
        flip_map, flip_mean, hole_fraction, psnr, Image, Method, Renderer, MASK,
    };
    if !(args.warmup >= 0.0) {
        bail!("--warmup must be ≥ 0");
    }
    if let Some(res) = args.mc_res.iter().find(|r| !(2..=1024).contains(*r)) {
        bail!("--mc-res {res}: resolutions must be 2..1024");
    }
    let scene = args.source.load(None)?;
    let label =
        if args.source.input.is_empty() { args.source.scene.clone() } else { scene.name.clone() };
    let dt = scene.dt;
    let ctx = GpuContext::new().context("opening the GPU")?;
    let mut sim = GpuSimulation::new(scene, &ctx, GpuOptions::default())
        .context("building the scene on the GPU")?;
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new((args.warmup / dt).round() as u64)
    };
    for _ in 0..(args.warmup / dt).round() as u64 {
        sim.step().context("GPU step")?;
        bar.inc(1);
    }
    bar.finish_and_clear();
    sim.prepare_render()?;
    let (lo, hi) = sim.sim.atoms().bounds().unwrap_or((glam::DVec3::ZERO, glam::DVec3::ONE));
    let cam = scene_camera(&sim.sim.scene, lo, hi);
    let (w, h) = args.size;
    let mut r = Renderer::new(&ctx, &sim.gpu, w, h)?;
    args.look.apply(&mut r, &sim.sim.scene);
    let gpu_ms = |r: &Renderer| {
        (!r.last_times.is_empty()).then(|| r.last_times.iter().map(|(_, ms)| ms).sum::<f64>())
    };
    let truth_mask = r.render(&sim.gpu, &cam, Method::Raytrace, MASK)?;
    let truth = r.render(&sim.gpu, &cam, Method::Raytrace, 0)?;
    let truth_ms = gpu_ms(&r);
    let holes = |r: &mut Renderer, m: Method| -> Result<f64> {
        Ok(100.0 * hole_fraction(&truth_mask, &r.render(&sim.gpu, &cam, m, MASK)?)?)
    };
    let mut rows = Vec::new();
    let (mut images, mut maps) = (Vec::new(), Vec::new());
    // The other splat back ends first: table rows only.
    for b in metasurf_gpu::render::SplatBackend::ALL.into_iter().filter(|b| *b != args.look.splats)
    {
        r.backend = b;
        let holes_pct = holes(&mut r, Method::Points)?;
        let img = r.render(&sim.gpu, &cam, Method::Points, 0)?;
        rows.push(CompareRow {
            method: format!("points ({})", b.name()),
            flip_mean: flip_mean(&truth, &img)?,
            psnr_db: psnr(&truth, &img),
            holes_pct,
            gpu_ms: gpu_ms(&r),
        });
    }
    r.backend = args.look.splats;
    let mut methods = vec![Method::Points];
    methods.extend(args.mc_res.iter().map(|&res| Method::Mc(res)));
    for m in methods {
        let holes_pct = holes(&mut r, m)?;
        let img = r.render(&sim.gpu, &cam, m, 0)?;
        rows.push(CompareRow {
            method: if m == Method::Points {
                format!("points ({})", args.look.splats.name())
            } else {
                m.label()
            },
            flip_mean: flip_mean(&truth, &img)?,
            psnr_db: psnr(&truth, &img),
            holes_pct,
            gpu_ms: gpu_ms(&r),
        });
        maps.push(flip_map(&truth, &img)?);
        images.push(img);
    }
    rows.push(CompareRow {
        method: "raytrace".into(),
        flip_mean: 0.0,
        psnr_db: f64::INFINITY,
        holes_pct: 0.0,
        gpu_ms: truth_ms,
    });
    maps.push(Image { width: w, height: h, rgba: [0, 0, 0, 255].repeat((w * h) as usize) });
    images.push(truth);
    let top = Image::side_by_side(&images.iter().collect::<Vec<_>>())?;
    let bottom = Image::side_by_side(&maps.iter().collect::<Vec<_>>())?;
    let side = Image::stacked(&[&top, &bottom])?;
    side.save_png(&args.output).with_context(|| format!("writing {}", args.output.display()))?;
    if args.json {
        let v = serde_json::json!({
            "scene": label, "size": [w, h], "device": ctx.describe(), "rows": rows,
            "image": args.output,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "scene {} at {w}x{h} on {}; reference: the ray-traced exact field",
            label,
            ctx.describe()
        );
        println!(
            "{:<17} {:>10} {:>10} {:>8} {:>12}",
            "method", "FLIP mean", "PSNR dB", "holes %", "GPU ms"
        );
        for row in &rows {
            let ms = row.gpu_ms.map_or("-".to_string(), |v| format!("{v:.3}"));
            println!(
                "{:<17} {:>10.4} {:>10.1} {:>8.3} {:>12}",
                row.method, row.flip_mean, row.psnr_db, row.holes_pct, ms
            );
        }
        let order: Vec<&str> = rows.iter().skip(2).map(|r| r.method.as_str()).collect();
        println!(
            "wrote {} (top: {}; below each: its FLIP error against the ray-traced image)",
            args.output.display(),
            order.join(" | ")
        );
    }
    Ok(())
}

/// The scene file's `[camera]`, else a view framing the atoms' bounds.
fn scene_camera(scene: &Scene, lo: glam::DVec3, hi: glam::DVec3) -> metasurf_gpu::render::Camera {
    match &scene.camera {
        Some(c) => metasurf_gpu::render::Camera {
            eye: glam::DVec3::from_array(c.eye),
            target: glam::DVec3::from_array(c.target),
            fov_y_deg: c.fov_y_degrees,
        },
        None => metasurf_gpu::render::Camera::framing(lo, hi),
    }
}

fn parse_backend(s: &str) -> Result<metasurf_gpu::render::SplatBackend, String> {
    use metasurf_gpu::render::SplatBackend;
    SplatBackend::ALL
        .into_iter()
        .find(|b| b.name() == s)
        .ok_or_else(|| format!("'{s}': the splat back ends are tiled, atomic and raster"))
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| format!("'{s}' is not WxH"))?;
    let w: u32 = w.trim().parse().map_err(|_| format!("'{s}': bad width"))?;
    let h: u32 = h.trim().parse().map_err(|_| format!("'{s}': bad height"))?;
    if w == 0 || h == 0 || w > 8192 || h > 8192 {
        return Err(format!("'{s}': sizes must be 1..8192"));
    }
    Ok((w, h))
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

fn run_render(args: RenderArgs, quiet: bool) -> Result<()> {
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
    frame_path(&frames_pattern, 0, args.frames)?;
    let mut scene = args.source.load(args.particles)?;
    if let Some(n) = args.particles {
        scene.surface = scene.surface.with_count(n.max(1));
    }
    let method = match args.method.as_str() {
        "raytrace" => metasurf_gpu::render::Method::Raytrace,
        "mc" => metasurf_gpu::render::Method::Mc(args.mc_res),
        _ => metasurf_gpu::render::Method::Points,
    };
    let ctx = GpuContext::new().context("opening the GPU")?;
    let dt = scene.dt;
    let mut sim = GpuSimulation::new(scene, &ctx, GpuOptions::default())
        .context("building the scene on the GPU")?;
    let (w, h) = args.size;
    let mut renderer = metasurf_gpu::render::Renderer::new(&ctx, &sim.gpu, w, h)?;
    args.look.apply(&mut renderer, &sim.sim.scene);
    let warm = (args.warmup / dt).round() as u64;
    let every = ((args.frame_interval / dt).round() as u64).max(1);
    let total = warm + every * args.frames.saturating_sub(1) as u64;
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr())
    };
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} steps {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut written = 0u32;
    for s in 0..=total {
        if s > 0 {
            sim.step().context("GPU step")?;
            bar.inc(1);
        }
        if s >= warm && (s - warm).is_multiple_of(every) && written < args.frames {
            sim.prepare_render()?;
            let atoms = sim.sim.atoms();
            let (lo, hi) = atoms.bounds().unwrap_or((glam::DVec3::ZERO, glam::DVec3::ONE));
            let mut cam = scene_camera(&sim.sim.scene, lo, hi);
            if let Some(e) = &args.eye {
                cam.eye = glam::DVec3::new(e[0], e[1], e[2]);
            }
            if let Some(t) = &args.target {
                cam.target = glam::DVec3::new(t[0], t[1], t[2]);
            }
            let img = renderer.render(&sim.gpu, &cam, method, 0)?;
            let path = frame_path(&frames_pattern, written, args.frames)?;
            img.save_png(&path).with_context(|| format!("writing {}", path.display()))?;
            written += 1;
            bar.set_message(format!("{} frames", written));
        }
    }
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
        eprintln!(
            "{} frame(s) by {} at {w}x{h} on {} → {}{}",
            written,
            method.label(),
            ctx.describe(),
            args.output.display(),
            if times.is_empty() { String::new() } else { format!(" (GPU: {})", times.join(", ")) }
        );
    }
    Ok(())
}

/// The CPU reference or the GPU solver, behind one `step`.
enum Runner {
    Cpu(Box<Simulation>),
    Gpu(Box<GpuSimulation>),
}

impl Runner {
    fn step(&mut self) -> Result<()> {
        match self {
            Self::Cpu(s) => s.step(),
            Self::Gpu(g) => g.step().context("GPU step")?,
        }
        Ok(())
    }

    /// The simulation with its particles up to date (the GPU path reads them back).
    fn sim(&mut self) -> Result<&Simulation> {
        match self {
            Self::Cpu(s) => Ok(s),
            Self::Gpu(g) => {
                g.sync().context("reading the particles back from the GPU")?;
                Ok(&g.sim)
            }
        }
    }
}

fn run_scenes(show: Option<String>) -> Result<()> {
    if let Some(name) = show {
        let Some((_, src)) = BUILTIN.iter().find(|(n, _)| *n == name) else {
            bail!("no built-in scene '{name}' (try `metasurf scenes`)");
        };
        print!("{src}");
        return Ok(());
    }
    for (name, _) in BUILTIN {
        let s = Scene::load(name)?;
        let marker = if name == DEFAULT_SCENE { " (default)" } else { "" };
        println!("{name:<10}{marker}\n    {}", s.description);
    }
    Ok(())
}

/// The derived quantities needed to recompute the field and the metrics from exported files.
#[derive(Serialize)]
struct Params<'a> {
    scene: &'a Scene,
    h_a: f64,
    s_a: f64,
    iso: f64,
    h_p: f64,
    s_p: f64,
    splat_radius: f64,
    dispersion_threshold: f64,
    dt: f64,
    kernel_atoms: &'static str,
    kernel_particles: &'static str,
}

impl<'a> Params<'a> {
    fn of(scene: &'a Scene) -> Self {
        let s = &scene.surface;
        Self {
            scene,
            h_a: scene.field.h_a,
            s_a: scene.field.s_a,
            iso: scene.field.iso,
            h_p: s.h_p(),
            s_p: s.s_p(),
            splat_radius: s.splat_radius(),
            dispersion_threshold: s.dispersion_threshold(),
            dt: scene.dt,
            kernel_atoms: "poly6: F = s_a * sum 315/(64 pi h_a^9) (h_a^2 - r^2)^3",
            kernel_particles: "spiky: sigma = s_p * sum 15/(pi h_p^6) (h_p - r)^3",
        }
    }
}

#[derive(Serialize)]
struct Frame {
    t: f64,
    step: u64,
    #[serde(flatten)]
    metrics: Metrics,
    dispersed: u64,
    rescued: u64,
    filled: u64,
    /// Last atom-hash construction: time (ms), pool size, mean bucket length.
    hash_build_ms: Option<f64>,
    hash_pool_size: Option<usize>,
    hash_mean_bucket: Option<f64>,
}

#[derive(Serialize)]
struct Report<'a> {
    scene: &'a str,
    /// "cpu", or the GPU adapter with the atom structure and neighbour search.
    device: &'a str,
    params: Params<'a>,
    frames: &'a [Frame],
}

fn run_simulate(args: SimulateArgs, quiet: bool, verbose: bool) -> Result<()> {
    if args.particles == Some(0) {
        bail!("--particles must be at least 1");
    }
    let mut scene = args.source.load(args.particles)?;
    if args.no_dispersion {
        scene.surface.dispersion = false;
    }
    if let Some(n) = args.particles {
        scene.surface = scene.surface.with_count(n);
    }
    if let Some(f) = args.fill_interval {
        if !(f >= 0.0) {
            bail!("--fill-interval must be zero or positive");
        }
        scene.surface.fill_interval = f;
    }
    if let Some(l) = args.lookup {
        scene.lookup = l;
    }
    if !(args.frame_interval > 0.0) {
        bail!("--frame-interval must be positive");
    }
    let steps = match (args.steps, args.seconds) {
        (Some(n), _) => n,
        (None, Some(s)) if s >= 0.0 && s.is_finite() => (s / scene.dt).round() as u64,
        (None, Some(s)) => bail!("--seconds must be a non-negative number, got {s}"),
        (None, None) => match &scene.files {
            Some(f) => ((f.paths.len() - 1) as f64 / f.fps / scene.dt).round() as u64,
            None => (3.0 / scene.dt).round() as u64,
        },
    };
    let every = ((args.frame_interval / scene.dt).round() as u64).max(1);
    if let Some(dir) = &args.export {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let path = dir.join("params.json");
        let json = serde_json::to_string_pretty(&Params::of(&scene))?;
        std::fs::write(&path, json).with_context(|| format!("writing {}", path.display()))?;
    }
    if verbose {
        eprintln!("{}", serde_json::to_string_pretty(&Params::of(&scene))?);
    }
    let (mut runner, device) = if args.gpu {
        let ctx = GpuContext::new().context("opening the GPU")?;
        let neighbours = match args.neighbours.as_str() {
            "raster" => NeighbourSearch::Raster { size: args.raster_size.clamp(16, 8192) },
            _ => NeighbourSearch::Grid,
        };
        let options = GpuOptions { atoms: args.atoms, neighbours, timing: false };
        let device = format!("{} [{} / {}]", ctx.describe(), args.atoms.name(), neighbours.name());
        let g =
            GpuSimulation::new(scene, &ctx, options).context("building the scene on the GPU")?;
        (Runner::Gpu(Box::new(g)), device)
    } else {
        let sim = Simulation::new(scene).context("building the scene")?;
        (Runner::Cpu(Box::new(sim)), "cpu".to_string())
    };
    if verbose {
        eprintln!("surface particles on: {device}");
    }
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::with_draw_target(Some(steps), ProgressDrawTarget::stderr())
    };
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} steps {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut frames = Vec::new();
    let record = |sim: &Simulation, frames: &mut Vec<Frame>| -> Result<()> {
        let frame = Frame {
            t: sim.time,
            step: sim.steps,
            metrics: sim.metrics(),
            dispersed: sim.dispersed_total,
            rescued: sim.rescued_total,
            filled: sim.filled_total,
            hash_build_ms: sim.last_hash.map(|h| h.build_time.as_secs_f64() * 1e3),
            hash_pool_size: sim.last_hash.map(|h| h.pool_size),
            hash_mean_bucket: sim.last_hash.map(|h| h.mean_bucket_len),
        };
        if let Some(dir) = &args.export {
            export_frame(dir, frames.len(), sim)?;
        }
        frames.push(frame);
        Ok(())
    };
    record(runner.sim()?, &mut frames)?;
    for s in 1..=steps {
        runner.step()?;
        if s % every == 0 || s == steps {
            record(runner.sim()?, &mut frames)?;
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let mut out: Box<dyn Write> = match &args.output {
        Some(path) => Box::new(std::io::BufWriter::new(
            std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?,
        )),
        None => Box::new(std::io::stdout().lock()),
    };
    let sim = runner.sim()?;
    if args.json {
        let report = Report {
            scene: &sim.scene.name,
            device: &device,
            params: Params::of(&sim.scene),
            frames: &frames,
        };
        serde_json::to_writer(&mut out, &report)?;
        writeln!(out)?;
    } else {
        writeln!(out, "surface particles on: {device}")?;
        print_table(&mut out, sim, &frames)?;
    }
    out.flush().context("writing the output")?;
    Ok(())
}

/// Sort key that orders `frame_2` before `frame_10`: the text with every digit run replaced by
/// a fixed-width number.
fn natural_key(p: &Path) -> Vec<(String, u64)> {
    let name = p.to_string_lossy();
    let mut out = Vec::new();
    let mut text = String::new();
    let mut digits = String::new();
    for ch in name.chars() {
        if ch.is_ascii_digit() {
            digits.push(ch);
        } else {
            if !digits.is_empty() {
                out.push((std::mem::take(&mut text), digits.parse().unwrap_or(u64::MAX)));
                digits.clear();
            }
            text.push(ch);
        }
    }
    out.push((text, digits.parse().unwrap_or(0)));
    out
}

fn print_table(out: &mut impl Write, sim: &Simulation, frames: &[Frame]) -> Result<()> {
    let s = &sim.scene;
    writeln!(
        out,
        "scene {}: {} atoms, {} surface particles, h_a {}, h_p {:.4}, splat radius {:.4}, dispersion {}",
        s.name,
        sim.atoms().len(),
        s.surface.count,
        s.field.h_a,
        s.surface.h_p(),
        s.surface.splat_radius(),
        if s.surface.dispersion { "on" } else { "off" }
    )?;
    writeln!(
        out,
        "{:>7} {:>7} {:>13} {:>13} {:>9} {:>8} {:>7} {:>10} {:>9} {:>9}",
        "t [s]",
        "count",
        "adh rms [ha]",
        "adh max [ha]",
        "holes %",
        "nn cv",
        "off",
        "dispersed",
        "rescued",
        "area"
    )?;
    for f in frames {
        let m = &f.metrics;
        writeln!(
            out,
            "{:>7.2} {:>7} {:>13.5} {:>13.5} {:>9.3} {:>8.4} {:>7} {:>10} {:>9} {:>9.4}",
            f.t,
            m.count,
            m.adherence_rms,
            m.adherence_max,
            100.0 * m.hole_fraction,
            m.uniformity_cv,
            m.off_surface,
            f.dispersed,
            f.rescued,
            m.area
        )?;
    }
    if let Some(h) = sim.last_hash {
        writeln!(
            out,
            "atom lookup {:?}: last build {:.2} ms, pool {} elements, {:.1} per occupied bucket",
            s.lookup,
            h.build_time.as_secs_f64() * 1e3,
            h.pool_size,
            h.mean_bucket_len
        )?;
    }
    Ok(())
}

fn export_frame(dir: &Path, k: usize, sim: &Simulation) -> Result<()> {
    let surf = &sim.surface;
    let path = dir.join(format!("surface_{k:04}.ply"));
    let rows = rows_vec2(&surf.pos, &surf.normal, Some(&surf.sigma));
    let file =
        std::fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?;
    write_ply(std::io::BufWriter::new(file), &["x", "y", "z", "nx", "ny", "nz", "density"], &rows)
        .with_context(|| format!("writing {}", path.display()))?;
    let atoms = sim.atoms();
    let path = dir.join(format!("atoms_{k:04}.ply"));
    let rows = rows_vec2(&atoms.pos, &atoms.vel, None);
    let file =
        std::fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?;
    write_ply(std::io::BufWriter::new(file), &["x", "y", "z", "vx", "vy", "vz"], &rows)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
