//! The learning curves of training runs: each run folder's config.json names its
//! configuration and its eval.jsonl gives one metric against frames; runs of one configuration
//! (differing only in seed) become one mean-and-band [`Curve`] for [`crate::report::curves::draw`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::report::curves::{mean_band, Curve, Metric};
use crate::rl::error::RlError;

fn run_error(path: &Path, why: impl std::fmt::Display) -> RlError {
    RlError::Run { path: path.to_owned(), why: why.to_string() }
}

/// The label of a run: its config.json settings but seed and frames, or the folder name.
fn configuration(run: &Path) -> Result<String, RlError> {
    let path = run.join("config.json");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| run_error(&path, format!("cannot read: {e}; is this a run folder?")))?;
    let json: serde_json::Value = serde_json::from_str(&text).map_err(|e| run_error(&path, e))?;
    let serde_json::Value::Object(map) = json else { return Err(run_error(&path, "not a run config")) };
    let task = map.get("task").and_then(|v| v.as_str()).unwrap_or("?").to_owned();
    let reward = map.get("reward").and_then(|v| v.as_str()).unwrap_or("?").to_owned();
    let rest: Vec<String> = map
        .iter()
        .filter(|(k, _)| {
            !["seed", "frames", "task", "reward", "log_every", "eval_every", "checkpoint_every"].contains(&k.as_str())
        })
        .map(|(k, v)| format!("{k}={v}"))
        .collect();
    // What the reward learns from: the goal set's path or the CLIP prompt.
    let text = |key: &str| map.get(key).and_then(|v| v.as_str());
    let source = match reward.as_str() {
        "goals" => text("goals").map(|g| format!(" {g}")),
        "clip" => text("prompt").map(|p| format!(" \"{p}\"")),
        _ => None,
    };
    // Runs that differ in more than the seed get distinct labels; the short form leads.
    Ok(format!("{task} {reward}{} [{}]", source.unwrap_or_default(), short_hash(&rest.join(","))))
}

fn short_hash(text: &str) -> String {
    let h = text.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3));
    format!("{:06x}", h & 0xff_ffff)
}

/// (frames, value) of `metric` in a run's eval.jsonl.
fn series(run: &Path, metric: Metric) -> Result<Vec<(u64, f64)>, RlError> {
    let path = run.join("eval.jsonl");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| run_error(&path, format!("cannot read: {e}; has the run evaluated yet?")))?;
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|line| {
            let v: serde_json::Value = serde_json::from_str(line).map_err(|e| run_error(&path, e))?;
            let frames = v.get("frames").and_then(|f| f.as_u64());
            let value = v.get(metric.key()).and_then(|f| f.as_f64());
            frames.zip(value).ok_or_else(|| run_error(&path, format!("a line lacks frames or {}", metric.key())))
        })
        .collect()
}

/// The curves of `runs` grouped by configuration, points where every run of the group evaluated.
pub fn curves(runs: &[PathBuf], metric: Metric) -> Result<Vec<Curve>, RlError> {
    let mut groups: BTreeMap<String, Vec<Vec<(u64, f64)>>> = BTreeMap::new();
    for run in runs {
        groups.entry(configuration(run)?).or_default().push(series(run, metric)?);
    }
    Ok(groups
        .into_iter()
        .map(|(label, members)| {
            let mut by_frames: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
            for member in &members {
                for &(f, v) in member {
                    by_frames.entry(f).or_default().push(v);
                }
            }
            let points = by_frames
                .into_iter()
                .filter(|(_, values)| values.len() == members.len())
                .map(|(f, values)| {
                    let (mean, half) = mean_band(&values);
                    (f, mean, half)
                })
                .collect();
            Curve { label, points, members: (members.len(), "run", "runs") }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_name_the_goal_set_or_the_prompt_a_reward_learns_from() {
        let dir = tempfile::tempdir().unwrap();
        let label = |name: &str, config: serde_json::Value| {
            let run = dir.path().join(name);
            std::fs::create_dir_all(&run).unwrap();
            std::fs::write(run.join("config.json"), config.to_string()).unwrap();
            configuration(&run).unwrap()
        };
        let ip2p = label("a", serde_json::json!({"task": "led", "reward": "goals", "goals": "goals/led-ip2p"}));
        let lfvoid = label("b", serde_json::json!({"task": "led", "reward": "goals", "goals": "goals/led-lfvoid"}));
        let clip = label("c", serde_json::json!({"task": "led", "reward": "clip", "prompt": "a green light"}));
        assert!(ip2p.starts_with("led goals goals/led-ip2p ["), "{ip2p}");
        assert!(lfvoid.starts_with("led goals goals/led-lfvoid ["), "{lfvoid}");
        assert!(clip.starts_with("led clip \"a green light\" ["), "{clip}");
    }
}
