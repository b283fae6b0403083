//! The `metasurf` binary end to end: JSON output, export files that suffice to recompute the
//! metrics independently, and clear errors for bad input.

use metasurf_core::atoms::{AtomIndex, AtomStructure, Atoms};
use metasurf_core::field::{Field, FieldParams};
use metasurf_core::formats::ply::read_ply;
use metasurf_core::quality::metrics::{adherence, on_surface_rms_max};
use metasurf_core::DVec3;
use std::path::Path;
use std::process::Command;

fn metasurf(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_metasurf")).args(args).output().expect("runs")
}

/// A fresh folder for one test's files (remove it at the end).
fn scratch_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("metasurf-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// `render --scene lava` with `extra` flags, quiet, writing `-o out`.
fn render_lava(extra: &[&str], out: &Path) -> std::process::Output {
    let mut args = vec!["render", "--scene", "lava"];
    args.extend(extra);
    args.extend(["-q", "-o", out.to_str().expect("utf-8 path")]);
    metasurf(&args)
}

/// Width and height of a PNG file, after checking its signature: big-endian u32 at bytes 16..24
/// of the IHDR chunk.
fn png_size(path: impl AsRef<Path>) -> (u32, u32) {
    let bytes = std::fs::read(path).expect("the PNG");
    assert_eq!(&bytes[1..4], b"PNG");
    let be = |at: usize| u32::from_be_bytes(bytes[at..at + 4].try_into().expect("4 bytes"));
    (be(16), be(20))
}

/// `simulate --json` on `lava` with 512 particles, frames every 0.1 s; asserts success.
fn lava_json(steps: &str, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["simulate", "--scene", "lava", "--steps", steps, "--frame-interval", "0.1"];
    args.extend(["--particles", "512", "--json", "-q"]);
    args.extend(extra);
    let out = metasurf(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

#[test]
fn simulate_json_has_the_documented_shape() {
    let v = lava_json("20", &[]);
    assert_eq!(v["scene"], "lava");
    assert!(
        v["params"]["h_a"].as_f64().is_some() && v["params"]["splat_radius"].as_f64().is_some()
    );
    let frames = v["frames"].as_array().expect("frames");
    assert_eq!(frames.len(), 3, "t = 0, 0.1, 0.2");
    for f in frames {
        for key in [
            "t",
            "count",
            "adherence_rms",
            "adherence_max",
            "hole_fraction",
            "holes_enclosed",
            "uniformity_cv",
        ] {
            assert!(f[key].is_number(), "frame lacks {key}: {f}");
        }
        assert_eq!(f["count"], 512);
    }
}

#[test]
fn exported_files_suffice_to_recompute_adherence() {
    let dir = std::env::temp_dir().join(format!("metasurf-export-{}", std::process::id()));
    let d = dir.to_str().expect("utf-8 path");
    let report = lava_json("10", &["--export", d]);
    let params: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("params.json")).expect("params.json"))
            .expect("json");
    let fp = FieldParams {
        h_a: params["h_a"].as_f64().expect("h_a"),
        s_a: params["s_a"].as_f64().expect("s_a"),
        iso: params["iso"].as_f64().expect("iso"),
    };
    for key in ["h_p", "s_p", "splat_radius"] {
        assert!(params[key].as_f64().is_some(), "params.json lacks {key}");
    }
    let (names, atoms) =
        read_ply(&std::fs::read(dir.join("atoms_0001.ply")).expect("atoms ply")).expect("valid");
    assert_eq!(names, ["x", "y", "z", "vx", "vy", "vz"]);
    let (names, surf) =
        read_ply(&std::fs::read(dir.join("surface_0001.ply")).expect("surface ply"))
            .expect("valid");
    assert_eq!(names, ["x", "y", "z", "nx", "ny", "nz", "density"]);
    assert_eq!(surf.len(), 512);
    let atoms = Atoms {
        pos: atoms.iter().map(|r| DVec3::new(r[0], r[1], r[2])).collect(),
        vel: atoms.iter().map(|r| DVec3::new(r[3], r[4], r[5])).collect(),
    };
    let index = AtomIndex::build(&atoms, fp.h_a, AtomStructure::BruteForce);
    let pos: Vec<DVec3> = surf.iter().map(|r| DVec3::new(r[0], r[1], r[2])).collect();
    // Adherence over the particles on the surface: within the scene's rescue distance.
    let off = params["scene"]["surface"]["rescue_distance"].as_f64().expect("rescue_distance");
    let (rms, max) = on_surface_rms_max(&adherence(&Field::new(fp, &index), &pos), off);
    let frame = &report["frames"][1];
    assert!((rms - frame["adherence_rms"].as_f64().expect("rms")).abs() <= 1e-12 * (1.0 + rms));
    assert!((max - frame["adherence_max"].as_f64().expect("max")).abs() <= 1e-12 * (1.0 + max));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_bad_scene_file_is_named_with_its_line() {
    let path = std::env::temp_dir().join(format!("metasurf-bad-{}.toml", std::process::id()));
    std::fs::write(&path, "name = \"x\"\n[field]\nh_a = 0.1\ns_a = 1.0\niso = \"high\"\n")
        .expect("write");
    let out = metasurf(&["simulate", "--scene", path.to_str().expect("utf-8"), "--steps", "1"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(path.to_str().expect("utf-8")) && err.contains("line 5"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    std::fs::remove_file(&path).ok();
    let out = metasurf(&["simulate", "--scene", "no-such-scene"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown scene 'no-such-scene'"));
}

/// `render` writes a PNG of the asked size (on whatever adapter there is), and `simulate --gpu`
/// gives the same JSON shape as the CPU path; bad render arguments fail with a clear message.
#[test]
fn render_writes_a_png_and_gpu_simulate_reports_its_device() {
    let dir = scratch_dir("render");
    let png = dir.join("lava.png");
    let out = render_lava(&["--size", "48x32", "--warmup", "0.1", "--particles", "512"], &png);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(png_size(&png), (48, 32));
    let v = lava_json("10", &["--gpu"]);
    assert!(v["device"].as_str().expect("device").contains("grid / grid"), "{}", v["device"]);
    assert_eq!(v["frames"][1]["count"], 512);
    for (args, needle) in [
        (vec!["render", "-o", "x.jpg"], "write .png"),
        (vec!["render", "--size", "0x10"], "1..8192"),
        (vec!["render", "--frames", "3", "-o", "x.png"], "%04d"),
    ] {
        let out = metasurf(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(needle), "{args:?}: {err}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// `render --method mc` and `--splats raster` write PNGs; `compare --json` reports every method
/// (three splat back ends, each marching-cubes resolution, the ray tracer) and writes the
/// two-row picture (images above, FLIP maps below).
#[test]
fn render_methods_and_compare_report_every_method() {
    let dir = scratch_dir("compare");
    let path = |name: &str| dir.join(name).to_str().expect("utf-8 path").to_string();
    let common = ["--scene", "glass", "--size", "40x24", "--warmup", "0.05", "-q"];
    for (extra, name) in [
        (vec!["--method", "mc", "--mc-res", "16"], "mc.png"),
        (vec!["--splats", "raster", "--adaptive-size", "2"], "raster.png"),
    ] {
        let out_path = path(name);
        let mut args = vec!["render"];
        args.extend(common);
        args.extend(extra);
        args.extend(["-o", &out_path]);
        let out = metasurf(&args);
        assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
        assert_eq!(png_size(&out_path).0, 40);
    }
    let png = path("compare.png");
    let mut args = vec!["compare", "--mc-res", "8,16", "--json", "-o", &png];
    args.extend(common.iter().filter(|a| **a != "-q"));
    let out = metasurf(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let methods: Vec<&str> = v["rows"]
        .as_array()
        .expect("rows")
        .iter()
        .map(|r| r["method"].as_str().expect("method"))
        .collect();
    assert_eq!(
        methods,
        [
            "points (atomic)",
            "points (raster)",
            "points (tiled)",
            "points (tiled, field normals)",
            "mc 8³",
            "mc 16³",
            "raytrace"
        ]
    );
    for r in v["rows"].as_array().expect("rows") {
        let f = r["flip_mean"].as_f64().expect("flip");
        let h = r["holes_pct"].as_f64().expect("holes");
        assert!((0.0..=1.0).contains(&f) && (0.0..=100.0).contains(&h), "{r}");
    }
    // Points, two marching cubes, ray traced: 4 panels of 40×24, over 2 rows.
    assert_eq!(png_size(&png), (160, 48));
    assert_eq!(v["live"], false, "glass is not a pbf scene");
    // A pbf scene is compared live, its fluid stepped on the GPU as `render` steps it (the
    // CPU twin at full size would take minutes for the warm-up alone).
    let png_live = path("compare-live.png");
    let out = metasurf(&[
        "compare",
        "--scene",
        "dam-break-large",
        "--fluid-atoms",
        "3000",
        "--size",
        "40x24",
        "--warmup",
        "0.05",
        "--mc-res",
        "8",
        "--json",
        "-o",
        &png_live,
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(v["live"], true, "{v}");
    assert_eq!(png_size(&png_live), (120, 48));
    let out = metasurf(&["compare", "--mc-res", "1", "--size", "8x8", "--warmup", "0"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("2..1024"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `render -o out.mp4` encodes through ffmpeg where it is installed, and otherwise stops at once
/// with a message that names ffmpeg.
#[test]
fn render_mp4_uses_ffmpeg_or_says_it_is_missing() {
    let dir = scratch_dir("mp4");
    let mp4 = dir.join("lava.mp4");
    let extra = ["--size", "32x32", "--warmup", "0.05", "--frames", "3", "--particles", "256"];
    let out = render_lava(&extra, &mp4);
    let have_ffmpeg =
        Command::new("ffmpeg").arg("-version").output().is_ok_and(|o| o.status.success());
    if have_ffmpeg {
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        assert!(std::fs::metadata(&mp4).expect("the MP4").len() > 0);
    } else {
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains("needs ffmpeg"), "{err}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Nonsense flags are refused before any work, with the flag named (issue 11); the README's
/// `--eye=x,y,z` form is accepted.
#[test]
fn nonsense_flags_are_refused_before_any_work() {
    let dir = scratch_dir("flags");
    let missing = dir.join("no-such-folder").join("out.json");
    let missing = missing.to_str().expect("utf-8");
    for (args, says) in [
        (vec!["simulate", "--particles", "1000000000"], "--particles must be within"),
        (vec!["simulate", "--particles", "0"], "--particles must be"),
        (vec!["simulate", "--input", "x.vtk", "--particles", "0"], "--particles must be"),
        (vec!["simulate", "--seconds", "1e300"], "--seconds"),
        (vec!["simulate", "--steps", "18446744073709551615"], "--steps"),
        (vec!["simulate", "--input", "x.vtk", "--fps", "1e-300"], "--fps must be within"),
        (vec!["simulate", "--steps", "1", "-o", missing], "does not exist"),
        (vec!["render", "--frames", "0"], "--frames must be within"),
        (vec!["render", "--eye", "nan,0,0"], "every coordinate must be finite"),
        (vec!["render", "--eye=1,2,3", "--target", "1,2,3"], "coincide"),
        (vec!["render", "--eye=-1,2", "-o", "x.png"], "give three numbers"),
        (vec!["render", "--scene", "lava", "--fluid-atoms", "1000"], "no [sph] fluid"),
        (vec!["simulate", "--scene", "drop-pool", "--fluid-atoms", "10"], "--fluid-atoms must be"),
        (vec!["simulate", "--fate-interval=-1"], "--fate-interval must be within"),
        (vec!["simulate", "--fate-interval", "nan"], "--fate-interval must be within"),
        (vec!["bench", "--fate-every", "0"], "--fate-every"),
    ] {
        let out = metasurf(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} succeeded");
        assert!(err.contains(says) && !err.contains("panicked"), "{args:?}: {err}");
    }
}

/// A `pbf` scene runs all on the GPU under `simulate --gpu` (and says so), and on the CPU
/// without it; `bench --fluid` and `bench --live` give their tables.
#[test]
fn a_pbf_scene_runs_on_the_gpu_and_the_fluid_benches_report() {
    let dir = scratch_dir("pbf");
    let scene = dir.join("pbf.toml");
    std::fs::write(
        &scene,
        "name = \"pbf\"\ndt = 0.01\n[field]\nh_a = 0.05\ns_a = 1.5625e-5\niso = 0.5\n\
         [surface]\ncount = 1024\nspacing = 0.0105\n[sph]\nsolver = \"pbf\"\n\
         [sph.fluid]\nspacing = 0.025\ngravity = [0.0, -9.81, 0.0]\n\
         [sph.container]\nkind = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [0.4, 0.4, 0.2]\n\
         [[sph.fill]]\nshape = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [0.15, 0.2, 0.2]\n",
    )
    .expect("scene file");
    let path = scene.to_str().expect("utf-8 path");
    for gpu in [true, false] {
        let mut args = vec!["simulate", "--scene", path, "--steps", "5", "--json", "-q"];
        if gpu {
            args.push("--gpu");
        }
        let out = metasurf(&args);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
        let device = v["device"].as_str().expect("device");
        assert_eq!(device.ends_with("fluid on the GPU"), gpu, "{device}");
        let last = &v["frames"].as_array().expect("frames")[1];
        assert!(last["adherence_rms"].as_f64().is_some_and(f64::is_finite), "{last}");
    }
    // A scene at scale made coarse enough for this machine: about 1,500 atoms, all on the GPU.
    let out = metasurf(&[
        "simulate",
        "--scene",
        "dam-break-large",
        "--fluid-atoms",
        "1500",
        "--steps",
        "2",
        "--gpu",
        "--json",
        "-q",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let atoms = v["atoms"].as_u64().expect("atoms");
    assert!((1000..=2250).contains(&atoms), "{atoms} atoms for about 1,500");
    for bench in ["--fluid", "--live"] {
        let out = metasurf(&["bench", bench, "--quick", "--steps", "2", "-q"]);
        assert!(out.status.success(), "{bench}: {}", String::from_utf8_lossy(&out.stderr));
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains("| atoms |") || text.contains("| scene |"), "{bench}: {text}");
    }
    std::fs::remove_dir_all(&dir).ok();
}
