#![allow(clippy::unwrap_used)] // a test fails loudly where it unwraps
//! `metasurf view` as a user runs it: the real window under a virtual X display (Xvfb, which
//! `scripts/setup.sh` installs) on whatever adapter there is, compared by FLIP with `render`
//! from the same camera; the message without a display; the key list.

use metasurf_gpu::compare::{flip_mean, Image};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_metasurf"))
}

fn has(program: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {program}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

#[test]
fn the_window_under_xvfb_shows_what_render_draws() {
    if !has("xvfb-run") {
        // CI installs Xvfb (scripts/setup.sh): there its absence is a failure, not a skip.
        assert!(
            std::env::var_os("CI").is_none(),
            "CI is set but xvfb-run is missing: run scripts/setup.sh"
        );
        eprintln!("SKIPPED: no xvfb-run on this machine (scripts/setup.sh installs it)");
        return;
    }
    let dir = std::env::temp_dir().join(format!("metasurf-view-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (shot, render) = (dir.join("window.png"), dir.join("render.png"));
    let common = ["--scene", "lava", "--particles", "2048", "--size", "160x120", "--warmup", "0.3"];
    // The window: paused after the warm-up, no panels, five frames, then its last frame.
    let out = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 640x480x24"])
        .arg(env!("CARGO_BIN_EXE_metasurf"))
        .args(["view", "--paused", "--no-panels", "--frames", "5", "--screenshot"])
        .arg(&shot)
        .args(common)
        .output()
        .expect("xvfb-run runs");
    assert!(
        out.status.success(),
        "view under Xvfb failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = bin().args(["render", "-q", "-o"]).arg(&render).args(common).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (a, b) = (Image::load_png(&render).unwrap(), Image::load_png(&shot).unwrap());
    assert_eq!((b.width, b.height), (160, 120), "the window's frame has the asked size");
    let f = flip_mean(&a, &b).unwrap();
    eprintln!("FLIP of the window's frame against render: {f:.5}");
    assert!(f < 0.01, "the window shows something else than render: FLIP {f}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn without_a_display_the_viewer_says_what_to_do() {
    let out = bin()
        .args(["view", "--scene", "lava"])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("needs a display")
            && err.contains("metasurf render")
            && err.contains("xvfb-run"),
        "{err}"
    );
}

#[test]
fn the_keys_are_listed_and_bad_flags_refused() {
    let out = bin().args(["view", "--keys"]).output().unwrap();
    assert!(out.status.success());
    let keys = String::from_utf8_lossy(&out.stdout);
    for k in ["Space", "screenshot", "recording", "split view", "FLIP", "orbit"] {
        assert!(keys.contains(k), "--keys lacks {k}: {keys}");
    }
    for bad in [
        &["view", "--warmup", "-1"][..],
        &["view", "--size", "0x10"],
        &["view", "--eye", "1,1,1", "--target", "1,1,1"],
        &["view", "--out-dir", "/nonexistent/folder"],
    ] {
        let out =
            bin().args(bad).env_remove("DISPLAY").env_remove("WAYLAND_DISPLAY").output().unwrap();
        assert!(!out.status.success(), "{bad:?} was accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("needs a display"), "{bad:?} got as far as the window: {err}");
    }
}

#[test]
fn headless_frames_report_their_time() {
    let out = bin()
        .args([
            "view",
            "--headless",
            "--scene",
            "lava",
            "--particles",
            "1024",
            "--size",
            "96x64",
            "--frames",
            "3",
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("3 frames at 96x64") && text.contains("ms per frame median"), "{text}");
}
