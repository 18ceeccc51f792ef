//! `lfvoid reward-curve` end to end at a tiny size: real goals against random-policy frames,
//! scored along scripted LED episodes and along episodes saved by `lfvoid env rollout
//! --save-frames`; curves.json's shape (every curve starts at 0, one statistic per trajectory)
//! and curve.png; bad negatives refused. The acceptance figures (84x84, 30 epochs) are in the
//! README.

use std::path::Path;
use std::process::{Command, Output};

fn lfvoid(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lfvoid")).args(args).output().expect("run lfvoid")
}

fn ok(output: &Output) {
    assert!(output.status.success(), "stderr: {}", String::from_utf8_lossy(&output.stderr));
}

fn curve(positives: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "reward-curve",
        "--task",
        "led",
        "--positives",
        positives.to_str().unwrap(),
        "--negatives",
        "random:8",
        "--epochs",
        "2",
        "--batch",
        "4",
        "--hidden-dim",
        "16",
        "--size",
        "24",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    lfvoid(&args)
}

fn read_curves(out: &Path) -> serde_json::Value {
    assert!(std::fs::read(out.join("curve.png")).unwrap().starts_with(b"\x89PNG"));
    serde_json::from_str(&std::fs::read_to_string(out.join("curves.json")).unwrap()).unwrap()
}

#[test]
fn reward_curve_scores_scripted_and_saved_episodes() {
    let dir = tempfile::tempdir().unwrap();
    let goals = dir.path().join("goals");
    for seed in ["0", "1", "2", "3"] {
        let png = goals.join(format!("{seed}.png"));
        ok(&lfvoid(&[
            "env",
            "render",
            "--task",
            "led",
            "--goal",
            "--seed",
            seed,
            "--size",
            "24",
            "--out",
            png.to_str().unwrap(),
        ]));
    }

    let scripted = dir.path().join("scripted");
    ok(&curve(&goals, &scripted, &["--trajectories", "2"]));
    let result = read_curves(&scripted);
    let trajectories = result["trajectories"].as_array().unwrap();
    assert_eq!(trajectories.len(), 2, "{result}");
    for t in trajectories {
        assert!(t.as_array().unwrap().len() > 2 && t[0].as_f64() == Some(0.0), "curves start at 0: {t}");
    }
    for key in ["spearman", "rise", "seeds"] {
        assert_eq!(result[key].as_array().map(Vec::len), Some(2), "{key}: {result}");
    }
    assert!(result["spearman"].as_array().unwrap().iter().all(|s| s.as_f64().is_some_and(|s| s.abs() <= 1.0)));
    assert!(result["auc"].as_f64().is_some_and(|a| (0.0..=1.0).contains(&a)), "{result}");

    let episodes = dir.path().join("episodes");
    let e = episodes.to_str().unwrap();
    ok(&lfvoid(&["env", "rollout", "--task", "led", "--episodes", "1", "--size", "24", "--save-frames", "--out", e]));
    assert!(episodes.join("episode_000/frame_0000.png").exists());
    let saved = dir.path().join("saved");
    ok(&curve(&goals, &saved, &["--episodes", e]));
    let result = read_curves(&saved);
    assert_eq!(result["seeds"], serde_json::json!([null]), "{result}");

    let refused =
        lfvoid(&["reward-curve", "--task", "led", "--positives", "x", "--negatives", "random:many", "--out", "y"]);
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success() && stderr.contains("random:N"), "{stderr}");
}

#[test]
fn reward_curve_scores_frames_by_the_clip_score_of_a_prompt() {
    let dir = tempfile::tempdir().unwrap();
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/clip/clip-b/model");
    let out = dir.path().join("clip");
    let o = out.to_str().unwrap();
    let args = ["reward-curve", "--task", "led", "--clip-model", model, "--prompt", "a green light", "--size", "24"];
    ok(&lfvoid(&[&args[..], &["--trajectories", "2", "--out", o]].concat()));
    let result = read_curves(&out);
    assert!(result["final_loss"].is_null(), "nothing is trained: {result}");
    assert_eq!(result["request"]["scorer"]["clip"]["prompt"], "a green light", "{result}");
    let trajectories = result["trajectories"].as_array().unwrap();
    assert_eq!(trajectories.len(), 2, "{result}");
    for t in trajectories {
        let t = t.as_array().unwrap();
        assert!(t[0].as_f64() == Some(0.0), "curves start at 0: {t:?}");
        // Cosines differ by at most 2; the light turning green moves them.
        assert!(t.iter().all(|v| v.as_f64().is_some_and(|v| v.abs() <= 2.0)), "{t:?}");
        assert!(t.iter().any(|v| v.as_f64() != Some(0.0)), "the frames score apart: {t:?}");
    }

    let both = lfvoid(&[&args[..], &["--positives", "x", "--negatives", "random:4", "--out", o]].concat());
    assert!(!both.status.success(), "a CLIP curve trains no classifier, so it takes no positives");
    let alone = lfvoid(&["reward-curve", "--task", "led", "--clip-model", model, "--out", o]);
    let stderr = String::from_utf8_lossy(&alone.stderr);
    assert!(!alone.status.success() && stderr.contains("--prompt"), "{stderr}");
}
