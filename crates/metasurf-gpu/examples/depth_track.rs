//! How deep a live `pbf` scene's fluid is as it plays: steps the scene on the GPU and prints,
//! every `EVERY` seconds, `pbf::fluid_depth` of its atoms and the depth number
//! `substep · √(g H) / spacing` of the substep in place (a resting column held by four Jacobi
//! iterations erupts past about 1.16: `examples/column_depth.rs` of metasurf-core), with the
//! depth that the GPU measured (`fluid.depth`, which the substep follows once it leaves
//! `pbf::DEPTH_BAND` of the one it was set for).
//!
//!     cargo run --release -p metasurf-gpu --example depth_track -- SCENE ATOMS SECONDS EVERY
use metasurf_core::scene::Scene;
use metasurf_core::source::pbf::fluid_depth;
use metasurf_gpu::live::LiveScene;
use metasurf_gpu::{GpuContext, GpuOptions};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let mut scene = Scene::load(args.get(1).map_or("double-dam-break", |s| s))?;
    let atoms: f64 = args.get(2).map_or(Ok(40_000.0), |s| s.parse())?;
    if atoms > 0.0 {
        scene = scene.coarsened(atoms).0;
    }
    let seconds: f64 = args.get(3).map_or(Ok(1.2), |s| s.parse())?;
    let every: f64 = args.get(4).map_or(Ok(0.05), |s| s.parse())?;
    let sph = scene.sph.clone().ok_or("the scene has no [sph] fluid")?;
    let (spacing, g) = (sph.fluid.spacing, glam::DVec3::from(sph.fluid.gravity));
    let ctx = GpuContext::new()?;
    let mut live = LiveScene::new(&ctx, scene, GpuOptions::default())?;
    println!("spacing {spacing:.4} m, substep 1/{:.0} s", 1.0 / live.fluid.pbf.substep);
    let mut t = 0.0;
    while t <= seconds + 1e-9 {
        while live.time < t - 1e-9 {
            live.step()?;
        }
        let h = fluid_depth(&live.atoms()?.pos, g, spacing);
        let substep = live.fluid.pbf.substep;
        let number = substep * (g.length() * h).sqrt() / spacing;
        println!(
            "t {t:.2}: depth {h:.3} m (GPU {:.3}), substep 1/{:.0} s, depth number {number:.2}",
            live.speeds.depth,
            1.0 / substep
        );
        t += every;
    }
    Ok(())
}
