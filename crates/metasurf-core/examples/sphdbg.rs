use metasurf_core::atoms::Atoms;
use metasurf_core::sph::*;
use metasurf_core::DVec3;
fn main() {
    let args: Vec<f64> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let (k, mu, dtmax) = (args[0], args[1], args[2]);
    let mut pos = Vec::new();
    for i in 0..8 { for j in 0..8 { for l in 0..8 {
        pos.push(DVec3::new(i as f64, j as f64, l as f64) * 0.05 + DVec3::splat(0.025));
    }}}
    let vel: Vec<DVec3> = (0..pos.len()).map(|i| DVec3::new(((i*7919)%13) as f64 / 13.0 - 0.5, ((i*104729)%11) as f64 / 11.0 - 0.5, ((i*31)%7) as f64 / 7.0 - 0.5) * args[5]).collect();
    let p = SphParams { spacing: 0.05, smoothing: 2.0, rest_density: 1000.0, stiffness: k, viscosity: mu, artificial_viscosity: args[7],
        negative_pressure: args[6], gravity: [0.0, -args[3], 0.0], restitution: args[8], attractors: vec![] };
    let mut f = SphFluid::new(p, if args[4] > 0.0 { Container::Box { min: [0.0; 3], max: [0.4, 1.0, 0.4] } } else { Container::Open }, Atoms { pos, vel });
    for s in 0..400 {
        let n = (0.01f64 / dtmax).ceil() as usize;
        for _ in 0..n { f.step(0.01 / n as f64); }
        if s % 40 == 0 {
            let ke: f64 = f.atoms.vel.iter().map(|v| v.length_squared()).sum::<f64>() / f.atoms.len() as f64;
            let rho = f.density.iter().sum::<f64>() / f.density.len() as f64;
            println!("{s} ke {ke:.5} rho {rho:.1} substeps {}", f.substeps);
        }
    }
}
