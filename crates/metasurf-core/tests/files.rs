//! Real SPH frames from the repository's `data/` (SPlisHSPlasH and splashsurf samples): reading
//! them and running the surface particles on them.

use metasurf_core::formats::read as read_particles;
use metasurf_core::formats::vtk::{write_frames_in_units, write_vtk_ascii};
use metasurf_core::scene::{Fill, Scene, Units};
use metasurf_core::sim::Simulation;
use std::path::PathBuf;

/// The repository's `data/` (or `METASURF_DATA`). Missing data fails the test: it is part of the
/// project's test inputs, not optional.
fn data() -> PathBuf {
    let dir = std::env::var_os("METASURF_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data"));
    assert!(dir.is_dir(), "test data not found at {} (set METASURF_DATA)", dir.display());
    dir
}

#[test]
fn every_shared_vtk_file_reads_with_its_documented_count() {
    let d = data();
    let cases = [
        ("splashsurf/cube_8_particles.vtk", 8),
        ("splashsurf/cube_2366_particles.vtk", 2366),
        ("splashsurf/double_dam_break_frame_26_4732_particles.vtk", 4732),
        ("splashsurf/hilbert2_7954_particles.vtk", 7954),
    ];
    for (file, n) in cases {
        let f = read_particles(&d.join(file)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(f.positions.len(), n, "{file}");
        assert!(f.positions.iter().all(|p| p.is_finite()));
    }
    for k in [1, 5, 10, 15, 20, 26] {
        let path = d.join(format!("splishsplash-dambreak-r0.02/vtk/ParticleData_Fluid_{k}.vtk"));
        let f = read_particles(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(f.positions.len(), 13_824);
        let v = f.velocities().expect("SPlisHSPlasH writes velocity");
        assert_eq!(v.len(), 13_824);
        let mut ids = f.ids().expect("SPlisHSPlasH writes id");
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), 13_824, "ids are unique");
        let (_, rho) = &f.attributes["density"];
        // Rest density 1000: interior particles near it, free-surface and splash ones lower.
        let max = rho.iter().copied().fold(0.0, f64::max);
        assert!(
            rho.iter().all(|r| *r > 100.0) && (950.0..1200.0).contains(&max),
            "densities, max {max}"
        );
        if k == 1 {
            // Frame 1 of a dam break: the fluid is still a block at rest (nearly).
            assert!(v.iter().map(|v| v.length()).fold(0.0, f64::max) < 1.0);
        }
    }
}

#[test]
fn a_truncated_file_is_an_error_naming_the_byte() {
    let src = data().join("splashsurf/cube_2366_particles.vtk");
    let bytes = std::fs::read(&src).expect("read");
    let path = std::env::temp_dir().join(format!("metasurf-truncated-{}.vtk", std::process::id()));
    let cut = bytes.len() / 3;
    std::fs::write(&path, &bytes[..cut]).expect("write");
    let err = read_particles(&path).expect_err("truncated");
    std::fs::remove_file(&path).ok();
    let e = err.to_string();
    assert!(e.contains("metasurf-truncated") && e.contains("byte") && e.contains("only"), "{e}");
    // The byte named is where the cut-off array starts, and what is left from there is what the
    // truncated file still holds.
    let at: usize = err.place.strip_prefix("byte ").and_then(|b| b.parse().ok()).expect(&e);
    let left: usize = err
        .message
        .rsplit("only ")
        .next()
        .and_then(|r| r.split(' ').next()?.parse().ok())
        .expect(&e);
    assert!(at < cut && at + left == cut, "{e}");
}

#[test]
fn surface_particles_follow_the_splishsplash_dam_break() {
    let d = data().join("splishsplash-dambreak-r0.02/vtk");
    let paths = [1, 5].map(|k| d.join(format!("ParticleData_Fluid_{k}.vtk"))).to_vec();
    // Frames 1 and 5 of a 25 fps export are 0.16 s apart.
    let mut scene =
        Scene::from_files(paths, 25.0 / 4.0, 4096, 2.0).unwrap_or_else(|e| panic!("{e}"));
    // The chapter's fixed count (files default to the area mode).
    scene.surface.count_mode = metasurf_core::surface::CountMode::Fixed;
    assert!(
        (scene.field.h_a - 0.08).abs() < 1e-3,
        "median spacing is 2 × radius 0.02: h_a {}",
        scene.field.h_a
    );
    let mut sim = Simulation::new(scene).expect("builds");
    for _ in 0..16 {
        sim.step().unwrap();
    }
    let m = sim.metrics();
    eprintln!("{m:?}");
    assert_eq!(m.count, 4096);
    assert!(sim.surface().pos.iter().all(|p| p.is_finite()));
    assert!(m.adherence_rms < 0.01, "adherence {}", m.adherence_rms);
    assert_eq!(m.off_surface, 0);
}

#[test]
fn bgeo_and_vtk_exports_of_the_same_frames_agree_exactly() {
    let d = data();
    let f = read_particles(&d.join("splashsurf/dam_break_frame_23_24389_particles.bgeo"))
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(f.positions.len(), 24_389);
    for k in [1, 10, 26] {
        let dir = d.join("splishsplash-dambreak-r0.02");
        let b = read_particles(&dir.join(format!("bgeo/ParticleData_Fluid_{k}.bgeo")))
            .unwrap_or_else(|e| panic!("{e}"));
        let v = read_particles(&dir.join(format!("vtk/ParticleData_Fluid_{k}.vtk")))
            .unwrap_or_else(|e| panic!("{e}"));
        // Both hold the f32 values SPlisHSPlasH computed; match particles by id.
        let (bi, vi) = (b.ids().expect("bgeo ids"), v.ids().expect("vtk ids"));
        let mut by_id = std::collections::HashMap::new();
        for (n, id) in vi.iter().enumerate() {
            by_id.insert(*id, n);
        }
        let (bv, vv) =
            (b.velocities().expect("bgeo velocity"), v.velocities().expect("vtk velocity"));
        assert_eq!(bi.len(), vi.len());
        for (n, id) in bi.iter().enumerate() {
            let m = by_id[id];
            assert_eq!(b.positions[n], v.positions[m], "frame {k}, id {id}");
            assert_eq!(bv[n], vv[m]);
            assert_eq!(b.attributes["density"].1[n], v.attributes["density"].1[m]);
        }
    }
}

#[test]
fn the_splashsurf_vtu_sample_reads_with_zlib_appended_data() {
    let f = read_particles(&data().join("splashsurf/fluid_250_particles.vtu"))
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(f.positions.len(), 250);
    assert_eq!(f.velocities().map(|v| v.len()), Some(250));
    let mut ids = f.ids().expect("splashsurf's index array");
    ids.sort_unstable();
    // The decoded index array is exactly the one-based ids 1..=250, a check on the decompression.
    assert_eq!(ids, (1..=250).collect::<Vec<u64>>());
    let (_, rho) = &f.attributes["density"];
    assert!(rho.iter().all(|r| r.is_finite() && *r > 0.0));
}

/// Atoms on a cubic lattice of spacing 0.05 inside balls of radius 0.3 at `centres`, as an ASCII
/// legacy VTK file.
fn write_balls(path: &std::path::Path, centres: &[[f64; 3]]) {
    let ball =
        |c: &[f64; 3]| Fill::Sphere { centre: *c, radius: 0.3, velocity: [0.0; 3], spin: [0.0; 3] };
    let pts: Vec<_> = centres.iter().flat_map(|c| ball(c).atoms(0.05).pos).collect();
    write_vtk_ascii(path, &pts, None).expect("writes the frame");
}

/// A ball of atoms (measured at t = 0.49 s), then from t = 0.5 s the same ball and a second one beside it: the area
/// doubles at once and the new ball has no particles. In the area count mode the new ball is
/// covered within 0.1 s (holes at the splat radius ≤ 0.5 % at t = 0.6 s), and by t = 1 s the
/// count is twice that of t = 0.5 s within ±10 %.
#[test]
fn the_count_follows_the_area_and_a_new_piece_is_covered_within_a_tenth_of_a_second() {
    let dir = std::env::temp_dir().join(format!("metasurf-balls-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let (one, two) = (dir.join("balls_1.vtk"), dir.join("balls_2.vtk"));
    write_balls(&one, &[[0.0, 0.0, 0.0]]);
    write_balls(&two, &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]);
    let scene = Scene::from_files(vec![one, two], 2.0, 1500, 2.0).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(scene.surface.count_mode, metasurf_core::surface::CountMode::Area);
    let mut sim = Simulation::new(scene).expect("builds");
    let _ = std::fs::remove_dir_all(&dir);
    let at = |sim: &mut Simulation, t: f64| {
        while sim.time < t - 1e-9 {
            sim.step().unwrap();
        }
        let m = sim.metrics();
        eprintln!("t {:.2}: {m:?}", sim.time);
        m
    };
    let before = at(&mut sim, 0.49);
    assert!(before.hole_fraction <= 0.005, "one ball settled: {before:?}");
    let after = at(&mut sim, 0.6);
    assert!(after.hole_fraction <= 0.005, "the new ball is covered within 0.1 s: {after:?}");
    let later = at(&mut sim, 1.0);
    let ratio = later.count as f64 / before.count as f64;
    assert!((1.8..=2.2).contains(&ratio), "count {} → {}", before.count, later.count);
    assert!((later.area / before.area - 2.0).abs() < 0.05, "the area doubled");
    assert!(later.adherence_rms < 0.01 && later.off_surface == 0, "{later:?}");
}

/// The area estimate (marching tetrahedra over F, quality/isosurface.rs) converges on a real
/// splash frame: the dam break r = 0.02 at 0.6 s (sheets and drops, the kind of frame where a
/// coarser estimate once gave 1.43 m² for 2.00 m²), at the cell that the area count mode and the
/// metrics use (0.25 h_a), is within 1 % of the estimate at half that cell, and the change from
/// 0.5 h_a to 0.25 h_a is larger (measured 2026-12-18, with the spacing from the bulk's density:
/// 11.004, 11.186, 11.274 m²; 10.204, 10.369, 10.410 m² on 2026-12-15 with the smaller h_a of
/// the nearest-neighbour spacing).
#[test]
fn the_area_estimate_converges_on_a_splash_frame() {
    use metasurf_core::atoms::Atoms;
    use metasurf_core::quality::isosurface::area;
    let path = data().join("splishsplash-dambreak-r0.02-25fps/bgeo/ParticleData_Fluid_16.bgeo");
    let scene = Scene::from_files(vec![path.clone()], 25.0, 8192, 2.0).unwrap();
    let field = scene.field;
    let pos = read_particles(&path).unwrap().positions;
    let atoms = Atoms { vel: vec![glam::DVec3::ZERO; pos.len()], pos };
    let a: Vec<f64> =
        [0.5, 0.25, 0.125].iter().map(|c| area(&atoms, field, c * field.h_a)).collect();
    eprintln!("area at 0.5, 0.25, 0.125 h_a: {a:?}");
    let change = |i: usize| (a[i] / a[i + 1] - 1.0).abs();
    assert!(change(1) <= 0.01, "0.25 h_a vs 0.125 h_a: {a:?}");
    assert!(change(1) < change(0), "the change shrinks as the cell halves: {a:?}");
}

/// The field of a sequence that starts mid-splash is the field of one that starts at the
/// lattice: the atom spacing comes from the bulk's number density, not from the nearest
/// neighbours (0.86–0.88 of the spacing once the fluid is disordered), so h_a and s_a from a later
/// frame of each repository sequence are within 1.5 % and 4.5 % of those from its first, and F in
/// the bulk (its atoms' 75th percentile) is within 0.97–1.05 on every frame. Before (the median
/// nearest-neighbour distance as the spacing), frame 20 of the dam break gave h_a 14 % short and
/// F 0.61–0.63 in the bulk, barely above iso 0.5.
#[test]
fn a_sequence_started_mid_splash_gets_the_field_of_its_first_frame() {
    use metasurf_core::atoms::{AtomIndex, AtomStructure, Atoms};
    use metasurf_core::field::Field;
    for (dir, frames) in [
        ("splishsplash-dambreak-r0.02-25fps/bgeo", [1, 8, 16, 26]),
        ("splishsplash-drop-r0.025/bgeo", [1, 10, 20, 31]),
    ] {
        let path = |k: usize| data().join(dir).join(format!("ParticleData_Fluid_{k}.bgeo"));
        let first = Scene::from_files(vec![path(1)], 25.0, 1000, 2.0).unwrap().field;
        for k in frames {
            let field = Scene::from_files(vec![path(k)], 25.0, 1000, 2.0).unwrap().field;
            let (dh, ds) = (field.h_a / first.h_a - 1.0, field.s_a / first.s_a - 1.0);
            let pos = read_particles(&path(k)).unwrap().positions;
            let atoms = Atoms { vel: vec![glam::DVec3::ZERO; pos.len()], pos };
            let index = AtomIndex::build(&atoms, field.h_a, AtomStructure::Grid);
            let f = Field::new(field, &index);
            let mut v: Vec<f64> = atoms.pos.iter().map(|&x| f.value_grad(x).0).collect();
            v.sort_by(f64::total_cmp);
            let bulk = v[v.len() * 3 / 4];
            eprintln!("{dir} frame {k}: h_a {:+.4}, s_a {:+.4}, F in the bulk {bulk:.4}", dh, ds);
            assert!(
                dh.abs() <= 0.015 && ds.abs() <= 0.045,
                "{dir} frame {k}: h_a {dh:+}, s_a {ds:+}"
            );
            assert!((0.97..=1.05).contains(&bulk), "{dir} frame {k}: F in the bulk {bulk}");
        }
    }
}

/// Particle files settle for 0.2 s on the first frame before it plays (`surface.settle`): at
/// t = 0 the drop's surface is already covered and evenly sampled (holes ≤ 0.5 %, NN CV ≤ 0.15,
/// adherence RMS ≤ 0.01 h_a), the scene's clock still reads 0, and without settling the same
/// frame is far from it (measured 2026-12-15: 20 % holes on the dam break at t = 0.02 s).
#[test]
fn particle_files_start_settled_on_the_first_frame() {
    let d = data().join("splishsplash-drop-r0.025/bgeo");
    let paths = (1..=3).map(|k| d.join(format!("ParticleData_Fluid_{k}.bgeo"))).collect();
    let scene = Scene::from_files(paths, 25.0, 4096, 2.0).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(scene.surface.settle, 0.2);
    let mut raw = scene.clone();
    raw.surface.settle = 0.0;
    let sim = Simulation::new(scene).expect("builds");
    assert_eq!((sim.time, sim.steps), (0.0, 0));
    let m = sim.metrics();
    eprintln!("settled: {m:?}");
    assert!(m.hole_fraction <= 0.005 && m.uniformity_cv <= 0.15, "{m:?}");
    assert!(m.adherence_rms <= 0.01, "{m:?}");
    let unsettled = Simulation::new(raw).expect("builds").metrics();
    assert!(unsettled.hole_fraction > 0.05, "{unsettled:?}");
}

/// A frame that jumps (issue 11): splashsurf's cube rests for two frames, moves 5 m within one
/// frame of 0.04 s (125 m/s, 50 h_a per 0.01 s step), then rests again. The surface follows it
/// without losing a particle: the jump's steps take substeps by the atoms' displacement (their
/// speed at the frame is zero), the integration bound grows with the atoms' travel where the
/// substeps run out, and the difference tangents keep the atoms at rest until the jump
/// (`limit_jump`). Before, the particles were left behind: half of them died, and holes were
/// 27 % at the next frame. The same with whole substeps (the default) and with tracking ones.
#[test]
fn a_frame_that_jumps_is_followed_without_losing_a_particle() {
    let cube = read_particles(&data().join("splashsurf/cube_2366_particles.vtk"))
        .unwrap_or_else(|e| panic!("{e}"));
    let dir = std::env::temp_dir().join(format!("metasurf-jump-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let paths: Vec<PathBuf> = [0.0, 0.0, 5.0, 5.0]
        .iter()
        .enumerate()
        .map(|(k, dx)| {
            let moved: Vec<_> =
                cube.positions.iter().map(|p| *p + glam::DVec3::new(*dx, 0.0, 0.0)).collect();
            let path = dir.join(format!("jump_{k}.vtk"));
            write_vtk_ascii(&path, &moved, None).expect("write");
            path
        })
        .collect();
    let scene = Scene::from_files(paths, 25.0, 1024, 2.0).unwrap_or_else(|e| panic!("{e}"));
    // With tracking substeps (one whole step per scene step; the step index counts whole
    // steps) and with every substep a whole step (the default).
    for tracking in [true, false] {
        let mut scene = scene.clone();
        scene.surface.tracking_substeps = tracking;
        let mut sim = Simulation::new(scene).expect("builds");
        if !tracking {
            std::fs::remove_dir_all(&dir).ok();
        }
        let before = sim.stepper.fate_totals;
        let mut max_substeps = 1;
        for step in 1..=12 {
            let whole_before = sim.surface().step_index;
            sim.step().unwrap();
            max_substeps = max_substeps.max(sim.last_substeps);
            let whole = sim.surface().step_index.wrapping_sub(whole_before);
            assert_eq!(whole, if tracking { 1 } else { sim.last_substeps }, "step {step}");
            let m = sim.metrics();
            let fate = sim.stepper.fate_totals;
            assert_eq!(fate.died_trapped, before.died_trapped, "step {step}: {fate:?}");
            assert!(m.hole_fraction < 1e-3, "step {step}: holes {}", m.hole_fraction);
            assert!(m.adherence_rms < 0.005, "step {step}: adherence {}", m.adherence_rms);
            assert_eq!(m.off_surface, 0, "step {step}");
        }
        // The jump ran into the substep limit: the bound's growth was needed.
        assert_eq!(max_substeps, metasurf_core::surface::MAX_SUBSTEPS);
        let x = sim.surface().pos.iter().map(|p| p.x).sum::<f64>() / sim.surface().len() as f64;
        assert!(
            (x - 6.15).abs() < 0.05,
            "tracking {tracking}: the particles' mean x is {x}, the cube's 6.15"
        );
    }
}

/// A sequence whose window of frames would not fit the memory a run may use stops with an
/// error that names the file where the budget was passed and the sizes, before the later files
/// are decoded; within the budget (or with none) it reads the same frames either way.
#[test]
fn a_sequence_too_large_for_memory_is_refused_naming_the_file() {
    use metasurf_core::source::frames::{FrameSequence, BYTES_PER_FRAME_ATOM};
    let dir = data().join("splishsplash-dambreak-r0.02-25fps/bgeo");
    let paths: Vec<PathBuf> =
        (1..=6).map(|k| dir.join(format!("ParticleData_Fluid_{k}.bgeo"))).collect();
    let per_frame = 13_824 * BYTES_PER_FRAME_ATOM;
    // Room for three and a half frames: the fourth passes it (six are held at the start).
    let e =
        FrameSequence::read_within(&paths, 25.0, Units::IDENTITY, Some(per_frame * 7 / 2), None)
            .expect_err("six frames do not fit")
            .to_string();
    assert!(e.contains("ParticleData_Fluid_4.bgeo") && e.contains("frame 4 of 6"), "{e}");
    assert!(e.contains("GiB") && e.contains("fewer particles"), "{e}");
    let mut all =
        FrameSequence::read_within(&paths, 25.0, Units::IDENTITY, Some(per_frame * 6), None)
            .expect("they fit");
    let mut free =
        FrameSequence::read_within(&paths, 25.0, Units::IDENTITY, None, None).expect("no limit");
    assert_eq!((all.len(), all.held()), (6, 6));
    for k in 0..6 {
        let (a, b) = (all.frame(k).unwrap(), free.frame(k).unwrap());
        assert!(a.pos == b.pos && a.vel == b.vel && a.len() == 13_824);
    }
}

/// Frames stream: over 40 files (the 26 of the r0.02 dam break, then 14 of them again under new
/// names) the sequence holds at most its window of frames at every step, and plays the same
/// atoms, bit for bit, as the same frames all held in memory. A bad file that the opening sample
/// does not read (index 13: the sample takes every second frame and 8 pairs) stops playback with
/// an error naming it when playback needs it, not before, and not a panic.
#[test]
fn frames_stream_within_a_window_and_a_bad_file_stops_playback_naming_it() {
    use metasurf_core::source::frames::FrameSequence;
    let src = data().join("splishsplash-dambreak-r0.02-25fps/bgeo");
    let dir = std::env::temp_dir().join(format!("metasurf-stream-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let paths: Vec<PathBuf> = (0..40)
        .map(|i| {
            let to = dir.join(format!("f_{i:02}.bgeo"));
            let from = src.join(format!("ParticleData_Fluid_{}.bgeo", i % 26 + 1));
            std::fs::copy(from, &to).unwrap();
            to
        })
        .collect();
    let mut seq = FrameSequence::read_within(&paths, 25.0, Units::IDENTITY, None, None).unwrap();
    let frames: Vec<_> = (0..40).map(|k| seq.frame(k).unwrap()).collect();
    let mut held = FrameSequence::from_frames(frames, 25.0, seq.file_velocities());
    let mut seq = FrameSequence::read_within(&paths, 25.0, Units::IDENTITY, None, None).unwrap();
    let mut most = 0;
    for s in 0..=160 {
        let t = s as f64 * 0.01;
        seq.set_time(t).unwrap();
        held.set_time(t).unwrap();
        assert!(seq.atoms.pos == held.atoms.pos && seq.atoms.vel == held.atoms.vel, "t {t}");
        most = most.max(seq.held());
    }
    assert!(most <= seq.window(), "{most} frames held, window {}", seq.window());
    eprintln!("40 frames played holding at most {most} (window {})", seq.window());
    // Index 13 cut short.
    let bytes = std::fs::read(&paths[13]).unwrap();
    std::fs::write(&paths[13], &bytes[..bytes.len() / 2]).unwrap();
    let mut seq = FrameSequence::read_within(&paths, 25.0, Units::IDENTITY, None, None)
        .expect("the opening sample does not read index 13");
    seq.set_time(10.5 / 25.0).expect("frames 9-12 are good");
    let e = seq.set_time(11.5 / 25.0).expect_err("frame 13 is needed").to_string();
    assert!(e.contains("f_13.bgeo"), "{e}");
    eprintln!("{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Particles that vanish (as where a solver deletes those that leave its domain): frames 1–8
/// of the r0.02 dam break, written as VTK with their velocities, and from frame 4 on without
/// the particles of id ≡ 0 … 3(k − 3) − 1 (mod 97), about 3 % more each frame. Every step runs
/// (before 2026-12-18 the first step over a count change indexed past the shorter velocity
/// array and panicked) and every metric is finite. With the files' ids the particles in both
/// frames of a pair are interpolated; without ids the frames of other counts can only be held,
/// so at each change the atoms jump by a frame's motion. The catch-up steps after a change
/// (`SurfaceParams::catch_up`) let the particles follow before the frame is shown. Mean holes
/// over the 4 measured frames after the first change (CPU reference, 2026-12-18):
///
/// | | catch-up 0 | catch-up 4 (the default) |
/// |---|---|---|
/// | ids | 1.15 % | 0.60 % |
/// | no ids | 13.2 % | 0.79 % |
///
/// (Before the catch-up and before held frames stood at rest for Eq. 2, no ids gave 12.7 %.
/// The removal itself, 3 % of the atoms each frame all through the fluid, thins the field, and
/// particles left off the shrunken surface die.) The test asks for at most 0.9 % with ids and
/// 1.2 % without, and the catch-up to cut the holes without ids by 3×.
#[test]
fn a_sequence_whose_particles_vanish_plays_interpolated_by_id() {
    let dir = data().join("splishsplash-dambreak-r0.02-25fps/bgeo");
    let mut mean = Vec::new();
    for (with_ids, catch_up) in [(true, 4), (false, 4), (false, 0)] {
        let out =
            std::env::temp_dir().join(format!("metasurf-vanish-{with_ids}-{}", std::process::id()));
        std::fs::create_dir_all(&out).unwrap();
        let paths: Vec<PathBuf> = (1..=8u64)
            .map(|k| {
                let f =
                    metasurf_core::formats::read(&dir.join(format!("ParticleData_Fluid_{k}.bgeo")))
                        .unwrap();
                let (ids, vel) = (f.ids().unwrap(), f.velocities().unwrap());
                let keep: Vec<usize> = (0..f.positions.len())
                    .filter(|&i| k < 4 || ids[i] % 97 >= (k - 3) * 3)
                    .collect();
                let pos: Vec<_> = keep.iter().map(|&i| f.positions[i]).collect();
                let vel: Vec<_> = keep.iter().map(|&i| vel[i]).collect();
                let ids: Vec<u64> = keep.iter().map(|&i| ids[i]).collect();
                let path = out.join(format!("f_{k}.vtk"));
                metasurf_core::formats::vtk::write_vtk_ascii_with_ids(
                    &path,
                    &pos,
                    Some(&vel),
                    with_ids.then_some(&ids[..]),
                )
                .unwrap();
                path
            })
            .collect();
        let mut scene = Scene::from_files(paths, 25.0, 2048, 2.0).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(scene.surface.catch_up, 4, "the default");
        scene.surface.catch_up = catch_up;
        let mut sim = Simulation::new(scene).expect("builds");
        let mut holes: f64 = 0.0;
        for step in 1..=28 {
            sim.step().unwrap_or_else(|e| panic!("step {step}: {e}"));
            if step % 4 == 0 {
                let m = sim.metrics();
                let finite =
                    [m.hole_fraction, m.adherence_rms, m.uniformity_cv, m.hole_fraction_nn];
                assert!(finite.iter().all(|x| x.is_finite()), "step {step}: {m:?}");
                assert!(m.count > 0, "step {step}");
                // Over the steps after the first change (frame 4, step 12).
                if step > 12 {
                    holes += m.hole_fraction / 4.0;
                }
                eprintln!(
                    "ids {with_ids}, catch-up {catch_up}, step {step}: holes {:.3} %, adherence {:.4} h_a, count {}",
                    100.0 * m.hole_fraction,
                    m.adherence_rms,
                    m.count
                );
            }
        }
        std::fs::remove_dir_all(&out).ok();
        eprintln!(
            "ids {with_ids}, catch-up {catch_up}: holes {:.3} % on average after the first change",
            100.0 * holes
        );
        mean.push(holes);
    }
    // The steps over a change run over the atoms of t moved on at their velocities; over the
    // new atoms held at t + dt the mean was 2.08 % (without catch-up).
    assert!(mean[0] <= 0.009, "with ids: mean holes {}", mean[0]);
    assert!(mean[1] <= 0.012, "without ids: mean holes {}", mean[1]);
    assert!(mean[1] < mean[2] / 3.0, "the catch-up does not help: mean holes {mean:?}");
}

/// Particles replaced one for one (as where a solver deletes some and emits as many): frames
/// 1–6 of the r0.02 dam break with their ids, and from frame 3 on the particles of id ≡ 0 …
/// 3(k − 2) − 1 (mod 97) under new ids, so every frame pair from 2 → 3 on has the same count
/// but other particles. The step onto such a frame must know the set changed, not infer it
/// from the count: matched by id, the renamed particles end as they were and appear again at
/// the same places, so the surface barely moves. Taken for the same particles, positions at t
/// and t + dt were paired by index across the renamed ones (the ids sort them apart), which
/// moved atoms across the fluid within a step and asked for the most substeps.
#[test]
fn a_sequence_of_replaced_particles_plays_as_the_particles_move() {
    let dir = data().join("splishsplash-dambreak-r0.02-25fps/bgeo");
    let out = std::env::temp_dir().join(format!("metasurf-replaced-{}", std::process::id()));
    std::fs::create_dir_all(&out).unwrap();
    let paths: Vec<PathBuf> = (1..=6u64)
        .map(|k| {
            let f = metasurf_core::formats::read(&dir.join(format!("ParticleData_Fluid_{k}.bgeo")))
                .unwrap();
            let (ids, vel) = (f.ids().unwrap(), f.velocities().unwrap());
            let renamed =
                |id: u64| if k >= 3 && id % 97 < (k - 2) * 3 { id + (1 << 40) } else { id };
            let ids: Vec<u64> = ids.iter().map(|&id| renamed(id)).collect();
            let path = out.join(format!("f_{k}.vtk"));
            metasurf_core::formats::vtk::write_vtk_ascii_with_ids(
                &path,
                &f.positions,
                Some(&vel),
                Some(&ids),
            )
            .unwrap();
            path
        })
        .collect();
    let scene = Scene::from_files(paths, 25.0, 2048, 2.0).unwrap_or_else(|e| panic!("{e}"));
    let mut sim = Simulation::new(scene).expect("builds");
    let mut sets = Vec::new();
    for step in 1..=20 {
        let before = sim.source.particle_set();
        sim.step().unwrap_or_else(|e| panic!("step {step}: {e}"));
        let changed = sim.source.particle_set() != before;
        sets.push(changed);
        if step % 4 == 0 {
            let m = sim.metrics();
            eprintln!(
                "step {step}: set changed {changed}, substeps {}, holes {:.3} %, adherence {:.4} h_a, NN CV {:.3}",
                sim.last_substeps,
                100.0 * m.hole_fraction,
                m.adherence_rms,
                m.uniformity_cv
            );
            for v in [m.hole_fraction, m.adherence_rms, m.uniformity_cv, m.hole_fraction_nn] {
                assert!(v.is_finite(), "step {step}: {m:?}");
            }
            if step > 10 {
                assert!(m.hole_fraction <= 0.005 && m.adherence_rms <= 0.01, "step {step}: {m:?}");
            }
        }
        if changed {
            assert!(sim.last_substeps <= 3, "step {step}: {} substeps", sim.last_substeps);
        }
    }
    std::fs::remove_dir_all(&out).ok();
    // The frames 3–6 arrive at steps 8, 12, 16 and 20; frame 2 (the same particles) does not
    // change the set.
    let at: Vec<usize> = (0..sets.len()).filter(|&i| sets[i]).map(|i| i + 1).collect();
    assert_eq!(at, [8, 12, 16, 20], "the steps that change the set");
}

/// The same sequence in other units gives the same surface: every length the surface uses
/// comes from the files' atom spacing, none is absolute. Frames 1–6 of the r0.02 dam break
/// (0.2 s, its fastest atoms already past 1.5 m/s), CPU reference, area mode. × 1/100 stays
/// in the range where the files' coordinates are the scene's (`Units`), × 1000 (as millimetres)
/// is mapped by a power of two: the counts agree exactly and the metrics (in units of h_a or
/// relative) to 1e-3 of the bars. × 10⁻⁹ (the files' spacing 4·10⁻¹¹: before `Units` the CPU reference lost 98 % of
/// the particles of a lattice at spacing 2·10⁻¹⁷) and the fluid moved 10⁴ away (2.5·10⁵ spacings) are mapped: their
/// scenes differ in the rounding of the files' f32 coordinates and (the shift) in where the
/// grids of the placement and of the atom lookup lie, so they are other samplings of the same
/// surface, as with another seed (and +10⁴ rounds the atoms to 10⁻³, 1/80 h_a, in the files'
/// f32): the counts agree within 1 %, the metrics within half the bars, issue 10's bars are met
/// after the first 0.1 s, and the area comes back in the files' units. The frames are written
/// with their ids, so they play matched by id as the originals do.
#[test]
fn a_sequence_in_other_units_gives_the_same_surface() {
    let src = data().join("splishsplash-dambreak-r0.02-25fps/bgeo");
    let frames: Vec<_> = (1..=6)
        .map(|k| {
            read_particles(&src.join(format!("ParticleData_Fluid_{k}.bgeo")))
                .unwrap_or_else(|e| panic!("{e}"))
        })
        .collect();
    let dir = std::env::temp_dir().join(format!("metasurf-units-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let run = |scale: f64, shift: f64| {
        let (prefix, offset) = (format!("s{scale}_{shift}"), glam::DVec3::splat(shift));
        let paths = write_frames_in_units(&dir, &prefix, &frames, scale, offset).expect("write");
        let scene = Scene::from_files(paths, 25.0, 1024, 2.0).unwrap_or_else(|e| panic!("{e}"));
        let units = scene.units();
        let h_a = units.file_measure(scene.field.h_a, 1);
        let mut sim = Simulation::new(scene).expect("builds");
        let mut out = Vec::new();
        for k in 1..=5 {
            while sim.time < 0.04 * k as f64 - 1e-9 {
                sim.step().expect("step");
            }
            let mut m = sim.metrics();
            m.area = units.file_measure(m.area, 2);
            out.push((sim.last_substeps, m));
        }
        (units, h_a / scale, out)
    };
    let (units, h1, base) = run(1.0, 0.0);
    assert!(units.is_identity());
    // (scale, shift, the map is the identity, the scene is the same up to a power of two)
    let cases = [
        (1000.0, 0.0, false, true),
        (0.01, 0.0, true, true),
        (1e-9, 0.0, false, false),
        (1.0, 1e4, false, false),
    ];
    for (scale, shift, identity, exact) in cases {
        let (units, h, other) = run(scale, shift);
        let case = format!("× {scale} + {shift}");
        assert_eq!(units.is_identity(), identity, "{case}: {units:?}");
        assert!((h - h1).abs() < 1e-5 * h1, "{case}: h_a {h} against {h1} (in metres)");
        // Within 1e-3 of the bars where the scene is the same, half where it is another
        // sampling of the same surface (and of atoms rounded otherwise by the files' f32).
        let tol = if exact { 1e-3 } else { 0.5 };
        for (k, ((s0, a), (s1, b))) in base.iter().zip(&other).enumerate() {
            eprintln!("{case}, frame {k}: {b:?}");
            assert_eq!(s0, s1, "{case}, frame {k}: substeps");
            if exact {
                assert_eq!(a.count, b.count, "{case}, frame {k}");
                assert_eq!(a.off_surface, b.off_surface, "{case}, frame {k}");
            } else {
                assert!(a.count.abs_diff(b.count) * 100 <= a.count, "{case}, {k}: {a:?} {b:?}");
                assert!(b.off_surface * 1000 <= b.count, "{case}, {k}: {b:?}");
            }
            if k >= 2 {
                // After the first 0.1 s: issue 10's bars.
                let bars = b.adherence_rms <= 0.01 && b.hole_fraction <= 0.005;
                assert!(bars && b.uniformity_cv <= 0.15, "{case}, {k}: {b:?}");
            }
            let close = |x: f64, y: f64, bar: f64| (x - y).abs() <= tol * bar;
            assert!(close(a.adherence_rms, b.adherence_rms, 0.01), "{case}, {k}: {a:?} {b:?}");
            assert!(close(a.hole_fraction, b.hole_fraction, 0.005), "{case}, {k}: {a:?} {b:?}");
            assert!(close(a.uniformity_cv, b.uniformity_cv, 0.15), "{case}, {k}: {a:?} {b:?}");
            let area = b.area / (scale * scale);
            assert!((a.area - area).abs() <= 1e-3 * a.area, "{case}, {k}: area {area}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A shallow surface is surface: a block of atoms at the files' spacing beside one at 1.27×
/// it (half the number density, as in the sheets that splashing fluid throws up), whose field
/// only just passes the iso level, so that |∇F| h_a / iso on its surface is far below a settled
/// surface's 1.5–2.5. The area mode covers it (CPU reference, 0.2 s): with
/// `FATE_MIN_GRADIENT` 0.5 (until 2026-12-24) it took that field for a plateau, removed the
/// particles there and seeded none, and 18.3 % of the surface was bare; at 0.3, 0.25 %.
#[test]
fn a_shallow_surface_is_covered() {
    let dense = (0..8000)
        .map(|k| glam::DVec3::new((k % 20) as f64, (k / 20 % 20) as f64, (k / 400) as f64) * 0.02);
    let sparse = (0..1728).map(|k| {
        glam::DVec3::new(0.8, 0.0, 0.0)
            + glam::DVec3::new((k % 12) as f64, (k / 12 % 12) as f64, (k / 144) as f64) * 0.0254
    });
    let pts: Vec<glam::DVec3> = dense.chain(sparse).collect();
    let dir = std::env::temp_dir().join(format!("metasurf-shallow-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("shallow.vtk");
    write_vtk_ascii(&path, &pts, None).expect("write");
    let scene = Scene::from_files(vec![path], 25.0, 8192, 2.0).unwrap_or_else(|e| panic!("{e}"));
    let mut sim = Simulation::new(scene).expect("builds");
    while sim.time < 0.2 - 1e-9 {
        sim.step().expect("step");
    }
    let m = sim.metrics();
    std::fs::remove_dir_all(&dir).ok();
    eprintln!("{m:?}");
    assert!(m.hole_fraction <= 0.005 && m.off_surface == 0, "{m:?}");
    assert!(m.adherence_rms.is_finite() && m.adherence_rms <= 0.02, "{m:?}");
    assert!(m.uniformity_cv <= 0.15, "{m:?}");
}
