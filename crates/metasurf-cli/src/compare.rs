//! `metasurf compare`: one scene by every method from the same view, each scored against the
//! ray-traced exact field (FLIP, PSNR, holes) with its GPU time, and one picture of them all.
//!
//! How it works: the scene is stepped on the GPU through `--warmup` (a `pbf` scene live, its
//! fluid on the GPU too, as `render` steps it: `args::GpuScene`), then rendered once per
//! method: the points by every splat back end (the ones not chosen by `--splats` give table rows
//! only), marching cubes at each `--mc-res`, and the ray tracer, whose image and coverage mask
//! are the reference. The picture has the images in a row with each one's FLIP error map below.

use crate::args::{check_mc_res, gpu_scene, parse_size, GpuScene, LookArgs, SourceArgs};
use crate::output;
use anyhow::{bail, Context, Result};
use clap::Args;
use metasurf_gpu::GpuOptions;
use serde::Serialize;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct CompareArgs {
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
    /// Override the number of surface particles (the spacing scales to cover the same area).
    #[arg(long)]
    particles: Option<usize>,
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

pub fn run(args: CompareArgs, quiet: bool) -> Result<()> {
    use metasurf_gpu::compare::{flip_map, flip_mean, hole_fraction, psnr, Image};
    use metasurf_gpu::render::{Method, RenderFlags, Renderer, SplatBackend};
    const MASK: RenderFlags = RenderFlags::MASK;
    const PICTURE: RenderFlags = RenderFlags::empty();
    if !(args.warmup >= 0.0) {
        bail!("--warmup must be ≥ 0");
    }
    output::check_writable(&args.output)?;
    check_mc_res(&args.mc_res)?;
    let scene = args.source.load(args.particles)?;
    let label =
        if args.source.input.is_empty() { args.source.scene.clone() } else { scene.name.clone() };
    let warm = crate::args::steps_for(args.warmup, scene.dt, "--warmup")?;
    let (ctx, mut sim) = gpu_scene(scene, GpuOptions::default())?;
    let live = matches!(sim, GpuScene::Live(_));
    let bar = output::progress(warm, quiet);
    for _ in 0..warm {
        sim.step().context("GPU step")?;
        bar.inc(1);
    }
    bar.finish_and_clear();
    sim.prepare_render()?;
    let (w, h) = args.size;
    let cam = sim.camera((w, h));
    let surface = sim.surface();
    let mut r = Renderer::new(&ctx, surface, w, h)?;
    args.look.apply(&mut r, sim.scene());
    let gpu_ms = |r: &Renderer| {
        (!r.last_times.is_empty()).then(|| r.last_times.iter().map(|(_, ms)| ms).sum::<f64>())
    };
    let truth_mask = r.render(surface, &cam, Method::Raytrace, MASK)?;
    let truth = r.render(surface, &cam, Method::Raytrace, PICTURE)?;
    let truth_ms = gpu_ms(&r);
    // One method's row, scored against the ray-traced image, and its image.
    let measure = |r: &mut Renderer, m: Method| -> Result<(CompareRow, Image)> {
        let holes_pct = 100.0 * hole_fraction(&truth_mask, &r.render(surface, &cam, m, MASK)?)?;
        let img = r.render(surface, &cam, m, PICTURE)?;
        let method = match m {
            Method::Points if r.field_normals && r.backend == SplatBackend::Tiled => {
                format!("points ({}, field normals)", r.backend.name())
            }
            Method::Points => format!("points ({})", r.backend.name()),
            _ => m.label(),
        };
        let row = CompareRow {
            method,
            flip_mean: flip_mean(&truth, &img)?,
            psnr_db: psnr(&truth, &img),
            holes_pct,
            gpu_ms: gpu_ms(r),
        };
        Ok((row, img))
    };
    let mut rows = Vec::new();
    let (mut images, mut maps) = (Vec::new(), Vec::new());
    // The other splat back ends first: table rows only.
    for b in SplatBackend::ALL.into_iter().filter(|b| *b != args.look.splats) {
        r.backend = b;
        rows.push(measure(&mut r, Method::Points)?.0);
    }
    r.backend = args.look.splats;
    // The tiled points with the other normals (the splats' or the field's): a row too.
    if r.backend == SplatBackend::Tiled {
        r.field_normals = args.look.splat_normals;
        rows.push(measure(&mut r, Method::Points)?.0);
        r.field_normals = !args.look.splat_normals;
    }
    let mut methods = vec![Method::Points];
    methods.extend(args.mc_res.iter().map(|&res| Method::Mc(res)));
    // The rows from here on are the picture's panels, in order.
    let panels = rows.len();
    for m in methods {
        let (row, img) = measure(&mut r, m)?;
        rows.push(row);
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
    output::save_png(&side, &args.output)?;
    if args.json {
        let v = serde_json::json!({
            "scene": label, "size": [w, h], "device": ctx.describe(), "rows": rows,
            "image": args.output, "live": live,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "scene {} at {w}x{h} on {}{}; reference: the ray-traced exact field",
            label,
            ctx.describe(),
            if live { " (live: the fluid on the GPU)" } else { "" }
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
        let order: Vec<&str> = rows.iter().skip(panels).map(|r| r.method.as_str()).collect();
        println!(
            "wrote {} (top: {}; below each: its FLIP error against the ray-traced image)",
            args.output.display(),
            order.join(" | ")
        );
    }
    Ok(())
}
