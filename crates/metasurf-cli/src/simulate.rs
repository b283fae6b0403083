//! `metasurf simulate`: a scene run on the CPU reference (or the GPU solver with `--gpu`), with
//! the surface-quality metrics (adherence, holes, uniformity, ...) reported over simulated time.
//!
//! How it works: the scene is adjusted by the flags and stepped by the CPU reference or the GPU
//! stepper (one generic [`Run::drive`] for both); every
//! `--frame-interval` (and at the last step) the particles are measured into a [`Frame`], and
//! with `--export` written as PLY files beside `params.json`, which together suffice to recompute
//! the metrics independently. At the end the frames go to `-o` or standard output as a table or
//! one JSON [`Report`].

use crate::args::{check_steps, steps_for, GpuScene, SourceArgs};
use crate::output;
use anyhow::{bail, Context, Result};
use clap::Args;
use metasurf_core::atoms::hash::BuildStats;
use metasurf_core::atoms::AtomStructure;
use metasurf_core::atoms::Atoms;
use metasurf_core::formats::ply::{rows_vec2, write_ply};
use metasurf_core::quality::metrics::Metrics;
use metasurf_core::scene::{Scene, Units};
use metasurf_core::sim::{Simulation, StepTotals, SurfaceStepper};
use metasurf_core::surface::{FateStats, SurfaceParticles};
use metasurf_gpu::live::LiveScene;
use metasurf_gpu::{GpuOptions, NeighbourSearch};
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct SimulateArgs {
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
    /// Atom lookup of the CPU reference: inverted-hash (the chapter's; also "inverted"),
    /// traditional-hash (also "traditional"), grid or brute-force.
    #[arg(long, value_enum, help_heading = "Method")]
    lookup: Option<AtomStructure>,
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
    /// CPU and uploaded) or traditional-hash (brute-force is CPU only).
    #[arg(long, value_enum, default_value_t = AtomStructure::Grid, help_heading = "GPU")]
    atoms: AtomStructure,
    /// GPU neighbour search for σ and the repulsion force: grid (exact) or raster (the chapter's
    /// two-pass method, which loses hidden particles).
    #[arg(long, value_parser = ["grid", "raster"], default_value = "grid", help_heading = "GPU")]
    neighbours: String,
    /// Viewport of the raster neighbour search (pixels per side).
    #[arg(long, default_value_t = 1024, help_heading = "GPU")]
    raster_size: u32,
    /// Measure each GPU pass with timestamp queries and report the GPU time per step and per
    /// pass (costs a wait per step; needs an adapter with timestamps).
    #[arg(long, requires = "gpu", help_heading = "GPU")]
    timing: bool,
}

pub fn run(args: SimulateArgs, quiet: bool, verbose: bool) -> Result<()> {
    if args.particles == Some(0) {
        bail!("--particles must be at least 1");
    }
    if let Some(o) = &args.output {
        output::check_writable(o)?;
    }
    let mut scene = args.source.load(args.particles)?;
    if args.no_dispersion {
        scene.surface.dispersion = false;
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
        (Some(n), _) => check_steps(n as f64, "--steps")?,
        (None, Some(s)) => steps_for(s, scene.dt, "--seconds")?,
        (None, None) => match &scene.files {
            Some(f) => steps_for((f.paths.len() - 1) as f64 / f.fps, scene.dt, "the sequence")?,
            None => steps_for(3.0, scene.dt, "the default duration")?,
        },
    };
    let every = ((args.frame_interval / scene.dt).round() as u64).max(1);
    if let Some(dir) = &args.export {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let json = serde_json::to_string_pretty(&Params::of(&scene))?;
        output::write_file(&dir.join("params.json"), json)?;
    }
    if verbose {
        eprintln!("{}", serde_json::to_string_pretty(&Params::of(&scene))?);
    }
    let run = Run { args: &args, steps, every, quiet, verbose };
    if args.gpu {
        let neighbours = match args.neighbours.as_str() {
            "raster" => NeighbourSearch::Raster { size: args.raster_size.clamp(16, 8192) },
            _ => NeighbourSearch::Grid,
        };
        let options = GpuOptions { atoms: args.atoms, neighbours, timing: args.timing };
        let (ctx, sim) = crate::args::gpu_scene(scene, options)?;
        let device = format!("{} [{} / {}]", ctx.describe(), args.atoms.name(), neighbours.name());
        match sim {
            GpuScene::Uploaded(sim) => run.drive(*sim, &device),
            GpuScene::Live(live) => {
                if args.timing && !quiet {
                    eprintln!("--timing: no per-pass times for a scene whose fluid runs on the GPU; `metasurf bench --live --scene NAME` times its frames");
                }
                let params = live.scene.surface.clone();
                let mirror = SurfaceParticles::from_positions(params, Vec::new(), live.scene.seed);
                run.drive(LiveRun { live: *live, mirror }, &format!("{device}, fluid on the GPU"))
            }
        }
    } else {
        run.drive(Simulation::new(scene).context("building the scene")?, "cpu")
    }
}

/// What one run of `simulate` does, whichever stepper moves the particles.
struct Run<'a> {
    args: &'a SimulateArgs,
    steps: u64,
    every: u64,
    quiet: bool,
    verbose: bool,
}

impl Run<'_> {
    /// Steps `sim`, records a frame every `every` steps and at the end, and writes the report.
    fn drive<D: Driven>(&self, mut sim: D, device: &str) -> Result<()> {
        if self.verbose {
            eprintln!("surface particles on: {device}");
        }
        let bar = output::step_progress(self.steps, self.quiet);
        let mut frames = Vec::new();
        self.record(&mut sim, &mut frames)?;
        for s in 1..=self.steps {
            sim.try_step()?;
            if s % self.every == 0 || s == self.steps {
                self.record(&mut sim, &mut frames)?;
            }
            bar.inc(1);
        }
        bar.finish_and_clear();
        let mut out = output::writer(self.args.output.as_deref())?;
        let times = GpuTimes::of(&sim.pass_times(), self.steps);
        if self.args.json {
            let report = Report {
                scene: &sim.scene().name,
                device,
                atoms: sim.atom_count(),
                params: Params::of(sim.scene()),
                frames: &frames,
                gpu_ms: times,
            };
            serde_json::to_writer(&mut out, &report)?;
            writeln!(out)?;
        } else {
            writeln!(out, "surface particles on: {device}")?;
            print_table(&mut out, sim.scene(), sim.atom_count(), sim.last_hash(), &frames)?;
            if let Some(t) = times {
                writeln!(out, "GPU time per step {:.3} ms over {} steps:", t.per_step, t.steps)?;
                for (name, ms) in &t.per_pass {
                    writeln!(out, "  {name:<20} {ms:.4} ms")?;
                }
            }
        }
        out.flush().context("writing the output")?;
        Ok(())
    }

    /// Measures the current particles into a frame (and exports them with `--export`).
    fn record<D: Driven>(&self, sim: &mut D, frames: &mut Vec<Frame>) -> Result<()> {
        let mut metrics = sim.try_metrics()?;
        // Reported in the files' units (the rest are in units of h_a, or relative).
        let units = sim.scene().units();
        metrics.area = units.file_measure(metrics.area, 2);
        metrics.nn_mean = units.file_measure(metrics.nn_mean, 1);
        let totals = sim.totals()?;
        let hash = sim.last_hash();
        let sigma_even = sim.scene().surface.even_sigma();
        let fate = sim.fate_totals()?;
        let (t, step, filled, substeps) = sim.clock();
        let atoms = if self.args.export.is_some() { Some(sim.atoms()?) } else { None };
        let particles = sim.particles()?;
        let sigma_ratio =
            particles.sigma.iter().sum::<f64>() / (particles.len().max(1) as f64 * sigma_even);
        let frame = Frame {
            t,
            step,
            metrics,
            dispersed: totals.dispersed,
            rescued: totals.rescued,
            filled,
            substeps,
            sigma_ratio,
            fate,
            hash_build_ms: hash.map(|h| h.build_time.as_secs_f64() * 1e3),
            hash_pool_size: hash.map(|h| h.pool_size),
            hash_mean_bucket: hash.map(|h| h.mean_bucket_len),
        };
        if let (Some(dir), Some(atoms)) = (&self.args.export, &atoms) {
            export_frame(dir, frames.len(), particles, atoms, units)?;
        }
        frames.push(frame);
        Ok(())
    }
}

/// What `simulate` drives: the CPU or GPU [`Simulation`], or a scene all on the GPU.
trait Driven {
    fn scene(&self) -> &Scene;
    fn try_step(&mut self) -> Result<()>;
    fn try_metrics(&mut self) -> Result<Metrics>;
    fn totals(&mut self) -> Result<StepTotals>;
    fn fate_totals(&mut self) -> Result<FateStats>;
    /// (time, steps, particles moved by hole filling, surface substeps of the last step).
    fn clock(&self) -> (f64, u64, u64, u32);
    fn particles(&mut self) -> Result<&SurfaceParticles>;
    fn atoms(&self) -> Result<Atoms>;
    fn atom_count(&self) -> usize;
    fn last_hash(&self) -> Option<BuildStats>;
    fn pass_times(&self) -> Vec<(&'static str, f64)>;
}

impl<S: SurfaceStepper> Driven for Simulation<S>
where
    S::Error: std::error::Error + Send + Sync + 'static,
{
    fn scene(&self) -> &Scene {
        &self.scene
    }
    fn try_step(&mut self) -> Result<()> {
        Simulation::try_step(self).context("surface step")
    }
    fn try_metrics(&mut self) -> Result<Metrics> {
        Simulation::try_metrics(self).context("reading the particles")
    }
    fn totals(&mut self) -> Result<StepTotals> {
        self.stepper.totals().context("reading the counters")
    }
    fn fate_totals(&mut self) -> Result<FateStats> {
        self.stepper.fate_totals().context("reading the fate counters")
    }
    fn clock(&self) -> (f64, u64, u64, u32) {
        (self.time, self.steps, self.filled_total, self.last_substeps)
    }
    fn particles(&mut self) -> Result<&SurfaceParticles> {
        self.stepper.particles().context("reading the particles")
    }
    fn atoms(&self) -> Result<Atoms> {
        Ok(self.source.atoms().clone())
    }
    fn atom_count(&self) -> usize {
        self.source.atoms().len()
    }
    fn last_hash(&self) -> Option<BuildStats> {
        self.stepper.last_hash()
    }
    fn pass_times(&self) -> Vec<(&'static str, f64)> {
        self.stepper.pass_times()
    }
}

/// A live scene with a CPU copy of its particles, read back when a frame is recorded.
struct LiveRun {
    live: LiveScene,
    mirror: SurfaceParticles,
}

impl Driven for LiveRun {
    fn scene(&self) -> &Scene {
        &self.live.scene
    }
    fn try_step(&mut self) -> Result<()> {
        self.live.step().context("GPU step")
    }
    fn try_metrics(&mut self) -> Result<Metrics> {
        self.live.metrics().context("reading the particles and atoms")
    }
    fn totals(&mut self) -> Result<StepTotals> {
        let (_, total) = self.live.surface.counters().context("reading the counters")?;
        Ok(StepTotals { dispersed: total.dispersed as u64, rescued: total.rescued as u64 })
    }
    fn fate_totals(&mut self) -> Result<FateStats> {
        self.live.surface.fate_totals().context("reading the fate counters")
    }
    fn clock(&self) -> (f64, u64, u64, u32) {
        (self.live.time, self.live.steps, 0, self.live.last_fluid_substeps.max(1))
    }
    fn particles(&mut self) -> Result<&SurfaceParticles> {
        self.live.surface.read_state(&mut self.mirror).context("reading the particles")?;
        Ok(&self.mirror)
    }
    fn atoms(&self) -> Result<Atoms> {
        self.live.atoms().context("reading the atoms")
    }
    fn atom_count(&self) -> usize {
        self.live.fluid.m as usize
    }
    fn last_hash(&self) -> Option<BuildStats> {
        None
    }
    fn pass_times(&self) -> Vec<(&'static str, f64)> {
        Vec::new()
    }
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
        // In the files' units: σ (the exported density) and its threshold have the dimension
        // of s_p / h_p³, a length squared (see `Units`).
        let u = scene.units();
        Self {
            scene,
            h_a: u.file_measure(scene.field.h_a, 1),
            s_a: u.file_measure(scene.field.s_a, 3),
            iso: scene.field.iso,
            h_p: u.file_measure(s.h_p(), 1),
            s_p: u.file_measure(s.s_p(), 5),
            splat_radius: u.file_measure(s.splat_radius(), 1),
            dispersion_threshold: u.file_measure(s.dispersion_threshold(), 2),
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
    /// Surface substeps of the last step (more where the atoms are fast).
    substeps: u32,
    /// Mean σ over σ of the even sampling at the spacing (1 for an even sampling).
    sigma_ratio: f64,
    /// Births and deaths of the area count mode, summed over the run.
    fate: FateStats,
    /// Last atom-hash construction: time (ms), pool size, mean bucket length.
    hash_build_ms: Option<f64>,
    hash_pool_size: Option<usize>,
    hash_mean_bucket: Option<f64>,
}

/// GPU time per scene step (substeps, atom uploads' grid builds and the fate pass included), in
/// total and per pass, from `--timing`.
#[derive(Serialize)]
struct GpuTimes {
    steps: u64,
    per_step: f64,
    per_pass: Vec<(&'static str, f64)>,
}

impl GpuTimes {
    fn of(totals: &[(&'static str, f64)], steps: u64) -> Option<Self> {
        if totals.is_empty() || steps == 0 {
            return None;
        }
        let per_pass: Vec<_> = totals.iter().map(|&(n, ms)| (n, ms / steps as f64)).collect();
        Some(Self { steps, per_step: per_pass.iter().map(|p| p.1).sum(), per_pass })
    }
}

#[derive(Serialize)]
struct Report<'a> {
    scene: &'a str,
    /// "cpu", or the GPU adapter with the atom structure and neighbour search.
    device: &'a str,
    /// Fluid atoms (of the last frame, for file sequences whose count changes).
    atoms: usize,
    params: Params<'a>,
    frames: &'a [Frame],
    /// With --timing: GPU ms per scene step.
    gpu_ms: Option<GpuTimes>,
}

fn print_table(
    out: &mut impl Write,
    s: &Scene,
    atoms: usize,
    last_hash: Option<BuildStats>,
    frames: &[Frame],
) -> Result<()> {
    let u = s.units();
    writeln!(
        out,
        "scene {}: {} atoms, {} surface particles, h_a {}, h_p {}, splat radius {}, dispersion {}",
        s.name,
        atoms,
        s.surface.count,
        u.file_measure(s.field.h_a, 1),
        short(u.file_measure(s.surface.h_p(), 1)),
        short(u.file_measure(s.surface.splat_radius(), 1)),
        if s.surface.dispersion { "on" } else { "off" }
    )?;
    if !u.is_identity() {
        writeln!(out, "{}", crate::args::units_line(u))?;
    }
    writeln!(
        out,
        "{:>7} {:>7} {:>13} {:>13} {:>9} {:>18} {:>10} {:>9} {:>8} {:>11} {:>10} {:>9} {:>9}",
        "t [s]",
        "count",
        "adh rms [ha]",
        "adh max [ha]",
        "holes %",
        "bare/lag/thin %",
        "enclosed %",
        "holes@nn %",
        "nn cv",
        "off (in/out)",
        "dispersed",
        "rescued",
        "area"
    )?;
    for f in frames {
        let m = &f.metrics;
        writeln!(
            out,
            "{:>7.2} {:>7} {:>13.5} {:>13.5} {:>9.3} {:>18} {:>10.3} {:>9.3} {:>8.4} {:>11} {:>10} {:>9} {:>9}",
            f.t,
            m.count,
            m.adherence_rms,
            m.adherence_max,
            100.0 * m.hole_fraction,
            format!(
                "{:.2}/{:.2}/{:.2}",
                100.0 * m.holes_bare,
                100.0 * m.holes_lagging,
                100.0 * m.holes_thin
            ),
            100.0 * m.holes_enclosed,
            100.0 * m.hole_fraction_nn,
            m.uniformity_cv,
            format!("{} ({}/{})", m.off_surface, m.off_inside, m.off_outside),
            f.dispersed,
            f.rescued,
            short(m.area)
        )?;
    }
    if let Some(h) = last_hash {
        writeln!(
            out,
            "atom lookup {}: last build {:.2} ms, pool {} elements, {:.1} per occupied bucket",
            s.lookup.name(),
            h.build_time.as_secs_f64() * 1e3,
            h.pool_size,
            h.mean_bucket_len
        )?;
    }
    Ok(())
}

/// Writes frame `k`'s particles and atoms, in the files' units (`params.json` gives the
/// field's and the particles' constants in the same).
fn export_frame(
    dir: &Path,
    k: usize,
    surf: &SurfaceParticles,
    atoms: &Atoms,
    u: Units,
) -> Result<()> {
    let points =
        |p: &[glam::DVec3]| -> Vec<glam::DVec3> { p.iter().map(|&x| u.file_point(x)).collect() };
    let vectors =
        |v: &[glam::DVec3]| -> Vec<glam::DVec3> { v.iter().map(|&x| u.file_vector(x)).collect() };
    let sigma: Vec<f64> = surf.sigma.iter().map(|&s| u.file_measure(s, 2)).collect();
    let rows = rows_vec2(&points(&surf.pos), &surf.normal, Some(&sigma));
    let names = ["x", "y", "z", "nx", "ny", "nz", "density"];
    write_ply_file(&dir.join(format!("surface_{k:04}.ply")), &names, &rows)?;
    let rows = rows_vec2(&points(&atoms.pos), &vectors(&atoms.vel), None);
    let names = ["x", "y", "z", "vx", "vy", "vz"];
    write_ply_file(&dir.join(format!("atoms_{k:04}.ply")), &names, &rows)
}

/// One binary PLY file of `rows` with the columns `names`.
fn write_ply_file(path: &Path, names: &[&str], rows: &[Vec<f64>]) -> Result<()> {
    let file =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    write_ply(std::io::BufWriter::new(file), names, rows)
        .with_context(|| format!("writing {}", path.display()))
}

/// A length for the table: 4 decimals where that shows 3 digits or more, else 4 significant.
fn short(x: f64) -> String {
    if (0.01..1e6).contains(&x.abs()) {
        format!("{x:.4}")
    } else {
        format!("{x:.3e}")
    }
}
