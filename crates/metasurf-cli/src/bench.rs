//! `metasurf bench`: per-pass GPU timings (median, p95) of the surface-particle step for every
//! atom structure and neighbour search, beside the card's copy bandwidth; or, with `--render`,
//! of the renderers (each splat back end, marching cubes, the ray tracer) with each image's FLIP;
//! or, with `--fluid`, of the GPU fluid's passes; or, with `--live`, of whole live frames.
//!
//! How it works: the flags adjust a `metasurf_gpu::bench::BenchConfig` (full or `--quick`);
//! `metasurf_gpu::bench` runs the configurations, reporting progress lines on standard error,
//! and returns rows that this prints as Markdown tables or JSON.

use crate::args::check_mc_res;
use crate::output;
use anyhow::{bail, Context, Result};
use clap::Args;
use metasurf_gpu::GpuContext;
use serde::Serialize;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct BenchArgs {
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
    /// Count modes to time (default fixed): area adds the fate pass (births and deaths) to
    /// every step, with a budget of 1.5 × N.
    #[arg(long, value_enum, value_delimiter = ',')]
    count_mode: Option<Vec<metasurf_core::surface::CountMode>>,
    /// The area mode's fate pass before every k-th step of 1/60 s, one row per k (default 1;
    /// a scene's `surface.fate_interval` of k/60 s). Give `--steps` several times the largest.
    #[arg(long, value_delimiter = ',', value_parser = clap::value_parser!(u32).range(1..=1000))]
    fate_every: Option<Vec<u32>>,
    /// Atom structures to time (default all three).
    #[arg(long, value_enum, value_delimiter = ',')]
    structures: Option<Vec<metasurf_core::atoms::AtomStructure>>,
    /// Only the exact grid neighbour search (default: also the raster search at 2048²).
    #[arg(long)]
    grid_search_only: bool,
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
    /// Time the GPU fluid instead (position-based fluids): per pass and per 1/60 s frame, on a
    /// collapsing dam break of each --atoms count (default 262144,1048576; --quick 8192).
    #[arg(long, conflicts_with = "render")]
    fluid: bool,
    /// Time live frames instead: a scene all on the GPU (fluid substeps for 1/60 s, surface
    /// steps, fate pass, then the 1080p render of the points and its read-back), wall time per
    /// frame (--scene, default dam-break-1m; --particles sets its surface count and budget; --quick
    /// coarsens it to 2,000 atoms at 320x180).
    #[arg(long, conflicts_with_all = ["render", "fluid"])]
    live: bool,
    /// The scene of --live (a [sph] scene with solver = "pbf").
    #[arg(long, default_value = "dam-break-1m", requires = "live")]
    scene: String,
    /// Marching-cubes resolutions of --render (default 64,96,128,256,512; --quick 32,64).
    #[arg(long, value_delimiter = ',')]
    mc_res: Option<Vec<u32>>,
}

pub fn run(args: BenchArgs, quiet: bool) -> Result<()> {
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
    if let Some(m) = args.count_mode.clone() {
        cfg.count_modes = m;
    }
    if let Some(k) = args.fate_every.clone() {
        cfg.fate_every = k;
    }
    if let Some(a) = args.structures.clone() {
        cfg.structures = a;
    }
    if args.grid_search_only {
        cfg.searches.retain(|s| *s == metasurf_gpu::surface::NeighbourSearch::Grid);
    }
    if let Some(s) = args.steps {
        cfg.steps = s.max(1);
    }
    if cfg.particles.iter().chain(&cfg.atoms).any(|&v| v == 0) {
        bail!("--particles and --atoms must be positive");
    }
    let log = |line: &str| {
        if !quiet {
            eprintln!("{line}");
        }
    };
    if !quiet {
        eprintln!("bench on {}", ctx.describe());
    }
    if args.live {
        let mut scene = metasurf_core::scene::Scene::load(&args.scene)?;
        if args.quick {
            scene = scene.coarsened(2000.0).0;
        }
        if let Some(n) = args.particles.as_ref().and_then(|p| p.first()) {
            // N particles at the start, and at most N after: in the area mode the count
            // follows the area, which a dam break grows threefold by its splashes (1.9 and
            // 2.8 million particles at the end of the timed frames on the H100, 2026-12-23,
            // when N was only the start).
            scene.surface = scene.surface.with_count(*n as usize);
            scene.surface.budget = *n as usize;
        }
        let size = if args.quick { (320, 180) } else { (1920, 1080) };
        let frames = args.steps.unwrap_or(if args.quick { 5 } else { 30 });
        // Side by side: the surface substeps beyond each step's first as tracking substeps
        // and as whole steps (the default), set by the dense atoms' speed (the default); and
        // whole steps set by every atom's speed (as before 2026-12-23).
        use metasurf_gpu::live::SubstepSpeed;
        let mut rows = Vec::new();
        for (tracking, speed) in
            [(true, SubstepSpeed::Dense), (false, SubstepSpeed::Dense), (false, SubstepSpeed::All)]
        {
            let mut scene = scene.clone();
            scene.surface.tracking_substeps = tracking;
            rows.push(
                metasurf_gpu::bench::run_live(&ctx, scene, speed, size, 10, frames, log)
                    .context("running the live benchmark")?,
            );
        }
        if let Some(path) = &args.save_json {
            output::write_file(path, serde_json::to_string_pretty(&rows)?)?;
        }
        return write_report(&args, &rows, || {
            metasurf_gpu::bench::live_markdown(&ctx.describe(), &rows)
        });
    }
    if args.fluid {
        let atoms = args.atoms.clone().unwrap_or_else(|| {
            if args.quick {
                vec![8192]
            } else {
                vec![262_144, 1_048_576]
            }
        });
        let steps = args.steps.unwrap_or(if args.quick { 5 } else { 30 });
        let rows = metasurf_gpu::bench::run_fluid(&ctx, &atoms, 10, steps, log)
            .context("running the fluid benchmark")?;
        if let Some(path) = &args.save_json {
            output::write_file(path, serde_json::to_string_pretty(&rows)?)?;
        }
        return write_report(&args, &rows, || {
            metasurf_gpu::bench::fluid_markdown(&ctx.describe(), &rows)
        });
    }
    if args.render {
        let particles = args.particles.clone().unwrap_or_else(|| vec![1 << 20]);
        let m = args.atoms.as_ref().and_then(|a| a.first().copied()).unwrap_or(100_000);
        let size = if args.quick { (320, 180) } else { (1920, 1080) };
        check_mc_res(args.mc_res.as_deref().unwrap_or_default())?;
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
            log,
        )
        .context("running the render benchmark")?;
        return write_report(&args, &rows, || {
            metasurf_gpu::bench::render_markdown(&ctx.describe(), &rows)
        });
    }
    let report = metasurf_gpu::bench::run(&ctx, &cfg, log).context("running the benchmark")?;
    if let Some(path) = &args.save_json {
        output::write_file(path, serde_json::to_string_pretty(&report)?)?;
    }
    write_report(&args, &report, || metasurf_gpu::bench::markdown(&report))
}

/// The report as JSON (`--json`) or as the Markdown that `markdown` makes, to `-o` or standard
/// output.
fn write_report<T: Serialize>(
    args: &BenchArgs,
    report: &T,
    markdown: impl FnOnce() -> String,
) -> Result<()> {
    let text = if args.json { serde_json::to_string_pretty(report)? + "\n" } else { markdown() };
    output::write_or_print(args.output.as_deref(), &text)
}
