//! `metasurf bench --render`: the renderers timed side by side over the bench ball.

use super::scenes::{ball, sphere_particles};
use super::stats::median_p95;
use crate::compare::flip_mean;
use crate::device::context::GpuContext;
use crate::error::GpuError;
use crate::surface::{GpuOptions, GpuSurfaceParticles};
use glam::DVec3;
use serde::Serialize;

/// One render timing: method, image size, particles, median and p95 GPU ms per pass and in all,
/// and the image's FLIP against the ray tracer's.
#[derive(Debug, Clone, Serialize)]
pub struct RenderRow {
    pub method: String,
    pub width: u32,
    pub height: u32,
    pub particles: u32,
    pub atoms: u32,
    pub passes: Vec<(String, f64, f64)>,
    pub total_median_ms: f64,
    pub total_p95_ms: f64,
    /// Mean FLIP of the image against the ray-traced one (0 for the ray tracer itself).
    pub flip_mean: f32,
    /// Marching cubes: triangles drawn.
    pub triangles: Option<u32>,
    /// Points: the median GPU time of one surface-particle step (all passes) at this N.
    pub step_median_ms: Option<f64>,
}

/// Render timings over the [`ball`] scene: N particles settled for `warmup` steps, then `reps`
/// renders of each method at `width`×`height` (the points by each splat back end, marching
/// cubes at each of `mc_res`, the ray tracer), the camera framing the ball; each image's FLIP
/// against the ray-traced one; and the surface step's own GPU time, which the points pay every
/// frame and the other methods do not.
#[allow(clippy::too_many_arguments)]
pub fn run_render(
    ctx: &GpuContext,
    particles: &[u32],
    m: u32,
    (width, height): (u32, u32),
    mc_res: &[u32],
    warmup: u32,
    reps: u32,
    mut progress: impl FnMut(&str),
) -> Result<Vec<RenderRow>, GpuError> {
    use crate::render::{Camera, Method, RenderFlags, Renderer, SplatBackend};
    let (atoms, field) = ball(m);
    let mut rows = Vec::new();
    for &n in particles {
        let (pos, params) = sphere_particles(&atoms, &field, n);
        let opts = GpuOptions { timing: true, ..GpuOptions::default() };
        let mut gpu = GpuSurfaceParticles::new(ctx, &params, &field, &pos, &atoms, 1, opts)?;
        let mut steps = Vec::new();
        for k in 0..warmup {
            gpu.step(1.0 / 60.0)?;
            if k >= 2 && !gpu.last_times.is_empty() {
                steps.push(gpu.last_times.iter().map(|t| t.1).sum::<f64>());
            }
        }
        let step_ms = (!steps.is_empty()).then(|| median_p95(steps).0);
        let (lo, hi) = atoms.bounds().unwrap_or((DVec3::ZERO, DVec3::ONE));
        let cam = Camera::framing(lo, hi);
        let mut r = Renderer::new(ctx, &gpu, width, height)?;
        let truth = r.render(&gpu, &cam, Method::Raytrace, RenderFlags::empty())?;
        let mut runs: Vec<(String, Method, SplatBackend, bool)> = SplatBackend::ALL
            .iter()
            .map(|&b| (format!("points ({})", b.name()), Method::Points, b, false))
            .collect();
        runs.push((
            "points (tiled, field normals)".into(),
            Method::Points,
            SplatBackend::Tiled,
            true,
        ));
        runs.extend(
            mc_res
                .iter()
                .map(|&res| (Method::Mc(res).label(), Method::Mc(res), SplatBackend::Tiled, false)),
        );
        runs.push(("raytrace".into(), Method::Raytrace, SplatBackend::Tiled, false));
        for (label, method, backend, field_normals) in runs {
            r.backend = backend;
            r.field_normals = field_normals;
            let mut per: Vec<(&'static str, Vec<f64>)> = Vec::new();
            let mut totals = Vec::new();
            let mut flip = 0.0;
            for k in 0..reps + 2 {
                let img = r.render(&gpu, &cam, method, RenderFlags::empty())?;
                if k == 0 {
                    flip = flip_mean(&truth, &img)?;
                }
                if k < 2 {
                    continue;
                }
                totals.push(r.last_times.iter().map(|t| t.1).sum::<f64>());
                for &(name, ms) in &r.last_times {
                    match per.iter_mut().find(|(p, _)| *p == name) {
                        Some(e) => e.1.push(ms),
                        None => per.push((name, vec![ms])),
                    }
                }
            }
            let (total_median_ms, total_p95_ms) = median_p95(totals);
            let row = RenderRow {
                method: label,
                width,
                height,
                particles: n,
                atoms: atoms.len() as u32,
                passes: per
                    .into_iter()
                    .map(|(name, v)| {
                        let (a, b) = median_p95(v);
                        (name.to_string(), a, b)
                    })
                    .collect(),
                total_median_ms,
                total_p95_ms,
                flip_mean: flip,
                triangles: matches!(method, Method::Mc(_)).then_some(r.last_triangles),
                step_median_ms: (method == Method::Points).then_some(step_ms).flatten(),
            };
            progress(&format!(
                "render {} N {n} at {width}x{height}: {:.3} ms, FLIP {:.4}",
                row.method, row.total_median_ms, row.flip_mean
            ));
            rows.push(row);
        }
    }
    Ok(rows)
}
