//! `metasurf bench --fluid`: the GPU fluid (position-based fluids, [`crate::fluid`]) per pass, at
//! each atom count, on a dam break that is collapsing while it is timed, each substep as long as
//! the CFL number asks ([`cfl_substep`]), as the live scenes take them.
//!
//! How it works: a block of atoms on the rest lattice (spacing 0.02 m; 1 : 2 : 1) stands at one
//! end of a box four blocks long. After `warmup` substeps, each of `steps` substeps is recorded
//! alone with timestamps (its passes' GPU times, passes of one name summed: `fluid.lambda` is
//! all iterations' λ passes, and the span from the first's start to the last's end); then `steps`
//! substeps in one submission give the wall time per substep, submission and wait included, and
//! the GPU's span; then `steps` substeps again, each alone between two timestamps. A frame is the
//! substeps of 1/60 s at the median substep.

use crate::device::context::GpuContext;
use crate::device::timing::PassTimer;
use crate::error::GpuError;
use crate::fluid::GpuFluid;
use glam::DVec3;
use metasurf_core::atoms::Atoms;
use metasurf_core::source::pbf::{PbfFluid, PbfParams};
use metasurf_core::source::sph::{Container, SphParams};
use serde::Serialize;
use std::time::Instant;

use super::stats::median_p95;

#[derive(Debug, Clone, Serialize)]
pub struct FluidRow {
    pub atoms: u32,
    pub iterations: u32,
    /// The substeps' length (the CFL number's, [`cfl_substep`]): median, and fewest and most
    /// seconds.
    pub substep_s: f64,
    pub substep_range_s: (f64, f64),
    /// The fluid's simulated seconds at the end, and the most neighbours an atom had then.
    pub seconds: f64,
    pub most_neighbours: u32,
    /// GPU time of one substep (sum of its passes), median and p95.
    pub substep_median_ms: f64,
    pub substep_p95_ms: f64,
    /// Median GPU ms per pass name.
    pub passes: Vec<(String, f64)>,
    /// Substeps of a 1/60 s frame at the median length, and their GPU time (substeps × the
    /// median).
    pub frame_substeps: u32,
    pub frame_ms: f64,
    /// Wall time per substep of `steps` substeps in one submission (record, submit, wait).
    pub wall_ms_per_substep: f64,
    /// Of that wall time, the CPU's per substep: recording the passes (and finishing the
    /// command buffer), and submitting it. The GPU waits for the recording's end.
    pub record_ms_per_substep: f64,
    pub submit_ms_per_substep: f64,
    /// GPU ms per substep of those `steps` substeps in one submission, from a timestamp before
    /// the first and one after the last (no pass of its own per stage): what a substep costs
    /// the GPU where nothing else is timed (0 without timestamp queries).
    pub span_ms_per_substep: f64,
    /// Median GPU ms from the first timed pass's beginning to the last one's end of a substep
    /// recorded alone: the passes' sum and the gaps between them.
    pub timed_span_ms: f64,
    /// Median GPU ms of a substep submitted alone (untimed passes, between two timestamps)
    /// after the one submission: at the state of the flow that it reached.
    pub alone_after_ms: f64,
}

/// The benchmark's dam break with about `m` atoms.
pub fn dam_break(m: u32) -> PbfFluid {
    let d = 0.02;
    let n = ((m as f64 / 2.0).cbrt().round() as usize).max(2);
    let w = n as f64 * d;
    let container = Container::Box { min: [0.0; 3], max: [4.0 * w, 2.5 * w, w] };
    let atoms = Atoms::lattice([n, 2 * n, n], d);
    PbfFluid::new(SphParams::water(d), PbfParams::default(), container, atoms)
}

/// The substep that the CFL number gives the fluid now (`PbfParams::substeps_for` over 1/60 s
/// at the largest velocity since the last call, read back, grown by 10 % and g/60 as
/// `LiveScene` grows it), set for the next substeps; returns its length. With fixed 1/120 s
/// substeps a dam break of 1M atoms packed atoms to 25× the rest density by 0.15 s and a
/// substep's cost grew with its neighbour lists (2.7 ms at 0.1–0.33 s, 5.4 ms at 0.6–0.8 s on
/// an H100, 2026-12-23): the figures timed a fluid that no scene runs.
fn cfl_substep(fluid: &mut GpuFluid, device: &wgpu::Device, queue: &wgpu::Queue, g: f64) -> f64 {
    let frame = 1.0 / 60.0;
    fluid.request_top_speed(device, queue, device.create_command_encoder(&Default::default()));
    let v = fluid.top_speed(device, true).map_or(0.0, |s| s.velocity);
    let sub = frame / f64::from(fluid.substeps_for(frame, 1.1 * v + g * frame));
    fluid.set_substep(queue, sub);
    sub
}

/// Times the fluid at each atom count, each substep as long as the CFL number asks
/// ([`cfl_substep`]).
pub fn run_fluid(
    ctx: &GpuContext,
    atoms: &[u32],
    warmup: u32,
    steps: u32,
    mut progress: impl FnMut(&str),
) -> Result<Vec<FluidRow>, GpuError> {
    let (device, queue) = (&ctx.device, &ctx.queue);
    let mut rows = Vec::new();
    for &m in atoms {
        let cpu = dam_break(m);
        let g = DVec3::from_array(cpu.params.gravity).length();
        let mut fluid = GpuFluid::new(device, &cpu)?;
        let mut quiet = PassTimer::new(device, queue, false, 0);
        let one_substep = |fluid: &mut GpuFluid, timer: &mut PassTimer| {
            let mut enc = device.create_command_encoder(&Default::default());
            fluid.encode_substep(&mut enc, timer);
            timer.resolve(&mut enc);
            queue.submit([enc.finish()]);
        };
        let mut subs = Vec::new();
        for _ in 0..warmup {
            subs.push(cfl_substep(&mut fluid, device, queue, g));
            one_substep(&mut fluid, &mut quiet);
        }
        let mut timer = PassTimer::new(device, queue, ctx.timestamps, 64);
        let mut per_pass: Vec<(&'static str, Vec<f64>)> = Vec::new();
        let (mut totals, mut spans) = (Vec::new(), Vec::new());
        for _ in 0..steps {
            subs.push(cfl_substep(&mut fluid, device, queue, g));
            timer.begin();
            one_substep(&mut fluid, &mut timer);
            let (times, span) = timer.read_with_span(device, queue)?;
            totals.push(times.iter().map(|t| t.1).sum::<f64>());
            spans.push(span);
            for (name, ms) in times {
                match per_pass.iter_mut().find(|(p, _)| *p == name) {
                    Some(e) => e.1.push(ms),
                    None => per_pass.push((name, vec![ms])),
                }
            }
        }
        // The one submission keeps the substep that the CFL number gives at its start.
        let batch = cfl_substep(&mut fluid, device, queue, g);
        subs.extend((0..steps).map(|_| batch));
        let mut span = PassTimer::new(device, queue, ctx.timestamps, 2);
        let t0 = Instant::now();
        let mut enc = device.create_command_encoder(&Default::default());
        span.begin();
        mark(&mut span, &mut enc);
        for _ in 0..steps {
            fluid.encode_substep(&mut enc, &mut quiet);
        }
        quiet.end_pass();
        mark(&mut span, &mut enc);
        span.resolve(&mut enc);
        let commands = enc.finish();
        let recorded = t0.elapsed();
        queue.submit([commands]);
        let submitted = t0.elapsed();
        device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::readback("the queue", e))?;
        let per = |d: std::time::Duration| d.as_secs_f64() * 1e3 / steps.max(1) as f64;
        let wall = per(t0.elapsed());
        let (median, p95) = median_p95(totals);
        let timed_span = median_p95(spans).0;
        let span_ms_per_substep = span.read_with_span(device, queue)?.1 / steps.max(1) as f64;
        // Then each substep alone again, between two timestamps: the same as the timed
        // substeps, at the state of the flow that the one submission reached.
        let mut alone = Vec::new();
        for _ in 0..steps {
            subs.push(cfl_substep(&mut fluid, device, queue, g));
            let mut enc = device.create_command_encoder(&Default::default());
            span.begin();
            mark(&mut span, &mut enc);
            fluid.encode_substep(&mut enc, &mut quiet);
            quiet.end_pass();
            mark(&mut span, &mut enc);
            span.resolve(&mut enc);
            queue.submit([enc.finish()]);
            alone.push(span.read_with_span(device, queue)?.1);
        }
        let sub = median_p95(subs.clone()).0;
        let sub_range =
            subs.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
        let frame_substeps = (1.0 / 60.0 / sub).round().max(1.0) as u32;
        let most = fluid.most_neighbours(device, queue)?;
        let row = FluidRow {
            atoms: fluid.m,
            iterations: fluid.pbf.iterations,
            substep_s: sub,
            substep_range_s: sub_range,
            seconds: subs.iter().sum(),
            most_neighbours: most,
            substep_median_ms: median,
            substep_p95_ms: p95,
            passes: per_pass.into_iter().map(|(n, v)| (n.to_string(), median_p95(v).0)).collect(),
            frame_substeps,
            frame_ms: median * frame_substeps as f64,
            wall_ms_per_substep: wall,
            record_ms_per_substep: per(recorded),
            submit_ms_per_substep: per(submitted - recorded),
            span_ms_per_substep,
            timed_span_ms: timed_span,
            alone_after_ms: median_p95(alone).0,
        };
        progress(&format!(
            "fluid M={} substep {:.3} ms (p95 {:.3}), in one submission {:.3} ms of GPU, wall {:.3} ms (recording {:.3}, submit {:.3})",
            row.atoms,
            row.substep_median_ms,
            row.substep_p95_ms,
            row.span_ms_per_substep,
            row.wall_ms_per_substep,
            row.record_ms_per_substep,
            row.submit_ms_per_substep
        ));
        rows.push(row);
    }
    Ok(rows)
}

pub fn fluid_markdown(adapter: &str, rows: &[FluidRow]) -> String {
    let mut s = format!(
        "adapter: {adapter}\n\n| atoms | iterations | substep [s] (CFL), median (fewest–most) | simulated s at the end | most neighbours then | GPU ms per substep, median (a pass per stage, timed) | p95 | its first pass's start to its last's end | GPU ms per substep, one submission | then alone, untimed passes | wall ms per substep | of it recording, submit (CPU ms) | substeps per 1/60 s | GPU ms per 1/60 s | passes (median ms) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    );
    for r in rows {
        let passes: Vec<String> = r.passes.iter().map(|(n, m)| format!("{n} {m:.3}")).collect();
        s.push_str(&format!(
            "| {} | {} | {:.5} ({:.5}–{:.5}) | {:.3} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3}, {:.3} | {} | {:.3} | {} |\n",
            r.atoms,
            r.iterations,
            r.substep_s,
            r.substep_range_s.0,
            r.substep_range_s.1,
            r.seconds,
            r.most_neighbours,
            r.substep_median_ms,
            r.substep_p95_ms,
            r.timed_span_ms,
            r.span_ms_per_substep,
            r.alone_after_ms,
            r.wall_ms_per_substep,
            r.record_ms_per_substep,
            r.submit_ms_per_substep,
            r.frame_substeps,
            r.frame_ms,
            passes.join(", ")
        ));
    }
    if rows.iter().all(|r| r.substep_median_ms == 0.0) {
        s.push_str("\nThis adapter has no timestamp queries: no GPU times.\n");
    }
    s
}

/// One live-frame timing: a scene all on the GPU, one 1/60 s frame at a time.
#[derive(Debug, Clone, Serialize)]
pub struct LiveRow {
    pub scene: String,
    pub atoms: u32,
    /// Surface particles at the end of the timed frames.
    pub particles: u32,
    pub width: u32,
    pub height: u32,
    /// Fluid substeps per 1/60 s frame over the timed frames (fewest, most): the CFL number
    /// sets them at the atoms' speed (`LiveScene::substeps`).
    pub substeps: (u32, u32),
    /// Wall ms of a frame's simulation (fluid substeps, surface steps, fate pass), waited for:
    /// median and p95.
    pub step_median_ms: f64,
    pub step_p95_ms: f64,
    /// Wall ms of a whole frame: the simulation, then the render (points, tiled splats, field
    /// normals) and the image read back to the CPU: median and p95.
    pub frame_median_ms: f64,
    pub frame_p95_ms: f64,
    /// Whether the surface substeps beyond a step's first were tracking substeps
    /// (`SurfaceParams::tracking_substeps`) or whole steps.
    pub tracking: bool,
    /// Surface steps per fluid substep over the timed frames (fewest, most): the atoms' speed
    /// sets them (`LiveScene::surface_substeps`).
    pub surface_substeps: (u32, u32),
    /// Which atoms' speed set them (`LiveScene::substep_speed`).
    pub substep_speed: crate::live::SubstepSpeed,
    /// The largest speeds read back over the timed frames, of every atom and of the dense
    /// atoms (m/s; `GpuFluid::top_speed`).
    pub top_speeds: (f64, f64),
    /// GPU ms of the last render's passes.
    pub render_passes: Vec<(String, f64)>,
    /// Wall ms per frame of each phase of the simulation, timed in further frames that wait
    /// after every phase (`LiveScene::step_with`; fluid and surface summed over the substeps):
    /// medians, in [`crate::live::LivePhase::ALL`]'s order.
    pub phases: Vec<(String, f64)>,
}

/// Times `frames` live frames of 1/60 s of `scene` (after `warmup` frames), rendered at
/// `width` × `height` from the scene's camera.
pub fn run_live(
    ctx: &GpuContext,
    mut scene: metasurf_core::scene::Scene,
    substep_speed: crate::live::SubstepSpeed,
    (width, height): (u32, u32),
    warmup: u32,
    frames: u32,
    mut progress: impl FnMut(&str),
) -> Result<LiveRow, GpuError> {
    use crate::live::{LivePhase, LiveScene};
    use crate::render::{Camera, Method, RenderFlags, Renderer};
    scene.dt = 1.0 / 60.0;
    let name = scene.name.clone();
    let tracking = scene.surface.tracking_substeps;
    let cam = scene.camera.clone().map(|c| Camera {
        eye: DVec3::from(c.eye),
        target: DVec3::from(c.target),
        fov_y_deg: c.fov_y_degrees,
    });
    let opts = crate::surface::GpuOptions::default();
    let mut live = LiveScene::new(ctx, scene, opts)?;
    live.substep_speed = substep_speed;
    let cam = match cam {
        Some(c) => c,
        None => {
            let (lo, hi) = live.atoms()?.bounds().unwrap_or((DVec3::ZERO, DVec3::ONE));
            Camera::framing(lo, hi)
        }
    };
    let mut renderer = Renderer::new(ctx, &live.surface, width, height)?;
    // As `render` draws by default: the tiled splats shaded by the field's normals.
    renderer.field_normals = true;
    for _ in 0..warmup {
        live.step()?;
        renderer.render(&live.surface, &cam, Method::Points, RenderFlags::empty())?;
    }
    let (mut step, mut frame) = (Vec::new(), Vec::new());
    let mut surface_substeps = (u32::MAX, 0);
    let mut top_speeds = (0.0f64, 0.0f64);
    let mut substeps = (u32::MAX, 0);
    for _ in 0..frames {
        let t0 = Instant::now();
        live.step()?;
        let ks = live.last_surface_substeps;
        let kf = live.last_fluid_substeps;
        substeps = (substeps.0.min(kf), substeps.1.max(kf));
        surface_substeps = (surface_substeps.0.min(ks), surface_substeps.1.max(ks));
        let v = live.speeds;
        top_speeds = (top_speeds.0.max(v.all), top_speeds.1.max(v.dense));
        live.surface.wait()?;
        let t1 = Instant::now();
        renderer.render(&live.surface, &cam, Method::Points, RenderFlags::empty())?;
        step.push((t1 - t0).as_secs_f64() * 1e3);
        frame.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    // The phases one by one: a wait after each (so these frames are slower than the above).
    let mut phases: Vec<Vec<f64>> = vec![Vec::new(); LivePhase::ALL.len()];
    for _ in 0..frames {
        let mut sums = vec![0.0; LivePhase::ALL.len()];
        let mut t = Instant::now();
        live.step_with(|l, phase| {
            l.surface.wait()?;
            sums[phase as usize] += t.elapsed().as_secs_f64() * 1e3;
            t = Instant::now();
            Ok(())
        })?;
        for (v, s) in phases.iter_mut().zip(sums) {
            v.push(s);
        }
    }
    let phases = LivePhase::ALL
        .iter()
        .zip(phases)
        .map(|(p, v)| (p.name().to_string(), median_p95(v).0))
        .collect();
    let (step_median_ms, step_p95_ms) = median_p95(step);
    let (frame_median_ms, frame_p95_ms) = median_p95(frame);
    let row = LiveRow {
        scene: name,
        atoms: live.fluid.m,
        particles: live.surface.count()?,
        width,
        height,
        substeps,
        tracking,
        surface_substeps,
        substep_speed,
        top_speeds,
        step_median_ms,
        step_p95_ms,
        frame_median_ms,
        frame_p95_ms,
        render_passes: renderer.last_times.iter().map(|(n, ms)| (n.to_string(), *ms)).collect(),
        phases,
    };
    progress(&format!(
        "live {}: {} atoms, {} particles: simulation {:.3} ms, frame {:.3} ms (wall, median)",
        row.scene, row.atoms, row.particles, row.step_median_ms, row.frame_median_ms
    ));
    Ok(row)
}

pub fn live_markdown(adapter: &str, rows: &[LiveRow]) -> String {
    let mut s = format!(
        "adapter: {adapter}\n\n| scene | atoms | surface particles | image | substeps per 1/60 s | surface steps per substep | set by the speed of | largest speeds, all atoms / dense (m/s) | beyond the first | simulation wall ms, median | p95 | frame wall ms (simulation + render + read-back), median | p95 | simulation phases, waited for one by one (wall ms per frame) | render passes (GPU ms) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    );
    for r in rows {
        let passes: Vec<String> =
            r.render_passes.iter().map(|(n, m)| format!("{n} {m:.3}")).collect();
        let phases: Vec<String> = r.phases.iter().map(|(n, m)| format!("{n} {m:.3}")).collect();
        s.push_str(&format!(
            "| {} | {} | {} | {}x{} | {}–{} | {}–{} | {} | {:.2} / {:.2} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {} | {} |\n",
            r.scene,
            r.atoms,
            r.particles,
            r.width,
            r.height,
            r.substeps.0,
            r.substeps.1,
            r.surface_substeps.0,
            r.surface_substeps.1,
            match r.substep_speed {
                crate::live::SubstepSpeed::All => "every atom",
                crate::live::SubstepSpeed::Dense => "the dense atoms",
            },
            r.top_speeds.0,
            r.top_speeds.1,
            if r.tracking { "tracking" } else { "whole steps" },
            r.step_median_ms,
            r.step_p95_ms,
            r.frame_median_ms,
            r.frame_p95_ms,
            phases.join(", "),
            passes.join(", ")
        ));
    }
    s
}

/// A timestamp on `enc` where it stands (an empty timed pass of `span`, a [`PassTimer`] of two
/// pairs): one before some work and one after give its GPU span
/// ([`PassTimer::read_with_span`]).
fn mark(span: &mut PassTimer, enc: &mut wgpu::CommandEncoder) {
    span.compute_pass(enc, "span");
    span.end_pass();
}
