//! `lfvoid env` and a closed stdout, end to end: bad outputs and seeds are errors that say what
//! to do, printed once; nothing half-written is left behind; a reader that goes away ends a
//! command quietly.

use std::process::{Command, Stdio};

fn lfvoid() -> Command {
    Command::new(env!("CARGO_BIN_EXE_lfvoid"))
}

fn render(out: &std::path::Path, size: &str) -> std::process::Output {
    lfvoid().args(["env", "render", "--task", "push", "--size", size, "--out"]).arg(out).output().expect("run lfvoid")
}

#[test]
fn an_output_folder_is_an_error_naming_it_and_leaves_no_temporary_file() {
    let dir = tempfile::tempdir().unwrap();
    let folder = dir.path().join("images");
    std::fs::create_dir(&folder).unwrap();
    let output = render(&folder, "32");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(stderr.contains(&format!("{} is a folder", folder.display())), "{stderr}");
    assert_eq!(stderr.matches("Error:").count(), 1, "{stderr}");
    assert!(!stderr.contains("images.tmp"), "{stderr}");
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, ["images"], "left behind: {names:?}");
}

#[test]
fn render_creates_the_output_folders() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("a/b/push.png");
    let output = render(&out, "32");
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    assert!(out.is_file());
}

#[test]
fn a_size_past_the_adapter_cap_is_an_error_naming_the_cap() {
    let dir = tempfile::tempdir().unwrap();
    let output = render(&dir.path().join("big.png"), "16384");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success() && stderr.contains("this adapter's cap"), "{stderr}");
}

#[test]
fn seeds_past_the_largest_are_an_error_not_a_wrap_to_zero() {
    let dir = tempfile::tempdir().unwrap();
    let output = lfvoid()
        .args(["env", "collect", "--task", "led", "--count", "2", "--size", "16", "--first-seed"])
        .arg(u64::MAX.to_string())
        .arg("--out")
        .arg(dir.path())
        .output()
        .expect("run lfvoid");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success() && stderr.contains("use a first seed of at most"), "{stderr}");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "images were written");
}

#[test]
fn info_into_a_closed_pipe_exits_quietly() {
    let mut child = lfvoid().arg("info").stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("run lfvoid");
    // Close the read end before the first line is written (opening the GPU takes a while).
    drop(child.stdout.take());
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "exit {:?}: {stderr}", output.status);
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn camera_and_action_flags_are_taken_and_bad_names_refused_with_the_choices() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rollout");
    let output = lfvoid()
        .args(["env", "rollout", "--task", "led", "--episodes", "1", "--size", "16", "--camera", "front"])
        .args(["--action", "position", "--out"])
        .arg(&out)
        .output()
        .expect("run lfvoid");
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!((metrics["camera"].as_str(), metrics["action"].as_str()), (Some("front"), Some("position")));
    let bad = |args: &[&str]| {
        let output = lfvoid().args(args).arg("--out").arg(dir.path().join("bad")).output().expect("run lfvoid");
        assert!(!output.status.success());
        String::from_utf8_lossy(&output.stderr).into_owned()
    };
    let camera = bad(&["env", "render", "--task", "push", "--size", "16", "--camera", "top"]);
    assert!(camera.contains("use agentview, sideview or front"), "{camera}");
    let action = bad(&["env", "rollout", "--task", "push", "--size", "16", "--action", "joint"]);
    assert!(action.contains("use pose"), "{action}");
}
