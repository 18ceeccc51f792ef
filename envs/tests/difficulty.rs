//! The tasks are as hard as the paper's, on the seeds the other tests use and on seeds they never
//! see: uniform random 6-D pose actions over seeds 0–19 and over 1000–1019 wipe at most 2 markers
//! per episode on average, in episodes that last on average (over the 40) within 0.5–2× robosuite
//! 1.5.2's 92 steps (they end, as robosuite's do, mostly on a joint limit); they light the LED in
//! at most 10% of episodes and push the cube onto the dot in at most 5%. The scripted policies
//! still solve them (scripted.rs).

use lfvoid_envs::policy::PolicyKind;
use lfvoid_envs::{run_episodes, EnvConfig, EpisodeMetrics, TaskKind};

/// The two seed ranges.
const RANGES: [std::ops::Range<u64>; 2] = [0..20, 1000..1020];
/// robosuite 1.5.2's mean random Wipe episode length, steps
/// (`tools/reference/robosuite_wipe_bench.py --episodes 20 --no-timing`: 91–92 in two runs).
const ROBOSUITE_RANDOM_WIPE_STEPS: f64 = 92.0;

fn mean(values: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = values.collect();
    v.iter().sum::<f64>() / v.len() as f64
}

/// Random episodes of `task` over each seed range.
fn random_episodes(task: TaskKind) -> Vec<(std::ops::Range<u64>, Vec<EpisodeMetrics>)> {
    RANGES
        .iter()
        .map(|range| {
            let seeds: Vec<u64> = range.clone().collect();
            let metrics = run_episodes(EnvConfig::new(task), &seeds, PolicyKind::Random, |_, _| Ok(())).unwrap();
            let steps = mean(metrics.iter().map(|m| f64::from(m.steps)));
            let wiped = mean(metrics.iter().map(|m| f64::from(m.markers_wiped)));
            let most = metrics.iter().map(|m| m.markers_wiped).max().unwrap_or(0);
            let successes = metrics.iter().filter(|m| m.success).count();
            eprintln!(
                "{task} random, seeds {range:?}: {successes}/{} solved, {wiped:.2} markers wiped (most {most}), \
                 {steps:.1} steps per episode",
                seeds.len()
            );
            (range.clone(), metrics)
        })
        .collect()
}

#[test]
fn random_actions_wipe_at_most_two_markers_in_episodes_as_long_as_robosuites() {
    let ranges = random_episodes(TaskKind::Wipe);
    for (range, metrics) in &ranges {
        let wiped = mean(metrics.iter().map(|m| f64::from(m.markers_wiped)));
        assert!(wiped <= 2.0, "seeds {range:?}: random actions wipe {wiped} markers per episode");
    }
    let steps = mean(ranges.iter().flat_map(|(_, metrics)| metrics.iter().map(|m| f64::from(m.steps))));
    let (lo, hi) = (0.5 * ROBOSUITE_RANDOM_WIPE_STEPS, 2.0 * ROBOSUITE_RANDOM_WIPE_STEPS);
    assert!((lo..=hi).contains(&steps), "random Wipe episodes last {steps} steps on average");
    // Episodes end the way robosuite's do, not at the horizon.
    let ended_early = ranges.iter().flat_map(|(_, m)| m).filter(|m| m.steps < 500).count();
    assert!(ended_early * 4 >= 40 * 3, "only {ended_early} of 40 random Wipe episodes ended before the horizon");
}

#[test]
fn random_actions_light_the_led_in_at_most_ten_percent_of_episodes() {
    for (range, metrics) in random_episodes(TaskKind::Led) {
        let rate = metrics.iter().filter(|m| m.success).count() as f64 / metrics.len() as f64;
        assert!(rate <= 0.1, "seeds {range:?}: random LED success rate {rate}");
    }
}

#[test]
fn random_actions_push_the_cube_onto_the_dot_in_at_most_five_percent_of_episodes() {
    for (range, metrics) in random_episodes(TaskKind::Push) {
        let rate = metrics.iter().filter(|m| m.success).count() as f64 / metrics.len() as f64;
        assert!(rate <= 0.05, "seeds {range:?}: random Push success rate {rate}");
    }
}
