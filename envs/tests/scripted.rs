//! The scripted policies, acting in the default 6-D pose actions, solve each task on at least 90%
//! of seeds 0–19 and of seeds 1000–1019 within the default horizon, and wipe at least 90 of the 100
//! markers on average; while it presses, the scripted wiper stays mostly inside robosuite's
//! rewarded force band (1, 60] N.

use lfvoid_envs::policy::{Policy, PolicyKind};
use lfvoid_envs::{run_episodes, Env, EnvConfig, EpisodeMetrics, TaskKind};

/// The two seed ranges.
const RANGES: [std::ops::Range<u64>; 2] = [0..20, 1000..1020];
/// Required success rate.
const REQUIRED: f64 = 0.9;

fn scripted_episodes(task: TaskKind, range: std::ops::Range<u64>) -> Vec<EpisodeMetrics> {
    let seeds: Vec<u64> = range.collect();
    let metrics = run_episodes(EnvConfig::new(task), &seeds, PolicyKind::Scripted, |_, _| Ok(())).unwrap();
    for m in &metrics {
        eprintln!(
            "{task} seed {}: success {} in {} steps, wiped {}, return {:.1}",
            m.seed, m.success, m.steps, m.markers_wiped, m.episode_return
        );
    }
    metrics
}

fn success_rate(metrics: &[EpisodeMetrics]) -> f64 {
    metrics.iter().filter(|m| m.success).count() as f64 / metrics.len() as f64
}

#[test]
fn scripted_push_succeeds() {
    for range in RANGES {
        let rate = success_rate(&scripted_episodes(TaskKind::Push, range.clone()));
        assert!(rate >= REQUIRED, "seeds {range:?}: push success rate {rate}");
    }
}

#[test]
fn scripted_wipe_succeeds_and_wipes_ninety_markers() {
    for range in RANGES {
        let metrics = scripted_episodes(TaskKind::Wipe, range.clone());
        let rate = success_rate(&metrics);
        let wiped = metrics.iter().map(|m| f64::from(m.markers_wiped)).sum::<f64>() / metrics.len() as f64;
        assert!(rate >= REQUIRED, "seeds {range:?}: wipe success rate {rate}");
        assert!(wiped >= 90.0, "seeds {range:?}: scripted wiping leaves {} markers on average", 100.0 - wiped);
    }
}

/// Edges of the pressing-force histogram, newtons: (0, 1], (1, 10], (10, 30], (30, 60], > 60, the
/// bins `tools/reference/robosuite_wipe_bench.py --force-episodes` reports robosuite's scripted
/// wiper in.
const FORCE_EDGES: [f32; 6] = [0.0, 1.0, 10.0, 30.0, 60.0, f32::INFINITY];
/// Share of the contact steps that must lie inside robosuite's rewarded band (1, 60] N: most of
/// them (robosuite's own scripted wiper: 97% of 1963 steps over 20 episodes).
const REQUIRED_INSIDE: f64 = 0.8;

/// Histogram of the scripted wiper's pad–table contact force over the steps it presses (force > 0)
/// in whole episodes of seeds 0–19 and 1000–1019: at least 80% of them inside (1, 60] N, where
/// robosuite wipes and pays its pressure reward.
#[test]
fn scripted_wiping_presses_mostly_within_robosuites_force_band() {
    let mut counts = [0usize; FORCE_EDGES.len() - 1];
    for seed in RANGES.into_iter().flatten() {
        let mut env = Env::new(EnvConfig::new(TaskKind::Wipe), seed);
        let mut policy = Policy::new(PolicyKind::Scripted, seed);
        loop {
            let t = env.step(policy.act(&env), 0).unwrap();
            let f = t.info.contact_force;
            if f > 0.0 {
                counts[FORCE_EDGES.windows(2).position(|w| f > w[0] && f <= w[1]).expect("a bin")] += 1;
            }
            if t.terminated || t.truncated {
                break;
            }
        }
    }
    let total: usize = counts.iter().sum();
    let inside: usize = counts[1..4].iter().sum();
    eprintln!(
        "scripted Wipe pad-table contact force over {total} contact steps of 40 episodes, steps per bin \
         (0,1] (1,10] (10,30] (30,60] >60 N: {counts:?}; {:.0}% in (1, 60]",
        100.0 * inside as f64 / total as f64
    );
    assert!(total > 1000, "the scripted wiper pressed on only {total} steps");
    assert!(
        inside as f64 >= REQUIRED_INSIDE * total as f64,
        "only {inside} of {total} contact steps inside (1, 60] N: {counts:?}"
    );
}

#[test]
fn scripted_led_succeeds() {
    for range in RANGES {
        let rate = success_rate(&scripted_episodes(TaskKind::Led, range.clone()));
        assert!(rate >= REQUIRED, "seeds {range:?}: led success rate {rate}");
    }
}
