//! Bad input of each class that issue 11 names ends in a clear error naming the file and the
//! place (byte, line or point), never a panic, a hang or a huge allocation.

use metasurf_core::formats::{bgeo::parse_bgeo, vtk::parse_vtk, vtu::parse_vtu};
use metasurf_core::scene::Scene;
use std::path::PathBuf;

fn bgeo_header(points: i32, attribs: i32) -> Vec<u8> {
    let mut b = b"BgeoV".to_vec();
    for v in [5, points, 0, 0, 0, attribs, 0, 0, 0] {
        b.extend_from_slice(&i32::to_be_bytes(v));
    }
    b
}

#[test]
fn a_bgeo_attribute_count_reserves_nothing_the_file_cannot_hold() {
    // A 41-byte file declaring 2³¹ − 1 attributes (once an 86 GB request).
    let e = parse_bgeo(&bgeo_header(10, i32::MAX), "a.bgeo").unwrap_err().to_string();
    assert!(e.starts_with("a.bgeo: byte 41:") && e.contains("needs"), "{e}");
    let e = parse_bgeo(&bgeo_header(i32::MAX, 0), "b.bgeo").unwrap_err().to_string();
    assert!(e.starts_with("b.bgeo: byte 41:") && e.contains("points"), "{e}");
}

/// Houdini's own geometry (JSON since Houdini 12: binary in `.bgeo`, text in `.geo`, compressed
/// in `.bgeo.sc`) is named as what it is, with the ways out, not as a broken classic BGEO.
#[test]
fn houdini_json_geometry_is_named_as_such() {
    let binary = b"\x7fNSJb[\x27\x0bfileversion".to_vec();
    let text = b"  [\"fileversion\",\"19.5.303\",\"pointcount\",3]".to_vec();
    for (bytes, kind) in [(binary, "binary JSON"), (text, "JSON text")] {
        let e = parse_bgeo(&bytes, "h.bgeo").unwrap_err().to_string();
        assert!(e.starts_with("h.bgeo: byte 0: Houdini's") && e.contains(kind), "{e}");
        assert!(e.contains("VTK") && e.contains("partio"), "{e}");
    }
    let e = parse_bgeo(b"PK\x03\x04\x14\x00\x00\x00", "z.bgeo").unwrap_err().to_string();
    assert!(e.contains("no 'BgeoV' magic"), "{e}");
    let dir = std::env::temp_dir().join(format!("metasurf-sc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("fluid.0001.bgeo.sc");
    std::fs::write(&path, b"bloscbytes").expect("write");
    let e = metasurf_core::formats::read(&path).unwrap_err().to_string();
    assert!(e.contains("fluid.0001.bgeo.sc: name:") && e.contains(".bgeo.sc"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn coordinates_beyond_the_limit_or_not_finite_are_refused_with_the_point() {
    for (v, what) in [(1e154, "huge"), (f64::NAN, "nan"), (3e9, "past 1e9")] {
        let src = format!(
            "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 1 1 0 {v} 0\n"
        );
        let e = parse_vtk(src.as_bytes(), "c.vtk").unwrap_err().to_string();
        assert!(e.starts_with("c.vtk: point 2: position"), "{what}: {e}");
    }
}

#[test]
fn vtk_counts_that_overflow_or_repeat_are_refused() {
    let head = "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\n";
    // A count whose 3× wraps.
    let src = format!("{head}POINTS 6148914691236517206 float\n0 0 0\n");
    let e = parse_vtk(src.as_bytes(), "d.vtk").unwrap_err().to_string();
    assert!(e.starts_with("d.vtk: line 5:") && e.contains("overflow"), "{e}");
    // A huge declared count with little data: an error at the end, no huge reservation.
    let src = format!("{head}POINTS 1000000000000 float\n0 0 0\n");
    let e = parse_vtk(src.as_bytes(), "e.vtk").unwrap_err().to_string();
    assert!(e.starts_with("e.vtk: line") && e.contains("file ends after 3"), "{e}");
    // A second POINTS section.
    let src = format!("{head}POINTS 1 float\n0 0 0\nPOINTS 1 float\n1 1 1\n");
    let e = parse_vtk(src.as_bytes(), "f.vtk").unwrap_err().to_string();
    assert!(e.starts_with("f.vtk: line 7: a second POINTS"), "{e}");
}

#[test]
fn vtu_tags_that_never_close_and_short_base64_data_are_refused() {
    let src = r#"<VTKFile type="UnstructuredGrid" byte_order="LittleEndian"><UnstructuredGrid><Piece NumberOfPoints="1"><Points><DataArray type="Float32" NumberOfComponents="3" format="ascii" 0 0 0</Points></Piece></UnstructuredGrid></VTKFile>"#;
    let e = parse_vtu(src.as_bytes(), "g.vtu").unwrap_err().to_string();
    assert!(e.starts_with("g.vtu: byte ") && e.contains("no closing '>'"), "{e}");
    let src = r#"<VTKFile type="UnstructuredGrid" byte_order="LittleEndian"><UnstructuredGrid><Piece NumberOfPoints="1"><Points><DataArray type="Float32" NumberOfComponents="3" format="appended" offset="0"/></Points></Piece></UnstructuredGrid><AppendedData encoding="base64">_AAAAAA==</AppendedData></VTKFile>"#;
    let e = parse_vtu(src.as_bytes(), "h.vtu").unwrap_err().to_string();
    assert!(e.starts_with("h.vtu: byte ") && e.contains("holds 0 bytes"), "{e}");
    let src = src.replace("_AAAAAA==", "_AAAA");
    let e = parse_vtu(src.as_bytes(), "i.vtu").unwrap_err().to_string();
    assert!(e.starts_with("i.vtu: byte ") && e.contains("base64"), "{e}");
}

#[test]
fn scene_values_out_of_range_name_the_line() {
    let scene = |extra: &str| {
        format!(
            "name = \"x\"\ndescription = \"y\"\ndt = 0.01\n[field]\nh_a = 0.1\ns_a = 0.001\niso = 0.5\n\
             [surface]\ncount = 1000\nspacing = 0.05\n{extra}\n[metaballs]\ncount = 3\n\
             min = [0, 0, 0]\nmax = [1, 1, 1]\nperiod_min = 1\nperiod_max = 2\n"
        )
    };
    Scene::parse(&scene(""), "ok.toml").expect("the base scene is valid");
    for (extra, line, key) in [
        ("repulsion = nan", 11, "surface.repulsion must be a finite number"),
        ("splat_factor = 0", 11, "surface.splat_factor must be within"),
        ("budget = 1000000000", 11, "surface.budget must be within"),
    ] {
        let e = Scene::parse(&scene(extra), "s.toml").unwrap_err().to_string();
        assert!(e.contains(&format!("s.toml: line {line}: {key}")), "{extra}: {e}");
    }
    let e = Scene::parse(&scene("").replace("max = [1, 1, 1]", "max = [1, inf, 1]"), "t.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("t.toml: line 15: metaballs.max[1] must be a finite number"), "{e}");
    // Settings that are each in range but not together: the line of the second one.
    for (from, to, line, key) in [
        ("max = [1, 1, 1]", "max = [1, -1, 1]", 15, "metaballs.max[1] must be at least"),
        ("period_max = 2", "period_max = 0.5", 17, "metaballs.period_max must be at least"),
    ] {
        let e = Scene::parse(&scene("").replace(from, to), "u.toml").unwrap_err().to_string();
        assert!(e.contains(&format!("u.toml: line {line}: {key}")), "{to}: {e}");
    }
    let glass = "[camera]\neye = [0, 0, 1]\ntarget = [0, 0, 1]\n";
    let e = Scene::parse(&scene(glass), "v.toml").unwrap_err().to_string();
    assert!(e.contains("v.toml: line 13: camera.target must differ"), "{e}");
}

#[test]
fn a_point_far_from_the_rest_is_named_before_any_large_grid() {
    let dir = std::env::temp_dir().join(format!("metasurf-bad-input-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut pts: Vec<glam::DVec3> = (0..512)
        .map(|k| glam::DVec3::new((k % 8) as f64, ((k / 8) % 8) as f64, (k / 64) as f64) * 0.02)
        .collect();
    pts.push(glam::DVec3::new(9e8, 0.0, 0.0));
    let path: PathBuf = dir.join("far_1.vtk");
    metasurf_core::formats::vtk::write_vtk_ascii(&path, &pts, None).unwrap();
    let e = Scene::from_files(vec![path.clone()], 25.0, 1000, 2.0).unwrap_err().to_string();
    std::fs::remove_dir_all(&dir).ok();
    assert!(e.contains("far_1.vtk") && e.contains("point 512 lies"), "{e}");
}

#[test]
fn a_run_that_needs_more_memory_than_there_is_is_refused_before_it_allocates() {
    use metasurf_core::sim::{check_memory, BYTES_PER_PARTICLE};
    let mut scene = Scene::load("glass").expect("built-in");
    scene.surface.count = 1 << 24;
    let gib = 1u64 << 30;
    let e = check_memory(&scene, 2000, Some(gib)).unwrap_err().to_string();
    assert!(
        e.contains("glass") && e.contains("16777216 surface particles") && e.contains("GiB"),
        "{e}"
    );
    // Enough memory, or none known: no refusal.
    check_memory(&scene, 2000, Some((1 << 24) * BYTES_PER_PARTICLE + gib)).expect("it fits");
    check_memory(&scene, 2000, None).expect("not known: not checked");
    // The area mode's budget is what counts.
    scene.surface.count = 1000;
    scene.surface.count_mode = metasurf_core::surface::CountMode::Area;
    scene.surface.budget = 1 << 24;
    assert!(check_memory(&scene, 2000, Some(gib)).is_err());
}

/// Files in any unit load: the field's h_a, s_a, iso and the spacing are derived from the data,
/// so the scene ranges (written for metres) do not apply to them. A lattice at 3 Å spacing given
/// in metres (molecular dynamics in SI) and one at 30 km both make a valid scene, mapped into
/// the scene's coordinates by a power of two that brings the spacing near 1/32.
#[test]
fn files_in_any_unit_make_a_scene() {
    let dir = std::env::temp_dir().join(format!("metasurf-units-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (name, spacing) in [("angstrom_1.vtk", 3e-10), ("km_1.vtk", 3e4)] {
        let pts: Vec<glam::DVec3> = (0..512)
            .map(|k| glam::DVec3::new((k % 8) as f64, ((k / 8) % 8) as f64, (k / 64) as f64))
            .map(|p| p * spacing)
            .collect();
        let path: PathBuf = dir.join(name);
        metasurf_core::formats::vtk::write_vtk_ascii(&path, &pts, None).unwrap();
        let scene = Scene::from_files(vec![path], 25.0, 100_000, 2.0)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        // In the files' units; the scene's own are mapped by a power of two (`Units`).
        let units = scene.units();
        let h = units.file_measure(scene.field.h_a, 1) / spacing;
        assert!((1.5..2.5).contains(&h), "{name}: h_a = {} ({h} spacings)", scene.field.h_a);
        assert!(!units.is_identity() && units.scale.log2().fract() == 0.0, "{name}: {units:?}");
        assert!((0.02..0.05).contains(&(scene.field.h_a / 2.0)), "{name}: {units:?}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Writes 20 frames `frame_0.vtk` … `frame_19.vtk` into a fresh temporary folder `name`: a
/// lattice of 512 points 0.02 apart, or what `bad(k, path, lattice)` writes where it returns
/// true. Returns the folder and the paths.
fn twenty_frames(
    name: &str,
    bad: impl Fn(usize, &std::path::Path, &[glam::DVec3]) -> bool,
) -> (PathBuf, Vec<PathBuf>) {
    let dir = std::env::temp_dir().join(format!("metasurf-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let pts: Vec<glam::DVec3> = (0..512)
        .map(|k| glam::DVec3::new((k % 8) as f64, ((k / 8) % 8) as f64, (k / 64) as f64) * 0.02)
        .collect();
    let paths = (0..20)
        .map(|k| {
            let path = dir.join(format!("frame_{k}.vtk"));
            if !bad(k, &path, &pts) {
                metasurf_core::formats::vtk::write_vtk_ascii(&path, &pts, None).unwrap();
            }
            path
        })
        .collect();
    (dir, paths)
}

/// The frames are read in parallel, but the error is always that of the first bad file in the
/// sequence's order (here the 11th of 20; the 14th is bad too; neither is among the 8 frames that
/// `Scene::from_files` samples for the area, so the parallel read finds them).
#[test]
fn a_sequence_reports_its_first_bad_file() {
    use metasurf_core::sim::Simulation;
    let (dir, paths) = twenty_frames("first-bad", |k, path, _| {
        let bad = k == 11 || k == 14;
        if bad {
            std::fs::write(path, b"# vtk DataFile Version 3.0\nbad\nASCII\n").unwrap();
        }
        bad
    });
    for _ in 0..5 {
        let scene = Scene::from_files(paths.clone(), 25.0, 1000, 2.0).unwrap();
        let e = Simulation::new(scene).expect_err("frame 11 is bad").to_string();
        assert!(e.contains("frame_11.vtk") && !e.contains("frame_14.vtk"), "{e}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A point flown off in a frame that `Scene::from_files` does not sample (the 11th of 20) is
/// refused too, naming that file and the point, when the sequence is read.
#[test]
fn a_point_far_from_the_rest_in_any_frame_is_named() {
    use metasurf_core::sim::Simulation;
    let (dir, paths) = twenty_frames("far-frame", |k, path, pts| {
        if k == 11 {
            let mut p = pts.to_vec();
            p[300] = glam::DVec3::new(0.0, 9e8, 0.0);
            // Ids in reverse: the error still names the file's point 300, not the id order's.
            let ids: Vec<u64> = (0..p.len() as u64).rev().collect();
            metasurf_core::formats::vtk::write_vtk_ascii_with_ids(path, &p, None, Some(&ids))
                .unwrap();
        }
        k == 11
    });
    let scene = Scene::from_files(paths, 25.0, 1000, 2.0).unwrap();
    let e = Simulation::new(scene).expect_err("frame 11 is spread").to_string();
    std::fs::remove_dir_all(&dir).ok();
    assert!(e.contains("frame_11.vtk") && e.contains("point 300 lies"), "{e}");
}
