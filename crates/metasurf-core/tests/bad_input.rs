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

/// A fresh temporary folder for one test.
fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("metasurf-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A VTU of `n` points: `points` (the `<Points>` DataArray tag), `data` (the `<PointData>`
/// tags) and, where given, appended data of the encoding given.
fn vtu(n: usize, head: &str, points: &str, data: &str, appended: Option<(&str, &[u8])>) -> Vec<u8> {
    let mut b = format!(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" \
         byte_order=\"LittleEndian\"{head}>\n<UnstructuredGrid><Piece NumberOfPoints=\"{n}\" \
         NumberOfCells=\"0\">\n<Points>\n{points}\n</Points>\n<PointData>\n{data}\n</PointData>\n\
         </Piece></UnstructuredGrid>\n"
    )
    .into_bytes();
    if let Some((encoding, bytes)) = appended {
        b.extend(format!("<AppendedData encoding=\"{encoding}\">\n_").as_bytes());
        b.extend(bytes);
        b.extend(b"\n</AppendedData>\n");
    }
    b.extend(b"</VTKFile>\n");
    b
}

fn appended_tag(ty: &str, name: &str, comps: usize, offset: usize) -> String {
    format!(
        "<DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{comps}\" \
         format=\"appended\" offset=\"{offset}\"/>"
    )
}

/// Appended arrays whose blocks share bytes (many tags at one offset once decoded a 515 KB file
/// to 5.5 GiB) are refused naming both arrays, raw or base64; so are arrays that together would
/// decode to far more values than the file's bytes could hold.
#[test]
fn vtu_appended_arrays_that_share_bytes_or_outgrow_the_file_are_refused() {
    use base64::Engine as _;
    // Two points: Float32 × 3 (24 bytes) and UInt8 × 12 (24 bytes) blocks, each with a UInt32
    // byte count; `b` points at `a`'s block.
    let block = |len: u32| [len.to_le_bytes().to_vec(), vec![0u8; len as usize]].concat();
    let raw = [block(24), block(24)].concat();
    let points = appended_tag("Float32", "Points", 3, 0);
    let shared = [appended_tag("UInt8", "a", 12, 28), appended_tag("UInt8", "b", 12, 28)];
    let src = vtu(2, "", &points, &shared[0], Some(("raw", &raw)));
    parse_vtu(&src, "ok.vtu").expect("arrays apart read");
    let src = vtu(2, "", &points, &shared.join("\n"), Some(("raw", &raw)));
    let e = parse_vtu(&src, "j.vtu").unwrap_err().to_string();
    assert!(e.starts_with("j.vtu: byte ") && e.contains("DataArray 'b' at offset 28"), "{e}");
    assert!(e.contains("overlap those of DataArray 'a'"), "{e}");
    // Base64: an array at the points' offset.
    let text = base64::engine::general_purpose::STANDARD.encode(block(24));
    let tags = appended_tag("UInt8", "a", 12, 0);
    let src = vtu(2, "", &points, &tags, Some(("base64", text.as_bytes())));
    let e = parse_vtu(&src, "k.vtu").unwrap_err().to_string();
    assert!(e.starts_with("k.vtu: byte ") && e.contains("DataArray 'a' at offset 0"), "{e}");
    assert!(e.contains("overlap those of DataArray 'Points'"), "{e}");
    // 300 million values declared by a file of a few hundred bytes: refused before decoding.
    let src = vtu(100_000_000, "", &points, "", Some(("raw", &raw)));
    let e = parse_vtu(&src, "l.vtu").unwrap_err().to_string();
    assert!(e.starts_with("l.vtu: byte ") && e.contains("DataArray 'Points'"), "{e}");
    assert!(e.contains("300000000 values") && e.contains("per byte of the file"), "{e}");
}

/// A `CELLS` line's look-ahead for a version 5 `OFFSETS` line restores the line count's memo
/// too: 60,000 empty `CELLS` sections read in linear time (13 s for 90,000 when quadratic), and
/// a later error still names its line.
#[test]
fn vtk_cells_look_ahead_keeps_line_counting_linear() {
    let mut src = String::from(
        "# vtk DataFile Version 3.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 1 float\n0 0 0\n",
    );
    for _ in 0..60_000 {
        src += "CELLS 0 0\n\n";
    }
    src += "BOGUS 1\n";
    let start = std::time::Instant::now();
    let e = parse_vtk(src.as_bytes(), "m.vtk").unwrap_err().to_string();
    let took = start.elapsed();
    assert!(e.starts_with("m.vtk: line 120007: unknown keyword 'BOGUS'"), "{e}");
    assert!(took.as_secs_f64() < 3.0, "60,000 CELLS lines took {took:?}");
}

/// A point count whose byte size passes `isize::MAX` (3 × 6148914691236517205 UInt8 values:
/// `usize::MAX` bytes, where the zlib reader's `want + 1` overflowed) is refused as such.
#[test]
fn a_vtu_array_larger_than_memory_can_address_is_refused() {
    let head = " header_type=\"UInt32\" compressor=\"vtkZLibDataCompressor\"";
    let words: Vec<u8> = [1u32, 12, 12, 11].iter().flat_map(|w| w.to_le_bytes()).collect();
    let points = appended_tag("UInt8", "Points", 3, 0);
    let src = vtu(6148914691236517205, head, &points, "", Some(("raw", &words)));
    let e = parse_vtu(&src, "n.vtu").unwrap_err().to_string();
    assert!(e.starts_with("n.vtu: byte ") && e.contains("DataArray 'Points'"), "{e}");
    assert!(e.contains("overflow") && e.contains(&isize::MAX.to_string()), "{e}");
}

/// A BGEO point of 4 words (x y z w) at `x`.
fn bgeo_point(b: &mut Vec<u8>, x: f32) {
    for v in [x, 0.0, 0.0, 1.0] {
        b.extend(v.to_be_bytes());
    }
}

/// Data after the declared points (a point count one short) are refused with how many bytes
/// follow, not left unread; partio's end marker `00 ff` (or nothing) may follow, and so may the
/// detail attributes partio writes after the points.
#[test]
fn bgeo_bytes_after_the_declared_points_are_refused() {
    let file = |declared: i32, stored: usize, tail: &[u8]| {
        let mut b = bgeo_header(declared, 0);
        (0..stored).for_each(|k| bgeo_point(&mut b, k as f32));
        b.extend(tail);
        b
    };
    for tail in [&[][..], &[0x00, 0xff]] {
        let f = parse_bgeo(&file(3, 3, tail), "ok.bgeo").expect("3 points and the end marker");
        assert_eq!(f.positions.len(), 3);
    }
    let e = parse_bgeo(&file(3, 4, &[0x00, 0xff]), "o.bgeo").unwrap_err().to_string();
    assert!(e.starts_with("o.bgeo: byte 89: 18 bytes follow the 3 points"), "{e}");
    assert!(e.contains("only partio's 2-byte end marker 00 ff may"), "{e}");
    let e = parse_bgeo(&file(3, 3, &[0x00, 0xff, 0x00]), "p.bgeo").unwrap_err().to_string();
    assert!(e.starts_with("p.bgeo: byte 89: 3 bytes follow"), "{e}");
    // A detail attribute (partio's fixed attribute) after the points: read past, not refused.
    let mut b = b"BgeoV".to_vec();
    for v in [5, 2, 0, 0, 0, 0, 0, 0, 1] {
        b.extend(i32::to_be_bytes(v));
    }
    (0..2).for_each(|k| bgeo_point(&mut b, k as f32));
    b.extend(5u16.to_be_bytes());
    b.extend(b"frame");
    b.extend(1u16.to_be_bytes());
    b.extend(1i32.to_be_bytes()); // int
    b.extend(0i32.to_be_bytes()); // default
    b.extend(7i32.to_be_bytes()); // value
    b.extend([0x00, 0xff]);
    let f = parse_bgeo(&b, "q.bgeo").expect("a detail attribute after the points");
    assert_eq!(f.positions.len(), 2);
    b.pop();
    b.extend([0x00, 0x00, 0x00, 0x00]);
    let e = parse_bgeo(&b, "r.bgeo").unwrap_err().to_string();
    assert!(e.starts_with("r.bgeo: byte 94: 5 bytes follow the 2 points"), "{e}");
    assert!(e.contains("and their 1 detail attributes"), "{e}");
}

/// An id given twice in one frame would match particles to the wrong partners across frames:
/// the frame is refused, naming the file and the point that repeats an earlier point's id.
#[test]
fn an_id_repeated_within_a_frame_is_refused_naming_the_point() {
    use metasurf_core::scene::Units;
    use metasurf_core::source::frames::FrameSequence;
    let dir = temp_dir("repeated-id");
    let pts: Vec<glam::DVec3> = (0..64)
        .map(|k| glam::DVec3::new((k % 4) as f64, ((k / 4) % 4) as f64, (k / 16) as f64) * 0.02)
        .collect();
    let mut paths = Vec::new();
    for k in 0..3 {
        let mut ids: Vec<u64> = (0..64).collect();
        if k == 1 {
            ids[40] = 17;
            ids[50] = 17;
        }
        let path = dir.join(format!("rep_{k}.vtk"));
        metasurf_core::formats::vtk::write_vtk_ascii_with_ids(&path, &pts, None, Some(&ids))
            .unwrap();
        paths.push(path);
    }
    let r = FrameSequence::read_within(&paths, 25.0, Units::IDENTITY, None, None);
    let e = r.err().expect("frame 1 repeats an id").to_string();
    std::fs::remove_dir_all(&dir).ok();
    assert!(e.contains("rep_1.vtk: point 40: id 17 repeats that of point 17"), "{e}");
}

/// A second array of one name (which replaced the first) is refused in every reader, naming
/// the place of the second; the VTU reader's `index` → `id` alias still gives way to a real `id`.
#[test]
fn an_attribute_name_given_twice_is_refused_in_every_reader() {
    let head =
        "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 2 float\n0 0 0 1 0 0\n\
                POINT_DATA 2\nSCALARS id int 1\nLOOKUP_TABLE default\n0 1\n";
    for (more, line) in [
        ("SCALARS id int 1\nLOOKUP_TABLE default\n5 5\n", 11),
        ("FIELD f 1\nid 1 2 float\n5 5\n", 12),
    ] {
        let src = format!("{head}{more}");
        let e = parse_vtk(src.as_bytes(), "s.vtk").unwrap_err().to_string();
        assert!(e.starts_with(&format!("s.vtk: line {line}: attribute 'id' appears twice")), "{e}");
    }
    // Cell data of the same name are not point data: no clash.
    let src = format!("{head}CELL_DATA 0\nSCALARS id int 1\nLOOKUP_TABLE default\n");
    parse_vtk(src.as_bytes(), "cells.vtk").expect("cell data apart");
    let ascii = |name: &str, values: &str| {
        format!("<DataArray type=\"Int32\" Name=\"{name}\" format=\"ascii\">{values}</DataArray>")
    };
    let points = "<DataArray type=\"Float32\" NumberOfComponents=\"3\" format=\"ascii\">0 0 0 1 0 0</DataArray>";
    let src = vtu(2, "", points, &[ascii("v", "0 1"), ascii("v", "5 5")].join("\n"), None);
    let e = parse_vtu(&src, "t.vtu").unwrap_err().to_string();
    assert!(e.starts_with("t.vtu: byte ") && e.contains("attribute 'v' appears twice"), "{e}");
    let src = vtu(2, "", points, &[ascii("index", "0 1"), ascii("id", "7 8")].join("\n"), None);
    let f = parse_vtu(&src, "alias.vtu").expect("index, then a real id");
    assert_eq!(f.ids(), Some(vec![7, 8]));
    let src = vtu(2, "", points, &ascii("index", "3 4"), None);
    assert_eq!(parse_vtu(&src, "alias.vtu").expect("index alone").ids(), Some(vec![3, 4]));
    let mut b = bgeo_header(1, 2);
    for _ in 0..2 {
        b.extend(2u16.to_be_bytes());
        b.extend(b"id");
        b.extend(1u16.to_be_bytes());
        b.extend(1i32.to_be_bytes());
        b.extend(0i32.to_be_bytes());
    }
    bgeo_point(&mut b, 0.0);
    b.extend([0u8; 8]);
    let e = parse_bgeo(&b, "u.bgeo").unwrap_err().to_string();
    assert!(e.starts_with("u.bgeo: byte 55: point attribute 'id' appears twice"), "{e}");
}

/// A VTU cut off (at `<PointDa`, inside an ascii DataArray) or with a section or DataArray that
/// never closes is refused: its arrays are not silently lost.
#[test]
fn a_cut_off_vtu_is_refused() {
    let points = "<DataArray type=\"Float32\" NumberOfComponents=\"3\" format=\"ascii\">0 0 0 1 0 0</DataArray>";
    let id = "<DataArray type=\"Int32\" Name=\"id\" format=\"ascii\">0 1</DataArray>";
    let full = String::from_utf8(vtu(2, "", points, id, None)).unwrap();
    parse_vtu(full.as_bytes(), "ok.vtu").expect("whole");
    for cut in ["<PointDa", ">0 1"] {
        let src = &full[..full.find(cut).unwrap() + cut.len()];
        let e = parse_vtu(src.as_bytes(), "v.vtu").unwrap_err().to_string();
        let end = format!("v.vtu: byte {}: the file ends without </VTKFile>", src.len());
        assert!(e.starts_with(&end), "{cut}: {e}");
    }
    let src = full.replacen("</PointData>", "", 1);
    let e = parse_vtu(src.as_bytes(), "w.vtu").unwrap_err().to_string();
    assert!(e.starts_with("w.vtu: byte ") && e.contains("<PointData> has no closing"), "{e}");
    let src = full.replacen("0 1</DataArray>", "0 1", 1);
    let e = parse_vtu(src.as_bytes(), "x.vtu").unwrap_err().to_string();
    assert!(e.starts_with("x.vtu: byte ") && e.contains("'id' has no closing </DataArray>"), "{e}");
    // An empty section written as one tag is no cut.
    let src = full.replacen(&format!("<PointData>\n{id}\n</PointData>"), "<PointData/>", 1);
    parse_vtu(src.as_bytes(), "empty.vtu").expect("<PointData/>");
}

/// Base64 data past the block the header declares are refused, not dropped: characters after
/// an inline uncompressed block, bytes after a zlib block's stream, a zlib block that inflates
/// to other than its declared size.
#[test]
fn vtu_base64_data_past_the_declared_block_are_refused() {
    use base64::Engine as _;
    use std::io::Write as _;
    let b64 = |b: &[u8]| base64::engine::general_purpose::STANDARD.encode(b);
    let inline = |text: &str| {
        format!(
            "<DataArray type=\"Float32\" Name=\"Points\" NumberOfComponents=\"3\" \
             format=\"binary\">{text}</DataArray>"
        )
    };
    let coords: Vec<u8> = [0f32, 0., 0., 1., 0., 0.].iter().flat_map(|x| x.to_le_bytes()).collect();
    // Uncompressed: a byte count of 24, then 24 bytes; 12 bytes more were dropped.
    let block = [24u32.to_le_bytes().to_vec(), coords.clone()].concat();
    parse_vtu(&vtu(2, "", &inline(&b64(&block)), "", None), "ok.vtu").expect("exact");
    let more = [block.clone(), vec![0u8; 12]].concat();
    let e = parse_vtu(&vtu(2, "", &inline(&b64(&more)), "", None), "y.vtu").unwrap_err();
    let e = e.to_string();
    assert!(e.starts_with("y.vtu: byte ") && e.contains("DataArray 'Points'"), "{e}");
    assert!(e.contains("base64"), "{e}");
    let text = format!("{}{}", b64(&block), b64(&[0u8; 12]));
    let e = parse_vtu(&vtu(2, "", &inline(&text), "", None), "z.vtu").unwrap_err().to_string();
    assert!(e.starts_with("z.vtu: byte ") && e.contains("16 base64 characters follow"), "{e}");
    // zlib: one block of 24 bytes; junk after the stream; sizes that lie.
    let zhead = " header_type=\"UInt32\" compressor=\"vtkZLibDataCompressor\"";
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
    z.write_all(&coords).unwrap();
    let packed = z.finish().unwrap();
    let zfile = |sizes: [u32; 3], data: &[u8], name: &str| {
        let head: Vec<u8> = [1, sizes[0], sizes[1], data.len() as u32]
            .iter()
            .flat_map(|w| w.to_le_bytes())
            .collect();
        let _ = sizes[2];
        let text = format!("{}{}", b64(&head), b64(data));
        parse_vtu(&vtu(2, zhead, &inline(&text), "", None), name).map_err(|e| e.to_string())
    };
    zfile([24, 24, 0], &packed, "ok.vtu").expect("exact zlib");
    let junk = [packed.clone(), b"JUNKJUNK".to_vec()].concat();
    let e = zfile([24, 24, 0], &junk, "za.vtu").unwrap_err();
    assert!(e.starts_with("za.vtu: byte ") && e.contains("8 of its"), "{e}");
    assert!(e.contains("follow the end of its compressed stream"), "{e}");
    let e = zfile([0, 0, 0], &packed, "zb.vtu").unwrap_err();
    assert!(e.starts_with("zb.vtu: byte ") && e.contains("inflates past the 0 bytes"), "{e}");
}

/// A path that is not a regular file (a symlink to `/dev/zero` allocated until memory ran out,
/// a FIFO waited forever, a directory) is refused at `open`, naming what it is.
#[cfg(unix)]
#[test]
fn a_path_that_is_not_a_regular_file_is_refused() {
    let dir = temp_dir("not-regular");
    let zero = dir.join("zero.vtk");
    std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
    let fifo = dir.join("pipe.vtu");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status();
    let folder = dir.join("folder.bgeo");
    std::fs::create_dir(&folder).unwrap();
    let mut cases = vec![(zero, "a device"), (folder, "a directory")];
    if made.is_ok_and(|s| s.success()) {
        cases.push((fifo, "a FIFO"));
    }
    for (path, kind) in cases {
        let e = metasurf_core::formats::read(&path).unwrap_err().to_string();
        let name = path.display().to_string();
        assert!(e.starts_with(&format!("{name}: open: the path is {kind}")), "{e}");
        assert!(e.contains("not a regular file"), "{e}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A UTF-8 byte-order mark before `# vtk DataFile` is passed over; a fraction or NaN in an
/// integer array (where ids were dropped silently) is an error naming the line, VTK and VTU.
#[test]
fn a_vtk_bom_is_read_and_fractions_in_integer_arrays_are_refused() {
    let src = "\u{feff}# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 2 float\n\
               0 0 0 1 0 0\nPOINT_DATA 2\nSCALARS id int 1\nLOOKUP_TABLE default\n4 5\n";
    let f = parse_vtk(src.as_bytes(), "bom.vtk").expect("a BOM");
    assert_eq!(f.ids(), Some(vec![4, 5]));
    for bad in ["1.5", "nan"] {
        let src = src.replace("4 5", &format!("4 {bad}"));
        let e = parse_vtk(src.as_bytes(), "aa.vtk").unwrap_err().to_string();
        assert!(e.starts_with(&format!("aa.vtk: line 10: '{bad}' is not an integer (int)")), "{e}");
    }
    let points = "<DataArray type=\"Float32\" NumberOfComponents=\"3\" format=\"ascii\">0 0 0 1 0 0</DataArray>";
    let id = "<DataArray type=\"Int64\" Name=\"id\" format=\"ascii\">0 1.5</DataArray>";
    let e = parse_vtu(&vtu(2, "", points, id, None), "ab.vtu").unwrap_err().to_string();
    assert!(e.starts_with("ab.vtu: byte ") && e.contains("'1.5' is not an integer"), "{e}");
}

/// A VTU array's component count must be a positive whole number where given (0 or a garbled
/// count were read as an empty array or as 1), and `<Points>` must hold one DataArray (a
/// second was ignored).
#[test]
fn vtu_component_counts_and_a_second_points_array_are_refused() {
    let points = "<DataArray type=\"Float32\" NumberOfComponents=\"3\" format=\"ascii\">0 0 0 1 0 0</DataArray>";
    let id = |comps: &str| {
        format!("<DataArray type=\"Int32\" Name=\"id\" {comps}format=\"ascii\">0 1</DataArray>")
    };
    parse_vtu(&vtu(2, "", points, &id(""), None), "ok.vtu").expect("no count: one component");
    parse_vtu(&vtu(2, "", points, &id("NumberOfComponents=\"1\" "), None), "ok.vtu").expect("1");
    for bad in ["0", "-1", "1x", ""] {
        let src = vtu(2, "", points, &id(&format!("NumberOfComponents=\"{bad}\" ")), None);
        let e = parse_vtu(&src, "c.vtu").unwrap_err().to_string();
        assert!(
            e.starts_with("c.vtu: byte ") && e.contains("'id' has NumberOfComponents"),
            "{bad}: {e}"
        );
    }
    let two = format!("{points}\n{points}");
    let e = parse_vtu(&vtu(2, "", &two, &id(""), None), "p.vtu").unwrap_err().to_string();
    assert!(e.starts_with("p.vtu: byte ") && e.contains("more than one DataArray"), "{e}");
}
