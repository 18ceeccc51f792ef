//! The tasks are as hard as the paper's, at robosuite's benchmark horizon of 500 steps, on the
//! seeds the other tests use (0–19) and on seeds they never see (1000–1019), each range checked on
//! its own: uniform random 6-D pose actions wipe at most 2 markers per Wipe episode, in episodes
//! that last on average within 0.5–2× robosuite 1.5.2's 92 steps (they end, as robosuite's do,
//! mostly on a joint limit); they press the LED's button in at most 10% of episodes and push the
//! cube onto the dot in at most 5%. The scripted policies still solve ≥ 90% of both ranges and wipe
//! ≥ 90 markers (scripted.rs). Physics only, no rendering.

use lfvoid_envs::policy::PolicyKind;
use lfvoid_envs::{run_episodes, EnvConfig, EpisodeMetrics, TaskKind};

/// The two seed ranges.
const RANGES: [std::ops::Range<u64>; 2] = [0..20, 1000..1020];
/// robosuite's benchmark horizon, which every task now defaults to.
const BENCHMARK_HORIZON: u32 = 500;
/// robosuite 1.5.2's mean random Wipe episode length, steps
/// (`tools/reference/robosuite_wipe_bench.py --episodes 20 --no-timing`: 85–92 in three runs).
const ROBOSUITE_RANDOM_WIPE_STEPS: f64 = 92.0;
/// At most this many markers wiped per random Wipe episode, on average.
const MAX_RANDOM_MARKERS: f64 = 2.0;
/// Highest random success rates: LED, Push.
const MAX_RANDOM_LED: f64 = 0.1;
const MAX_RANDOM_PUSH: f64 = 0.05;

fn mean(values: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = values.collect();
    v.iter().sum::<f64>() / v.len() as f64
}

fn success_rate(metrics: &[EpisodeMetrics]) -> f64 {
    metrics.iter().filter(|m| m.success).count() as f64 / metrics.len() as f64
}

/// Random episodes of `task` (default config: horizon 500) over each seed range.
fn random_episodes(task: TaskKind) -> Vec<(std::ops::Range<u64>, Vec<EpisodeMetrics>)> {
    let config = EnvConfig::new(task);
    assert_eq!(config.horizon, BENCHMARK_HORIZON, "{task}'s default horizon");
    RANGES
        .iter()
        .map(|range| {
            let seeds: Vec<u64> = range.clone().collect();
            let metrics = run_episodes(config, &seeds, PolicyKind::Random, |_, _| Ok(())).unwrap();
            let steps = mean(metrics.iter().map(|m| f64::from(m.steps)));
            let wiped = mean(metrics.iter().map(|m| f64::from(m.markers_wiped)));
            let most = metrics.iter().map(|m| m.markers_wiped).max().unwrap_or(0);
            eprintln!(
                "{task} random, seeds {range:?}: {:.0}% solved, {wiped:.2} markers wiped (most {most}), \
                 {steps:.1} steps per episode",
                100.0 * success_rate(&metrics)
            );
            (range.clone(), metrics)
        })
        .collect()
}

#[test]
fn random_actions_wipe_at_most_two_markers_in_episodes_as_long_as_robosuites() {
    let ranges = random_episodes(TaskKind::Wipe);
    let (lo, hi) = (0.5 * ROBOSUITE_RANDOM_WIPE_STEPS, 2.0 * ROBOSUITE_RANDOM_WIPE_STEPS);
    for (range, metrics) in &ranges {
        let wiped = mean(metrics.iter().map(|m| f64::from(m.markers_wiped)));
        assert!(wiped <= MAX_RANDOM_MARKERS, "seeds {range:?}: random actions wipe {wiped} markers per episode");
        let steps = mean(metrics.iter().map(|m| f64::from(m.steps)));
        assert!((lo..=hi).contains(&steps), "seeds {range:?}: random Wipe episodes last {steps} steps on average");
    }
    // Episodes end the way robosuite's do, not at the horizon: at least three in four of the 40.
    let ended_early = ranges.iter().flat_map(|(_, m)| m).filter(|m| m.steps < BENCHMARK_HORIZON).count();
    assert!(ended_early * 4 >= 40 * 3, "only {ended_early} of 40 random Wipe episodes ended before the horizon");
}

#[test]
fn random_actions_press_the_led_button_in_at_most_ten_percent_of_episodes() {
    for (range, metrics) in random_episodes(TaskKind::Led) {
        let rate = success_rate(&metrics);
        assert!(rate <= MAX_RANDOM_LED, "seeds {range:?}: random LED success rate {rate}");
    }
}

#[test]
fn random_actions_push_the_cube_onto_the_dot_in_at_most_five_percent_of_episodes() {
    for (range, metrics) in random_episodes(TaskKind::Push) {
        let rate = success_rate(&metrics);
        assert!(rate <= MAX_RANDOM_PUSH, "seeds {range:?}: random Push success rate {rate}");
    }
}
