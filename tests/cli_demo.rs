//! `lfvoid demo` end to end at its smallest settings: every stage's files exist in the layout the
//! other commands use, the summary is a readable picture, the README names the model, and bad
//! settings are errors naming the flag.

use std::path::Path;
use std::process::Command;

use lfvoid::diffusion::image::RgbImage;

fn lfvoid() -> Command {
    Command::new(env!("CARGO_BIN_EXE_lfvoid"))
}

#[test]
fn the_smallest_demo_writes_every_stage_and_a_readable_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let output = lfvoid()
        .args(["demo", "--task", "led", "--sources", "1", "--steps", "2", "--inner-steps", "1"])
        .args(["--epochs", "1", "--trajectories", "1", "--out"])
        .arg(&out)
        .output()
        .expect("run lfvoid");
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    for file in [
        "model/unet/config.json",
        "sources/led_00000.png",
        "sources/led_00000.json",
        "real-goals/led_00000.png",
        "sources-64/led_00000.png",
        "goals/led_00000.png",
        "goals/84/led_00000.png",
        "goals/manifest.json",
        "attention-maps.png",
        "reward-curve/curve.png",
        "reward-curve/curves.json",
        "summary.png",
        "README.md",
    ] {
        assert!(out.join(file).is_file(), "missing {file}");
    }
    let summary = RgbImage::read_png(&out.join("summary.png")).expect("a readable PNG");
    assert!(summary.width >= 900 && summary.height >= 600, "{}x{}", summary.width, summary.height);
    let distinct: std::collections::HashSet<&[u8]> = summary.pixels.chunks(3).collect();
    assert!(distinct.len() > 1000, "the summary holds {} colours: pictures are missing", distinct.len());
    let readme = std::fs::read_to_string(out.join("README.md")).unwrap();
    for expected in ["noise by construction", "--model", "lfvoid goals --preset led-sim", "summary.png"] {
        assert!(readme.contains(expected), "README lacks {expected:?}:\n{readme}");
    }
}

fn refused(args: &[&str], flag: &str, out: &Path) {
    let output = lfvoid().arg("demo").args(args).arg("--out").arg(out).output().expect("run lfvoid");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success(), "{args:?} was accepted");
    assert!(stderr.contains(flag), "{args:?}: the error does not name {flag}:\n{stderr}");
    assert!(!out.join("sources").exists(), "{args:?}: work began before the settings were checked");
}

#[test]
fn bad_settings_are_errors_naming_the_flag_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    refused(&["--sources", "0"], "--sources", &out);
    refused(&["--size", "60"], "--size", &out);
    refused(&["--steps", "1"], "--steps", &out);
    refused(&["--model", "/no/such/model"], "/no/such/model", &out);
}
