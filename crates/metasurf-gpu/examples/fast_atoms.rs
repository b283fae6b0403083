//! Where the GPU fluid's fastest atoms are: steps a live scene frame by frame (1/60 s) and,
//! whenever an atom moved faster than a threshold over the last substep, prints the fastest
//! with their position, density and neighbour count (a diagnostic for the dam break at scale).
//!
//!     cargo run --release -p metasurf-gpu --example fast_atoms -- SCENE [STEPS] [M/S] [ATOMS] [DT]
use metasurf_core::scene::Scene;
use metasurf_gpu::live::LiveScene;
use metasurf_gpu::{AtomStructure, GpuContext, GpuOptions, NeighbourSearch};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let mut scene = Scene::load(args.get(1).map_or("dam-break-1m", |s| s))?;
    let frames: u32 = args.get(2).map_or(Ok(60), |s| s.parse())?;
    let threshold: f64 = args.get(3).map_or(Ok(8.0), |s| s.parse())?;
    // 0: the scene at its own size.
    let atoms: f64 = args.get(4).map_or(Ok(0.0), |s| s.parse())?;
    if atoms > 0.0 {
        scene = scene.coarsened(atoms).0;
    }
    scene.dt = args.get(5).map_or(Ok(1.0 / 60.0), |s| s.parse())?;
    let ctx = GpuContext::new()?;
    let o =
        GpuOptions { atoms: AtomStructure::Grid, neighbours: NeighbourSearch::Grid, timing: false };
    let Some(sph) = scene.sph.as_ref() else {
        return Err(format!("{}: not an [sph] scene", scene.name).into());
    };
    let rest = sph.fluid.rest_density;
    let (lo, hi) = match &sph.container {
        metasurf_core::source::sph::Container::Box { min, max } => (*min, *max),
        _ => ([f64::MIN; 3], [f64::MAX; 3]),
    };
    let mut live = LiveScene::new(&ctx, scene, o)?;
    println!("{} atoms, {} slots, box {lo:?}..{hi:?}", live.fluid.m, live.fluid.slots);
    let (d, q) = (&ctx.device, &ctx.queue);
    for f in 0..frames {
        live.step()?;
        let motion = live.fluid.read_motion(d, q)?;
        let (now, density, _) = live.fluid.read_in_gpu_order(d, q)?;
        let counts: Vec<u32> = metasurf_gpu::device::read_buffer(
            d,
            q,
            &live.fluid.nbr_count,
            live.fluid.m as usize,
            "counts",
        )?;
        let mut speed: Vec<(f64, usize)> = motion.vel.iter().map(|v| v.length()).zip(0..).collect();
        speed.sort_by(|a, b| b.0.total_cmp(&a.0));
        let q999 = speed[speed.len() / 1000].0;
        let above = speed.iter().take_while(|s| s.0 > threshold).count();
        let densest = density.iter().fold(0.0f64, |a, &b| a.max(b)) / rest;
        let full = counts.iter().filter(|&&c| c >= live.fluid.slots).count();
        println!(
            "frame {f} t {:.3}: top {:.2} m/s, 99.9th pct {q999:.2}, {above} above {threshold}, fluid substeps {}, surface steps/substep {}, densest {densest:.2} rho0, {full} atoms with full lists, speeds read {:?}",
            live.time, speed[0].0, live.last_fluid_substeps, live.last_surface_substeps, live.speeds
        );
        for &(v, i) in speed.iter().take(above.min(8)) {
            let p = now.pos[i];
            let wall = (0..3).map(|k| (p[k] - lo[k]).min(hi[k] - p[k])).fold(f64::MAX, f64::min);
            println!(
                "   {v:7.2} m/s at [{:.4} {:.4} {:.4}], wall {wall:.4}, rho/rho0 {:.3}, {} nbrs, v [{:.2} {:.2} {:.2}]",
                p.x, p.y, p.z, density[i] / rest, counts[i],
                motion.vel[i].x, motion.vel[i].y, motion.vel[i].z
            );
        }
    }
    Ok(())
}
