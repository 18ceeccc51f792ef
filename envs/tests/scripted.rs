//! The scripted policies solve each task on at least 90% of 20 seeds within the default horizon.

use lfvoid_envs::policy::PolicyKind;
use lfvoid_envs::{run_episodes, EnvConfig, TaskKind};

/// Seeds per task, as the task's definition of done asks.
const SEEDS: u64 = 20;
/// Required success rate.
const REQUIRED: f64 = 0.9;

fn success_rate(task: TaskKind) -> f64 {
    let seeds: Vec<u64> = (0..SEEDS).collect();
    let metrics = run_episodes(EnvConfig::new(task), &seeds, PolicyKind::Scripted, |_, _| Ok(())).unwrap();
    for m in &metrics {
        eprintln!(
            "{task} seed {}: success {} in {} steps, wiped {}, return {:.1}",
            m.seed, m.success, m.steps, m.markers_wiped, m.episode_return
        );
    }
    metrics.iter().filter(|m| m.success).count() as f64 / metrics.len() as f64
}

#[test]
fn scripted_push_succeeds() {
    let rate = success_rate(TaskKind::Push);
    assert!(rate >= REQUIRED, "push success rate {rate}");
}

#[test]
fn scripted_wipe_succeeds() {
    let rate = success_rate(TaskKind::Wipe);
    assert!(rate >= REQUIRED, "wipe success rate {rate}");
}

#[test]
fn scripted_led_succeeds() {
    let rate = success_rate(TaskKind::Led);
    assert!(rate >= REQUIRED, "led success rate {rate}");
}
