//! Where a live scene's surface is bare: steps a `pbf` scene to each requested time on the GPU
//! and prints, beside the metrics, what sets the uncovered reference points apart from the
//! covered ones: the atoms within h_a, |∇F| h_a / iso, the nearest particle (in spacings), the
//! particles within h_p, their σ against the even sampling's and those facing away (the far
//! side of a thin sheet), whether the point lies on a cavity inside the fluid (along its
//! outward normal the field rises above iso again within a metre: invisible from outside), the
//! height; and the fluid's density percentiles. A diagnostic for the holes of the scenes at
//! scale: at full size `dam-break-large` at 0.3 s (lavapipe, 2026-12-24) had 95 % of its bare
//! points on such cavities, 37 % of its whole isosurface. It also tallies what the CPU fate pass
//! would do with the particles within h_p of a bare point, against all of them.
//!
//!     cargo run --release -p metasurf-gpu --example hole_map -- SCENE ATOMS T1,T2,...
use glam::DVec3;
use metasurf_core::atoms::AtomIndex;
use metasurf_core::field::Field;
use metasurf_core::grid::PointGrid;
use metasurf_core::quality::isosurface::reference_samples;
use metasurf_core::quality::metrics::{enclosed, measure, uncovered, MetricSettings};
use metasurf_core::scene::Scene;
use metasurf_core::surface::fate::{child_of, particle_fate, Child, Fate};
use metasurf_core::surface::params::{StepConstants, FATE_CHILD_CLEARANCE};
use metasurf_core::surface::SurfaceParticles;
use metasurf_gpu::live::LiveScene;
use metasurf_gpu::{GpuContext, GpuOptions};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let mut scene = Scene::load(args.get(1).map_or("double-dam-break", |s| s))?;
    let atoms: f64 = args.get(2).map_or(Ok(50_000.0), |s| s.parse())?;
    if atoms > 0.0 {
        scene = scene.coarsened(atoms).0;
    }
    let times: Vec<f64> = args
        .get(3)
        .map_or("0.5,0.8", |s| s)
        .split(',')
        .map(|t| t.parse())
        .collect::<Result<_, _>>()?;
    let ctx = GpuContext::new()?;
    let mut live = LiveScene::new(&ctx, scene, GpuOptions::default())?;
    let (h_a, spacing) = (live.scene.field.h_a, live.scene.surface.spacing);
    let h_p = live.scene.surface.h_p();
    println!("h_a {h_a:.4}, spacing {spacing:.4}, h_p {h_p:.4}");
    for t in times {
        while live.time < t - 1e-9 {
            live.step()?;
        }
        let a = live.atoms()?;
        let (dev, q) = (live.surface.device().clone(), live.surface.queue().clone());
        let (_, mut rho) = live.fluid.read(&dev, &q)?;
        rho.sort_by(f64::total_cmp);
        let r0 = live.scene.sph.as_ref().map_or(1000.0, |s| s.fluid.rest_density);
        let pct = |f: f64| rho[((rho.len() - 1) as f64 * f) as usize] / r0;
        println!(
            "t {t:.2}: density / rest 1/10/50/90/99 % {:.3} {:.3} {:.3} {:.3} {:.3}, max {:.3}",
            pct(0.01),
            pct(0.1),
            pct(0.5),
            pct(0.9),
            pct(0.99),
            pct(1.0)
        );
        let mut s = SurfaceParticles::from_positions(live.scene.surface.clone(), Vec::new(), 0);
        live.surface.read_state(&mut s)?;
        let index = AtomIndex::build(&a, h_a, live.scene.lookup);
        let field = Field::new(live.scene.field, &index);
        let settings = MetricSettings::for_scene(&live.scene, 1);
        let m = measure(&field, &a, &s.pos, &settings);
        let refs = reference_samples(&field, &a, 0.25 * h_a, 20_000, 7);
        let bare = uncovered(&refs.points, &s.pos, live.scene.surface.splat_radius());
        let sigma_even = live.scene.surface.even_sigma();
        // Whether x lies on a cavity inside the fluid (`metrics::enclosed` within a metre).
        let enclosed = |x: DVec3| f64::from(u8::from(enclosed(&field, x, 1.0)));
        let describe = |x: DVec3| -> [f64; 8] {
            let near_atoms = a.pos.iter().filter(|p| (**p - x).length() < h_a).count() as f64;
            let (_, g) = field.value_grad(x);
            // The outward normal here, against the particles': those within h_p facing the
            // other way lie on the far side of a sheet thinner than h_p, and σ counts them.
            let n_here = -g.normalize_or_zero();
            let mut nearest = f64::INFINITY;
            let (mut within, mut sig, mut facing_away) = (0.0, 0.0, 0.0);
            for ((p, sg), n) in s.pos.iter().zip(&s.sigma).zip(&s.normal) {
                let d = (*p - x).length();
                nearest = nearest.min(d);
                if d < h_p {
                    within += 1.0;
                    sig += sg / sigma_even;
                    if n.dot(n_here) < 0.0 {
                        facing_away += 1.0;
                    }
                }
            }
            let sig = if within > 0.0 { sig / within } else { f64::NAN };
            [
                near_atoms,
                g.length() * h_a / live.scene.field.iso,
                nearest / spacing,
                within,
                sig,
                facing_away,
                enclosed(x),
                x.y,
            ]
        };
        // The 10/50/90 % quantiles of each column over a sample of `pts`, and the share of the
        // sample on a cavity (the `enclosed` column's mean), in %.
        let stats = |pts: &[DVec3]| -> (Vec<[f64; 3]>, f64) {
            let step = (pts.len() / 400).max(1);
            let rows: Vec<[f64; 8]> = pts.iter().step_by(step).map(|&x| describe(x)).collect();
            let enclosed_share =
                100.0 * rows.iter().map(|r| r[6]).sum::<f64>() / rows.len().max(1) as f64;
            let quantiles = (0..8)
                .map(|k| {
                    let mut v: Vec<f64> =
                        rows.iter().map(|r| r[k]).filter(|v| v.is_finite()).collect();
                    v.sort_by(f64::total_cmp);
                    let q = |f: f64| {
                        v.get(((v.len() as f64 - 1.0) * f) as usize).copied().unwrap_or(f64::NAN)
                    };
                    [q(0.1), q(0.5), q(0.9)]
                })
                .collect();
            (quantiles, enclosed_share)
        };
        println!(
            "t {t:.2}: {} particles, holes {:.3} % (thin {:.3} %), area {:.3}, {} bare of {} references",
            m.count,
            100.0 * m.hole_fraction,
            100.0 * m.holes_thin,
            m.area,
            bare.len(),
            refs.points.len()
        );
        let names = [
            "atoms within h_a",
            "|grad F| h_a / iso",
            "nearest particle [spacings]",
            "particles within h_p",
            "their sigma / even",
            "of them facing away",
            "enclosed (1: a cavity)",
            "y",
        ];
        // What the CPU fate pass would make of the particles within h_p of a bare point, against
        // all: stays, dies (dense, trapped), or splits, and then whether the child is crowded at
        // its start, fails its projection or is placed.
        let k = StepConstants::new(&s.params, &live.scene.field);
        let grid = PointGrid::build(&s.pos, h_p);
        let bare_grid = PointGrid::build(&bare, h_p);
        let dt = live.scene.dt;
        let fates: Vec<Fate> =
            (0..s.len()).map(|i| particle_fate(&s, &field, &k, sigma_even, i, dt)).collect();
        let living: Vec<bool> =
            fates.iter().map(|f| !matches!(f, Fate::DieDense | Fate::DieTrapped)).collect();
        let clearance = FATE_CHILD_CLEARANCE * spacing;
        let room = |i: usize, x: DVec3| {
            let mut any = false;
            grid.for_each_within(x, clearance, |j, _, _| any |= j != i && living[j]);
            !any
        };
        // Each particle's outcome (1 stay, 2 die dense, 3 trapped, split: 4 crowded, 5 failed,
        // 6 placed) once, and whether it is within h_p of a bare point.
        let outcome: Vec<(usize, bool)> = (fates.iter().enumerate())
            .map(|(i, f)| {
                let o = match f {
                    Fate::Stay => 1,
                    Fate::DieDense => 2,
                    Fate::DieTrapped => 3,
                    Fate::Split(c) => match child_of(&field, &k, *c, |x| room(i, x)) {
                        Child::Crowded => 4,
                        Child::Failed => 5,
                        Child::At(x) if room(i, x) => 6,
                        Child::At(_) => 4,
                    },
                };
                let mut close = false;
                bare_grid.for_each_within(s.pos[i], h_p, |_, _, _| close = true);
                (o, close)
            })
            .collect();
        let tally = |near: bool| -> [usize; 7] {
            let mut t = [0usize; 7];
            for &(o, _) in outcome.iter().filter(|(_, close)| *close || !near) {
                t[0] += 1;
                t[o] += 1;
            }
            t
        };
        for (name, t) in [("near bare points", tally(true)), ("all", tally(false))] {
            let pc = |v: usize| 100.0 * v as f64 / t[0].max(1) as f64;
            println!(
                "  fate of the particles {name} ({}): stay {:.1} %, die dense {:.1} %, trapped {:.1} %, split: crowded {:.1} %, failed {:.1} %, placed {:.1} %",
                t[0], pc(t[1]), pc(t[2]), pc(t[3]), pc(t[4]), pc(t[5]), pc(t[6])
            );
        }
        let ((sb, eb), (sa, ea)) = (stats(&bare), stats(&refs.points));
        println!("  on a cavity inside the fluid: {eb:.1} % of the bare points, {ea:.1} % of all");
        for k in 0..8 {
            println!(
                "  {:<28} bare 10/50/90 % {:>8.3} {:>8.3} {:>8.3}   all {:>8.3} {:>8.3} {:>8.3}",
                names[k], sb[k][0], sb[k][1], sb[k][2], sa[k][0], sa[k][1], sa[k][2]
            );
        }
    }
    Ok(())
}
