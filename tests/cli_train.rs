//! `lfvoid train` and `lfvoid plot` end to end on a real task at a tiny size: the run folder's
//! files, a resumed run equal to an uninterrupted one, a resume with other settings refused, and
//! the learning curve drawn; checkpoints that change nothing (taken or not, resumed after a run's
//! end or after an interrupt, through the stop flag or a real SIGTERM: the same evaluations and
//! the same weights); a goal set's manifest as the discriminator's positives, and goals missing
//! or absent refused.

use std::path::Path;
use std::process::{Command, Output};

mod rl_goal_set;

fn lfvoid(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lfvoid")).args(args).output().expect("run lfvoid")
}

const REAL_GOALS: &[&str] = &["--reward", "real-goals"];

fn train(out: &Path, frames: &str, extra: &[&str]) -> Output {
    train_with(out, frames, "8", REAL_GOALS, extra)
}

/// A tiny LED run: 24x24 frames, batch `batch`, 12 seed frames, an evaluation and a checkpoint
/// every 20 frames.
fn train_with(out: &Path, frames: &str, batch: &str, reward: &[&str], extra: &[&str]) -> Output {
    let args = run_args(out, frames, batch, reward, Cadence { eval_every: "20", checkpoint_every: "20" }, extra);
    lfvoid(&args.iter().map(String::as_str).collect::<Vec<_>>())
}

/// The arguments of [`train_with`], a checkpoint every `checkpoint_every` frames.
/// How often a test run evaluates and checkpoints, in frames (`0`: never checkpoints).
#[derive(Clone, Copy)]
struct Cadence<'a> {
    eval_every: &'a str,
    checkpoint_every: &'a str,
}

fn run_args(
    out: &Path,
    frames: &str,
    batch: &str,
    reward: &[&str],
    cadence: Cadence<'_>,
    extra: &[&str],
) -> Vec<String> {
    let out = out.to_str().unwrap();
    let mut args = vec!["train", "--task", "led"];
    args.extend_from_slice(reward);
    args.extend_from_slice(&[
        "--frames",
        frames,
        "--seed",
        "3",
        "--size",
        "24",
        "--batch-size",
        batch,
        "--seed-frames",
        "12",
        "--eval-every",
        cadence.eval_every,
        "--eval-episodes",
        "1",
        "--checkpoint-every",
        cadence.checkpoint_every,
        "--replay-capacity",
        "400",
        "--hidden-dim",
        "16",
        "--ensemble-size",
        "2",
        "--log-every",
        "10",
        "--out",
        out,
    ]);
    args.extend_from_slice(extra);
    args.into_iter().map(String::from).collect()
}

fn ok(output: &Output) {
    assert!(output.status.success(), "stderr: {}", String::from_utf8_lossy(&output.stderr));
}

/// eval.jsonl without the wall-clock column.
fn evaluations(run: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(run.join("eval.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            v.as_object_mut().unwrap().remove("wall_seconds");
            v
        })
        .collect()
}

#[test]
fn train_writes_its_run_folder_resumes_exactly_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let (whole, split) = (dir.path().join("whole"), dir.path().join("split"));
    ok(&train(&whole, "40", &[]));
    for file in ["config.json", "eval.jsonl", "train.jsonl", "replay.frames", "checkpoint/actor.safetensors"] {
        assert!(whole.join(file).exists(), "{file} missing");
    }
    let evals = evaluations(&whole);
    assert_eq!(evals.iter().map(|e| e["frames"].as_u64().unwrap()).collect::<Vec<_>>(), [0, 20, 40]);
    for key in ["success_rate", "mean_markers_wiped", "mean_return", "mean_learned_reward"] {
        assert!(evals[2][key].is_number(), "{key} in {}", evals[2]);
    }
    let train_log = std::fs::read_to_string(whole.join("train.jsonl")).unwrap();
    assert!(train_log.contains("critic_loss") && train_log.contains("classifier_accuracy_goals"), "{train_log}");

    ok(&train(&split, "20", &[]));
    ok(&train(&split, "40", &["--resume"]));
    assert_eq!(evaluations(&split), evals, "a resumed run evaluates as the uninterrupted one");
    for file in ["actor.safetensors", "critic.safetensors", "ensemble.safetensors"] {
        let same = std::fs::read(whole.join("checkpoint").join(file)).unwrap()
            == std::fs::read(split.join("checkpoint").join(file)).unwrap();
        assert!(same, "{file} differs between the resumed and the uninterrupted run");
    }

    let other = train_with(&split, "60", "4", REAL_GOALS, &["--resume"]);
    let stderr = String::from_utf8_lossy(&other.stderr);
    assert!(!other.status.success() && stderr.contains("batch_size"), "{stderr}");
    let again = train(&split, "60", &[]);
    assert!(!again.status.success(), "an existing run is not overwritten without --resume");
    let fresh = dir.path().join("fresh");
    let nothing = train(&fresh, "20", &["--resume"]);
    let stderr = String::from_utf8_lossy(&nothing.stderr);
    assert!(!nothing.status.success() && stderr.contains("no checkpoint"), "{stderr}");
    assert!(!fresh.join("config.json").exists(), "a refused resume writes nothing");
    // 50 frames with a checkpoint every 20: the last one is at 50, where the run ended.
    ok(&train(&split, "50", &["--resume"]));
    let state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(split.join("checkpoint/state.json")).unwrap()).unwrap();
    assert_eq!(state["counters"]["frames"].as_u64(), Some(50), "a run checkpoints when it reaches --frames");

    let png = dir.path().join("curve.png");
    ok(&lfvoid(&[
        "plot",
        whole.to_str().unwrap(),
        split.to_str().unwrap(),
        "--metric",
        "mean_return",
        "--out",
        png.to_str().unwrap(),
    ]));
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
}

#[test]
fn train_takes_a_goal_manifest_and_refuses_missing_goals() {
    let dir = tempfile::tempdir().unwrap();
    let manifest = rl_goal_set::goal_set(&dir.path().join("goals"), &[[250, 40, 40], [40, 250, 40], [40, 40, 250]], 1);
    let run = dir.path().join("run");
    let goals = ["--reward", "goals", "--goals", manifest.to_str().unwrap()];
    // Evaluations cost an episode each; three cover the cadence.
    let cadence = Cadence { eval_every: "60", checkpoint_every: "20" };
    ok(&lfvoid(&run_args(&run, "120", "8", &goals, cadence, &[]).iter().map(String::as_str).collect::<Vec<_>>()));
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("config.json")).unwrap()).unwrap();
    assert_eq!(config["goals"].as_str(), manifest.to_str(), "{config}");
    let evals = evaluations(&run);
    assert_eq!(
        evals.iter().map(|e| e["frames"].as_u64().unwrap()).collect::<Vec<_>>(),
        (0..=120).step_by(60).collect::<Vec<_>>()
    );
    assert!(evals.iter().all(|e| e["mean_learned_reward"].as_f64().is_some_and(f64::is_finite)), "{evals:?}");
    let last: serde_json::Value =
        serde_json::from_str(std::fs::read_to_string(run.join("train.jsonl")).unwrap().lines().last().unwrap())
            .unwrap();
    let accuracy = last["classifier_accuracy_goals"].as_f64();
    assert!(accuracy.is_some_and(|a| (0.0..=1.0).contains(&a)), "held-out goals scored: {last}");
    assert!(last["updates"].as_u64().is_some_and(|u| u > 0), "the agent updated: {last}");

    let refused = |reward: &[&str], says: &str| {
        let output = train_with(&dir.path().join(says.replace(' ', "-")), "40", "8", reward, &[]);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success() && stderr.contains(says), "{reward:?}: {stderr}");
    };
    refused(&["--reward", "goals"], "needs --goals");
    let nowhere = dir.path().join("nowhere");
    refused(&["--reward", "goals", "--goals", nowhere.to_str().unwrap()], "no such folder");
}

#[test]
fn train_rewards_the_clip_score_of_a_prompt() {
    let dir = tempfile::tempdir().unwrap();
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/clip/clip-b/model");
    let run = dir.path().join("run");
    let clip = ["--reward", "clip", "--clip-model", model, "--prompt", "a green light on a table"];
    ok(&train_with(&run, "40", "8", &clip, &[]));
    // A cosine per step: the evaluations' mean lies in [-1, 1], and the agent updated on it.
    let evals = evaluations(&run);
    assert!(evals.iter().all(|e| e["mean_learned_reward"].as_f64().is_some_and(|r| r.abs() <= 1.0)), "{evals:?}");
    let last: serde_json::Value =
        serde_json::from_str(std::fs::read_to_string(run.join("train.jsonl")).unwrap().lines().last().unwrap())
            .unwrap();
    assert!(last["updates"].as_u64().is_some_and(|u| u > 0), "the agent updated: {last}");
    // A 3-step return of cosines, each in [-1, 1].
    let batch_reward = last["batch_reward"].as_f64().unwrap();
    assert!(batch_reward.abs() <= 3.0 && batch_reward != 0.0, "{last}");
    assert!(last["classifier_accuracy_goals"].is_null(), "no classifier is trained: {last}");

    let refused = |reward: &[&str], says: &str| {
        let output = train_with(&dir.path().join(says.replace(' ', "-")), "40", "8", reward, &[]);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success() && stderr.contains(says), "{reward:?}: {stderr}");
    };
    refused(&["--reward", "clip", "--clip-model", model], "needs --clip-model DIR");
    let nowhere = dir.path().join("nowhere");
    refused(&["--reward", "clip", "--clip-model", nowhere.to_str().unwrap(), "--prompt", "a"], "CLIP model");
}

/// The run's trained weights, file by file.
fn weights(run: &Path) -> Vec<(String, Vec<u8>)> {
    ["encoder", "actor", "critic", "critic_target", "ensemble"]
        .iter()
        .map(|name| {
            let file = format!("{name}.safetensors");
            let bytes = std::fs::read(run.join("checkpoint").join(&file)).unwrap();
            (file, bytes)
        })
        .collect()
}

/// train.jsonl without the wall-clock columns.
fn train_lines(run: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(run.join("train.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            for clock in ["wall_seconds", "frames_per_second", "updates_per_second"] {
                v.as_object_mut().unwrap().remove(clock);
            }
            v
        })
        .collect()
}

/// Asserts that run `b` logged what run `a` logged and ended with its weights.
fn same_run(a: &Path, b: &Path, what: &str) {
    assert_eq!(evaluations(b), evaluations(a), "{what}: the evaluations differ");
    assert_eq!(train_lines(b), train_lines(a), "{what}: the training logs differ");
    for ((file, x), (_, y)) in weights(a).iter().zip(weights(b)) {
        assert!(*x == y, "{what}: {file} differs");
    }
}

fn checkpointed_frames(run: &Path) -> u64 {
    let state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("checkpoint/state.json")).unwrap()).unwrap();
    state["counters"]["frames"].as_u64().unwrap()
}

/// The run's arguments as `lfvoid train` parses them.
#[derive(clap::Parser)]
struct Parsed {
    #[command(flatten)]
    config: lfvoid::rl::config::RunConfig,
    #[arg(long)]
    out: std::path::PathBuf,
}

#[test]
fn checkpoints_interrupts_and_resumes_change_nothing() {
    use clap::Parser;
    use std::sync::atomic::AtomicBool;

    let dir = tempfile::tempdir().unwrap();
    // A learned reward from a small goal set (real goals would render 1024 images per run).
    let manifest = rl_goal_set::goal_set(&dir.path().join("goals"), &[[250, 40, 40], [40, 250, 40]], 1);
    let goals = ["--reward", "goals", "--goals", manifest.to_str().unwrap()];
    // Evaluated at the start and the end only: every run below ends at 40 frames.
    let cadence = |checkpoint_every| Cadence { eval_every: "40", checkpoint_every };
    let run = |name: &str, frames: &str, every: &'static str, extra: &[&str]| {
        let out = dir.path().join(name);
        let args = run_args(&out, frames, "8", &goals, cadence(every), extra);
        (out, lfvoid(&args.iter().map(String::as_str).collect::<Vec<_>>()))
    };
    // LED's episodes last 100 agent steps: every checkpoint of these runs falls inside one.
    let (plain, output) = run("plain", "40", "0", &[]);
    ok(&output);
    let (every, output) = run("every", "40", "10", &[]);
    ok(&output);
    same_run(&plain, &every, "a checkpoint every 10 frames");

    let (split, output) = run("split", "20", "0", &[]);
    ok(&output);
    ok(&run("split", "40", "0", &["--resume"]).1);
    same_run(&plain, &split, "20 frames, then resumed to 40");

    // The stop flag a signal handler sets, set before the run: it stops after its first step.
    let interrupted = dir.path().join("interrupted");
    let args = run_args(&interrupted, "40", "8", &goals, cadence("0"), &[]);
    let parsed = Parsed::try_parse_from(&args).unwrap();
    let gpu = lfvoid::Gpu::from_env().expect("a GPU or the software adapter");
    match lfvoid::rl::run::train(&parsed.config, &parsed.out, false, &gpu, &AtomicBool::new(true)) {
        Err(lfvoid::rl::error::RlError::Interrupted { frames: 2, .. }) => {}
        other => panic!("expected an interrupt after one step, got {:?}", other.map(|_| ())),
    }
    assert_eq!(checkpointed_frames(&interrupted), 2, "the interrupted run checkpointed where it stopped");
    ok(&run("interrupted", "40", "0", &["--resume"]).1);
    same_run(&plain, &interrupted, "interrupted at 2 frames, then resumed");

    // A real SIGTERM once the run has logged, wherever that lands.
    let killed = dir.path().join("killed");
    let args = run_args(&killed, "40", "8", &goals, cadence("0"), &[]);
    let mut child = Command::new(env!("CARGO_BIN_EXE_lfvoid"))
        .args(&args)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("start lfvoid");
    while !killed.join("train.jsonl").exists() {
        assert!(child.try_wait().unwrap().is_none(), "the run ended before it logged");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let term = Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    assert!(term.success());
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success() && stderr.contains("interrupted at"), "{stderr}");
    let at = checkpointed_frames(&killed);
    assert!((10..40).contains(&at), "SIGTERM checkpointed at {at} frames");
    ok(&run("killed", "40", "0", &["--resume"]).1);
    same_run(&plain, &killed, &format!("stopped by SIGTERM at {at} frames, then resumed"));
}
