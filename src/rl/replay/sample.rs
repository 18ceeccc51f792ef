//! Sampling: transitions (by episode or uniformly) with their frame stacks and n-step returns, and observations
//! from the most recent part of the buffer (the discriminator's negatives).

use super::{EpisodeEnd, ReplayBuffer, ReplayError, ReplaySampling};
use crate::philox::PhiloxStream;

/// A sampled batch, host side: u8 observations [B, stack * C, H, W] and the n-step pieces.
#[derive(Debug, Clone, PartialEq)]
pub struct Batch {
    /// Transitions in the batch.
    pub size: usize,
    /// Stacked observations the actions were taken from, [B, stack * C, H, W].
    pub obs: Vec<u8>,
    /// Actions taken, [B, A].
    pub action: Vec<f32>,
    /// Stored rewards summed over the n steps with discounts: sum_k discount^k r_k, [B].
    pub reward: Vec<f32>,
    /// What multiplies the bootstrap value: discount^steps, or 0 where the episode terminated
    /// within the n steps, [B].
    pub discount: Vec<f32>,
    /// Stacked observations n steps later (or at the episode's end), [B, stack * C, H, W].
    pub next_obs: Vec<u8>,
    /// discount^k for steps k that lie within the episode and 0 past its end, [B, n]: the weights
    /// of rewards recomputed from `step_obs`.
    pub step_weights: Vec<f32>,
    /// The observation after each of the n steps (repeating the last one past the episode's
    /// end), [B * n, stack * C, H, W]; only when asked for (rewards labelled at sample time).
    pub step_obs: Option<Vec<u8>>,
}

impl ReplayBuffer {
    /// The stacked observation at `slot` of the episode that starts at `start`: frames
    /// slot - stack + 1 ..= slot, the episode's first frame standing in for those before it.
    pub(crate) fn stack_into(&self, start: usize, slot: usize, out: &mut Vec<u8>) {
        let frame_len = self.config.frame_len();
        for k in (0..self.config.frame_stack).rev() {
            let s = slot.saturating_sub(k).max(start);
            out.extend_from_slice(self.frames.frame(s, frame_len));
        }
    }

    /// A transition drawn as the config's sampling says: (episode, offset of its first slot
    /// within the episode).
    fn draw_transition(&self, rng: &mut PhiloxStream) -> (usize, usize) {
        match self.config.sampling {
            ReplaySampling::Episodes => {
                let episode = rng.below(self.episodes.len());
                (episode, rng.below(self.episodes[episode].transitions()))
            }
            ReplaySampling::Transitions => {
                let pick = rng.below(self.len());
                let episode = self.cumulative.partition_point(|&c| c <= pick);
                let before = if episode == 0 { 0 } else { self.cumulative[episode - 1] };
                (episode, pick - before)
            }
        }
    }

    /// `size` transitions drawn from the finished episodes (see [`ReplaySampling`]); `with_step_obs` adds the
    /// observation after each step for rewards labelled at sample time.
    pub fn sample(&self, size: usize, with_step_obs: bool, rng: &mut PhiloxStream) -> Result<Batch, ReplayError> {
        if self.is_empty() {
            return Err(ReplayError::Usage("sampling from an empty buffer; collect episodes first"));
        }
        let (a, n, gamma) = (self.config.action_dim, self.config.n_step, self.config.discount);
        let stack_len = self.config.stack_len();
        let mut batch = Batch {
            size,
            obs: Vec::with_capacity(size * stack_len),
            action: Vec::with_capacity(size * a),
            reward: Vec::with_capacity(size),
            discount: Vec::with_capacity(size),
            next_obs: Vec::with_capacity(size * stack_len),
            step_weights: Vec::with_capacity(size * n),
            step_obs: with_step_obs.then(|| Vec::with_capacity(size * n * stack_len)),
        };
        for _ in 0..size {
            let (e, offset) = self.draw_transition(rng);
            let episode = self.episodes[e];
            let slot = episode.start + offset;
            self.stack_into(episode.start, slot, &mut batch.obs);
            batch.action.extend_from_slice(&self.actions[slot * a..(slot + 1) * a]);
            let steps = n.min(episode.transitions() - offset);
            let (mut ret, mut weight) = (0.0f32, 1.0f32);
            for k in 0..n {
                if k < steps {
                    ret += weight * self.rewards[slot + k];
                    batch.step_weights.push(weight);
                    weight *= gamma;
                } else {
                    batch.step_weights.push(0.0);
                }
                if let Some(step_obs) = batch.step_obs.as_mut() {
                    let mut one = Vec::with_capacity(stack_len);
                    self.stack_into(episode.start, slot + 1 + k.min(steps - 1), &mut one);
                    step_obs.extend_from_slice(&one);
                }
            }
            let next = slot + steps;
            let terminal = next == episode.start + episode.len - 1 && episode.end == EpisodeEnd::Terminated;
            batch.reward.push(ret);
            batch.discount.push(if terminal { 0.0 } else { weight });
            self.stack_into(episode.start, next, &mut batch.next_obs);
        }
        Ok(batch)
    }

    /// `count` stacked observations drawn uniformly from the most recent episodes that together
    /// hold at least `fraction` of the stored frames (at least the newest episode): [count,
    /// stack * C, H, W].
    pub fn sample_recent(&self, count: usize, fraction: f64, rng: &mut PhiloxStream) -> Result<Vec<u8>, ReplayError> {
        let window = self.recent_window(fraction);
        if window.is_empty() {
            return Err(ReplayError::Usage("sampling from an empty buffer; collect episodes first"));
        }
        let total: usize = window.iter().map(|e| e.len).sum();
        let mut out = Vec::with_capacity(count * self.config.stack_len());
        for _ in 0..count {
            let mut pick = rng.below(total);
            for episode in &window {
                if pick < episode.len {
                    self.stack_into(episode.start, episode.start + pick, &mut out);
                    break;
                }
                pick -= episode.len;
            }
        }
        Ok(out)
    }

    /// The newest episodes holding at least `fraction` of the stored frames, newest first.
    fn recent_window(&self, fraction: f64) -> Vec<super::Episode> {
        let wanted = (fraction * self.frames_stored() as f64).ceil() as usize;
        let mut window = Vec::new();
        let mut held = 0;
        for episode in self.episodes.iter().rev() {
            if held >= wanted.max(1) {
                break;
            }
            held += episode.len;
            window.push(*episode);
        }
        window
    }
}
