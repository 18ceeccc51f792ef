//! Evaluation: the deterministic actor for exactly a given number of whole episodes, each from its
//! own seed of a fixed list, scored by the true task metrics (and the learned reward, when there
//! is one).
//!
//! Episodes are played in rounds: each round resets every env, env `i` starting the round's
//! `i`-th episode; an env whose episode has ended is idle (not stepped) until the round's last
//! episode ends. So every episode started is counted,
//! short episodes do not crowd out long ones, and the seeds do not depend on the number of envs.

use serde::{Deserialize, Serialize};

use super::agent::Agent;
use super::env::{FrameStacks, PixelEnvs};
use super::error::RlResult;
use super::reward::ObservationReward;
use crate::ops::layout::unpack_u8;
use crate::philox::PhiloxStream;

/// One evaluation episode, as an entry of an eval.jsonl line's `episodes`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    /// The seed its env was reset with.
    pub seed: u64,
    /// Agent steps it lasted.
    pub steps: u32,
    /// Undiscounted true return.
    #[serde(rename = "return")]
    pub episode_return: f32,
    /// Whether it ended solved.
    pub success: bool,
    /// Markers wiped at its end (Wipe; 0 elsewhere).
    pub markers_wiped: u32,
}

/// One evaluation, as a line of eval.jsonl.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Training frames when it ran.
    pub frames: u64,
    /// Episodes that ended solved.
    pub success_rate: f32,
    /// Markers wiped at the episodes' ends (Wipe; 0 elsewhere).
    pub mean_markers_wiped: f32,
    /// Mean undiscounted true return.
    pub mean_return: f32,
    /// Mean per-step learned reward (null under the true reward).
    pub mean_learned_reward: Option<f32>,
    /// Wall-clock seconds of the run so far.
    pub wall_seconds: f64,
    /// Every episode, in seed order (absent in logs written before it existed).
    #[serde(default)]
    pub episodes: Vec<EpisodeResult>,
}

/// The evaluation seeds: `episodes` consecutive seeds from `first_seed`, the same at every
/// evaluation of a run.
pub fn evaluation_seeds(first_seed: u64, episodes: usize) -> Vec<u64> {
    (0..episodes as u64).map(|k| first_seed.wrapping_add(k)).collect()
}

/// Plays one episode from each seed of `seeds` with the actor's mean action on `envs` and scores
/// them; `reward` adds its mean per step over the episodes' steps (the ensemble's or CLIP's).
pub fn evaluate<E: PixelEnvs>(
    agent: &Agent,
    reward: Option<&dyn ObservationReward>,
    envs: &mut E,
    seeds: &[u64],
    frame_stack: usize,
) -> RlResult<Evaluation> {
    let n = envs.num_envs();
    let [c, h, w] = envs.frame();
    let frame_len = c * h * w;
    let dims = [n, c * frame_stack, h, w];
    let mut episodes = Vec::with_capacity(seeds.len());
    let (mut learned_sum, mut learned_steps) = (0.0f64, 0usize);
    let mut unused = PhiloxStream::new(0, 0);
    for round in seeds.chunks(n.max(1)) {
        // Envs past the round's episodes are reset too (from seeds no episode uses) and stay idle.
        let reset_seeds: Vec<u64> = (0..n)
            .map(|i| round.get(i).copied().unwrap_or_else(|| round[0].wrapping_add((seeds.len() + i) as u64)))
            .collect();
        let first = envs.reset(&reset_seeds)?;
        let mut stacks = FrameStacks::new(&first, n, frame_len, frame_stack);
        let mut results: Vec<EpisodeResult> = round
            .iter()
            .map(|&seed| EpisodeResult { seed, steps: 0, episode_return: 0.0, success: false, markers_wiped: 0 })
            .collect();
        let mut running: Vec<bool> = (0..n).map(|i| i < round.len()).collect();
        while running.iter().any(|&r| r) {
            let obs = stacks.all();
            let pixels = unpack_u8(agent.encoder.convs[0].weight.gpu(), &obs, dims)?;
            let actions = agent.act(&pixels, 0, true, &mut unused)?;
            let step = envs.step_masked(&actions, &running)?;
            for i in (0..n).filter(|&i| running[i]) {
                let ended = step.terminated[i] || step.truncated[i];
                let frame = match (&step.final_obs[i], ended) {
                    (Some(last), true) => last.as_slice(),
                    _ => &step.obs[i * frame_len..(i + 1) * frame_len],
                };
                stacks.push(i, frame, false);
                let result = &mut results[i];
                result.steps += 1;
                result.episode_return += step.reward[i];
                result.success = step.success[i];
                result.markers_wiped = step.markers_wiped[i];
            }
            if let Some(reward) = reward {
                let r = reward.rewards(&stacks.all(), dims)?;
                for i in (0..n).filter(|&i| running[i]) {
                    learned_sum += r[i] as f64;
                    learned_steps += 1;
                }
            }
            for (i, run) in running.iter_mut().enumerate() {
                if *run && (step.terminated[i] || step.truncated[i]) {
                    *run = false;
                }
            }
        }
        episodes.extend(results);
    }
    let per = |x: f64| (x / episodes.len().max(1) as f64) as f32;
    Ok(Evaluation {
        frames: 0,
        success_rate: per(episodes.iter().filter(|e| e.success).count() as f64),
        mean_markers_wiped: per(episodes.iter().map(|e| e.markers_wiped as f64).sum()),
        mean_return: per(episodes.iter().map(|e| e.episode_return as f64).sum()),
        mean_learned_reward: reward.is_some().then(|| (learned_sum / learned_steps.max(1) as f64) as f32),
        wall_seconds: 0.0,
        episodes,
    })
}
