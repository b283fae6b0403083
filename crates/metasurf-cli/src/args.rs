//! What several subcommands share: where the atoms come from ([`SourceArgs`], flattened into
//! simulate, render and compare), how they are drawn ([`LookArgs`], render and compare), the value
//! parsers of the command line and the `--mc-res` check, and the setup that follows from them
//! (the scene on the GPU, the camera).
//!
//! How it works: each struct is a clap `Args` group that a subcommand's own argument struct
//! includes with `#[command(flatten)]`; the value parsers check a flag's text when clap reads it,
//! so a bad value stops with clap's usage message before anything runs.

use anyhow::{bail, Context, Result};
use clap::Args;
use metasurf_core::scene::{Scene, DEFAULT_SCENE};
use metasurf_core::surface::CountMode;
use metasurf_gpu::render::{Method, Renderer, SplatBackend};
pub use metasurf_gpu::sim::GpuScene;
use metasurf_gpu::{GpuContext, GpuOptions};
use std::path::{Path, PathBuf};

/// Where the atoms come from (simulate, render, compare): a scene, or particle files.
#[derive(Args, Debug)]
pub struct SourceArgs {
    /// A built-in scene name or a path to a scene TOML file.
    #[arg(long, default_value = DEFAULT_SCENE, conflicts_with = "input")]
    pub scene: String,
    /// Particle files, one per frame: legacy VTK (.vtk), VTK XML (.vtu) or BGEO (.bgeo, .bgeo.gz), as
    /// SPlisHSPlasH and partio write them, taken in the order of the number in their names. The
    /// field settings are derived from the data.
    #[arg(long, num_args = 1.., value_name = "FILE", help_heading = "Input files")]
    pub input: Vec<PathBuf>,
    /// Frames per second of the --input sequence.
    #[arg(long, default_value_t = 25.0, help_heading = "Input files")]
    pub fps: f64,
    /// h_a as a multiple of the input's atom spacing (of its first file: the median
    /// nearest-neighbour distance, or the spacing of the bulk's number density where that is
    /// larger, as in any frame of a disordered fluid).
    #[arg(long, default_value_t = 2.0, help_heading = "Input files")]
    pub smoothing: f64,
    /// How many surface particles there are: fixed (the chapter's, the count given for good) or
    /// area (they split, die and are seeded so that the count follows the surface's area at the
    /// starting spacing). Default: area for --input, the scene's own setting for a scene.
    #[arg(long, value_enum)]
    pub count_mode: Option<CountMode>,
    /// The most surface particles the area mode may grow to (default 4 × the starting count).
    #[arg(long)]
    pub budget: Option<usize>,
    /// Make an `[sph]` scene coarser to hold about this many atoms (never finer): the fluid's
    /// lattice spacing, h_a and the surface spacing grow by one factor f, the surface count
    /// shrinks by f², the container and the camera stay. For the scenes at scale on a machine
    /// without a large GPU.
    #[arg(long, value_name = "N", conflicts_with = "input")]
    pub fluid_atoms: Option<u64>,
    /// Make the surface substeps after each scene step's first tracking substeps: the
    /// constraint and the integration alone, D_rep decaying without a repulsion impulse
    /// (faster where the atoms are fast; less even on some sequences). Default: the scene's
    /// `tracking_substeps` (off), every substep a whole step.
    #[arg(long)]
    pub tracking_substeps: bool,
    /// The area mode's fate pass (splits, deaths, seeds) after a scene step only once this
    /// many seconds have passed since the last (default: the scene's `fate_interval`, 0:
    /// after every step). Cheaper at 1M particles; new surface waits up to this long.
    #[arg(long, value_name = "SECONDS")]
    pub fate_interval: Option<f64>,
}

impl SourceArgs {
    /// A built-in or TOML scene, or one made from particle files. `particles` overrides the
    /// number of surface particles (the spacing scales to cover the same area; 0 counts as 1).
    pub fn load(&self, particles: Option<usize>) -> Result<Scene> {
        if let Some(n) = particles {
            if !(1..=metasurf_core::scene::MAX_PARTICLES).contains(&n) {
                bail!(
                    "--particles must be within 1..{}, got {n}",
                    metasurf_core::scene::MAX_PARTICLES
                );
            }
        }
        let mut scene = if self.input.is_empty() {
            Scene::load(&self.scene).context("loading the scene")?
        } else {
            if !(1e-3..=1e6).contains(&self.fps) || !(0.1..=100.0).contains(&self.smoothing) {
                bail!(
                    "--fps must be within 0.001..1e6 and --smoothing within 0.1..100, got {:?} and {:?}",
                    self.fps,
                    self.smoothing
                );
            }
            let mut paths = self.input.clone();
            paths.sort_by_key(|p| natural_key(p));
            let scene =
                Scene::from_files(paths, self.fps, particles.unwrap_or(8192), self.smoothing)
                    .context("reading the input files")?;
            if !scene.units().is_identity() {
                eprintln!("{}", units_line(scene.units()));
            }
            scene
        };
        if let Some(atoms) = self.fluid_atoms {
            if scene.sph.is_none() {
                bail!("--fluid-atoms: the scene '{}' has no [sph] fluid to coarsen", scene.name);
            }
            if !(64..=100_000_000).contains(&atoms) {
                bail!("--fluid-atoms must be within 64..100000000, got {atoms}");
            }
            scene = scene.coarsened(atoms as f64).0;
        }
        if let Some(n) = particles {
            scene.surface = scene.surface.with_count(n);
        }
        if let Some(b) = self.budget {
            if b > metasurf_core::scene::MAX_PARTICLES {
                bail!("--budget must be at most {}, got {b}", metasurf_core::scene::MAX_PARTICLES);
            }
        }
        if let Some(mode) = self.count_mode {
            scene.surface.count_mode = mode;
        }
        if let Some(budget) = self.budget {
            scene.surface.budget = budget;
        }
        if self.tracking_substeps {
            scene.surface.tracking_substeps = true;
        }
        if let Some(t) = self.fate_interval {
            if !(0.0..=10.0).contains(&t) {
                bail!("--fate-interval must be within 0..10 seconds, got {t:?}");
            }
            scene.surface.fate_interval = t;
        }
        Ok(scene)
    }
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

/// How the points and the scenery are drawn (render, compare).
#[derive(Args, Debug)]
pub struct LookArgs {
    /// Splat back end of the points: tiled (compute, screen tiles in workgroup memory), atomic
    /// (compute, one thread per splat with global atomics) or raster (hardware quads and blending,
    /// the chapter's way).
    #[arg(long, value_enum, default_value_t = SplatBackend::Tiled)]
    pub splats: SplatBackend,
    /// Adaptive splat size: splats of particles with fewer neighbours than an even sampling grow
    /// by √(σ_even/σ), up to this factor, 1 to 4 (1: every splat has the spacing's radius).
    #[arg(long, default_value_t = 1.0, value_parser = parse_factor)]
    pub adaptive_size: f64,
    /// Leave out the scene's glass container.
    #[arg(long)]
    pub no_glass: bool,
    /// Shade the tiled points with the splats' blended normals (§7.6, the chapter's way) instead
    /// of the default: the exact field's normal where the pixel's ray meets F = iso near the front
    /// splat (a few field evaluations per covered pixel; the splats still decide coverage; not in
    /// the chapter). The atomic and raster back ends always blend the splats' normals. `compare`
    /// measures both.
    #[arg(long)]
    pub splat_normals: bool,
}

/// Which renderer draws (render, view).
#[derive(Args, Debug)]
pub struct MethodArgs {
    /// points (the chapter's splats, by --splats), raytrace (the exact field, ground truth) or
    /// mc (marching cubes of the field at --mc-res).
    #[arg(long, value_parser = ["points", "raytrace", "mc"], default_value = "points")]
    pub method: String,
    /// Marching-cubes cells along the longest axis of the atoms' bounds.
    #[arg(long, default_value_t = 128, value_parser = clap::value_parser!(u32).range(2..=1024))]
    pub mc_res: u32,
}

impl MethodArgs {
    pub fn method(&self) -> Method {
        match self.method.as_str() {
            "raytrace" => Method::Raytrace,
            "mc" => Method::Mc(self.mc_res),
            _ => Method::Points,
        }
    }
}

impl LookArgs {
    pub fn apply(&self, r: &mut Renderer, scene: &Scene) {
        r.glass = scene.glass.as_ref().filter(|_| !self.no_glass).map(Into::into);
        r.backend = self.splats;
        r.adaptive_size = self.adaptive_size;
        r.field_normals = !self.splat_normals;
    }
}

/// A scene on the GPU either way ([`metasurf_gpu::sim::GpuScene`]), with the context it runs
/// on.
pub fn gpu_scene(scene: Scene, options: GpuOptions) -> Result<(GpuContext, GpuScene)> {
    let ctx = GpuContext::new().context("opening the GPU")?;
    let sim = GpuScene::new(&ctx, scene, options).context("building the scene on the GPU")?;
    Ok((ctx, sim))
}

/// The marching-cubes resolutions of bench --render and compare, checked at run time.
/// The most scene steps one command runs (10⁶ simulated seconds at the default step).
pub const MAX_STEPS: u64 = 100_000_000;

/// The scene steps that `seconds` of simulated time take at `dt`, checked: a non-negative,
/// finite duration of at most [`MAX_STEPS`] steps (`what` names the flag in errors).
pub fn steps_for(seconds: f64, dt: f64, what: &str) -> Result<u64> {
    if !(seconds >= 0.0 && seconds.is_finite()) {
        bail!("{what} must be a non-negative number of seconds, got {seconds}");
    }
    check_steps((seconds / dt).round(), what)
}

/// A step count of at most [`MAX_STEPS`].
pub fn check_steps(steps: f64, what: &str) -> Result<u64> {
    if !(steps <= MAX_STEPS as f64) {
        bail!("{what}: {steps:e} steps is more than the {MAX_STEPS} one run may take");
    }
    Ok(steps as u64)
}

pub fn check_mc_res(res: &[u32]) -> Result<()> {
    if let Some(res) = res.iter().find(|r| !(2..=1024).contains(*r)) {
        bail!("--mc-res {res}: resolutions must be 2..1024");
    }
    Ok(())
}

/// A point `x,y,z` of three finite numbers.
pub fn parse_point(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>().map_err(|e| format!("'{t}': {e}")))
        .collect::<Result<_, _>>()?;
    match v[..] {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([x, y, z]),
        [_, _, _] => Err(format!("'{s}': every coordinate must be finite")),
        _ => Err(format!("'{s}': give three numbers x,y,z")),
    }
}

pub fn parse_factor(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(f) if (1.0..=4.0).contains(&f) => Ok(f),
        _ => Err(format!("'{s}': give a factor from 1 to 4")),
    }
}

pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| format!("'{s}' is not WxH"))?;
    let w: u32 = w.trim().parse().map_err(|_| format!("'{s}': bad width"))?;
    let h: u32 = h.trim().parse().map_err(|_| format!("'{s}': bad height"))?;
    if w == 0 || h == 0 || w > 8192 || h > 8192 {
        return Err(format!("'{s}': sizes must be 1..8192"));
    }
    Ok((w, h))
}

/// What a run says where the files' coordinates are mapped (`Units`, not the identity).
pub fn units_line(u: metasurf_core::scene::Units) -> String {
    format!(
        "the files' coordinates enter the scene as (x - origin) * scale, origin {:?}, scale {} (so that the GPU's f32 holds them); what the run reports and writes is in the files' units",
        u.origin, u.scale
    )
}
