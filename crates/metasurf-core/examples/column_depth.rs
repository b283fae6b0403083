//! Whether a column of fluid at rest erupts, by its depth and the substep: the evidence for
//! `PbfParams::depth_cfl` (`source/pbf.rs`). A lattice of W × N × W atoms at `spacing` stands in
//! a box twice as tall, under gravity, for 0.4 s (40 steps of 0.01 s, the CPU reference); for
//! each longest substep it prints the substep taken (0.01 s / ceil(0.01 s / longest)), its depth
//! number (substep · √(g H) / spacing, H = N spacings) and how far the top rose above where it
//! started, in spacings (tens: atoms thrown up; a spacing or two, the column a little less
//! compressed: it stood).
//!
//! `cargo run --release -p metasurf-core --example column_depth -- [W] [SPACING] [ITERATIONS] [N,N,..]`
//! (defaults 6, 0.01, 4, 40,60,87,110,133,180).
use metasurf_core::atoms::Atoms;
use metasurf_core::source::pbf::{PbfFluid, PbfParams};
use metasurf_core::source::sph::{Container, SphParams};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |k: usize, d: &str| args.get(k).cloned().unwrap_or_else(|| d.to_string());
    let w: usize = arg(1, "6").parse().expect("W");
    let dx: f64 = arg(2, "0.01").parse().expect("SPACING");
    let iterations: u32 = arg(3, "4").parse().expect("ITERATIONS");
    let depths: Vec<usize> =
        arg(4, "40,60,87,110,133,180").split(',').map(|s| s.parse().expect("N")).collect();
    let (dt, g) = (0.01, 9.81);
    println!("| N | substep | depth number | rise of the top (spacings) |\n|---|---|---|---|");
    for n in depths {
        let mut last = 0;
        for per_second in [120.0f64, 240.0, 360.0, 480.0, 600.0] {
            let k = (dt * per_second).ceil() as usize;
            if k == last {
                continue;
            }
            last = k;
            let sub = dt / k as f64;
            // The depth number off: the substep is the one asked for.
            let pbf =
                PbfParams { substep: sub, iterations, depth_cfl: 0.0, ..PbfParams::default() };
            let b = Container::Box {
                min: [0.0; 3],
                max: [w as f64 * dx, 2.0 * n as f64 * dx, w as f64 * dx],
            };
            let mut f = PbfFluid::new(SphParams::water(dx), pbf, b, Atoms::lattice([w, n, w], dx));
            let mut top: f64 = 0.0;
            for _ in 0..40 {
                f.step(dt);
                top = top.max(f.atoms.pos.iter().map(|p| p.y).fold(0.0, f64::max));
            }
            let rise = (top - (n as f64 - 0.5) * dx) / dx;
            let number = sub * (g * n as f64 * dx).sqrt() / dx;
            println!("| {n} | 1/{:.0} s | {number:.2} | {rise:+.1} |", 1.0 / sub);
        }
    }
}
