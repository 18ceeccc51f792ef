//! Sampling: transitions (by episode or uniformly) with their frame stacks and n-step returns, and observations
//! from the most recent part of the buffer (the discriminator's negatives).

use super::{Episode, EpisodeEnd, OpenEpisode, ReplayBuffer, ReplaySampling};
use crate::philox::PhiloxStream;
use crate::rl::error::RlError;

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

/// An episode as sampling reads it: stored in the ring, or still being played by an env (whose
/// transitions are drawn once their whole n-step window is stored).
#[derive(Clone, Copy)]
pub(super) enum EpisodeView<'a> {
    /// A finished episode in the ring.
    Stored(Episode),
    /// An env's open episode.
    Open(&'a OpenEpisode),
}

impl ReplayBuffer {
    /// Frame `k` of an episode.
    fn frame_at<'a>(&'a self, episode: EpisodeView<'a>, k: usize) -> &'a [u8] {
        let frame_len = self.config.frame_len();
        match episode {
            EpisodeView::Stored(e) => self.frames.frame(e.start + k, frame_len),
            EpisodeView::Open(o) => &o.frames[k * frame_len..(k + 1) * frame_len],
        }
    }

    /// The action taken from observation `k` of an episode.
    fn action_at<'a>(&'a self, episode: EpisodeView<'a>, k: usize) -> &'a [f32] {
        let a = self.config.action_dim;
        match episode {
            EpisodeView::Stored(e) => &self.actions[(e.start + k) * a..(e.start + k + 1) * a],
            EpisodeView::Open(o) => &o.actions[k * a..(k + 1) * a],
        }
    }

    /// The reward that followed action `k` of an episode.
    fn reward_at(&self, episode: EpisodeView, k: usize) -> f32 {
        match episode {
            EpisodeView::Stored(e) => self.rewards[e.start + k],
            EpisodeView::Open(o) => o.rewards[k],
        }
    }

    /// Transitions of an episode that can be drawn: all of a stored one's; those of an open one
    /// whose n steps are all stored (a later one's return would change as the episode goes on).
    pub(super) fn sampleable(&self, episode: EpisodeView) -> usize {
        match episode {
            EpisodeView::Stored(e) => e.transitions(),
            EpisodeView::Open(o) => o.rewards.len().saturating_sub(self.config.n_step.max(1) - 1),
        }
    }

    /// The open episodes with a transition to draw, by env.
    pub(super) fn open_sampleable(&self) -> impl Iterator<Item = EpisodeView<'_>> {
        self.open.iter().flatten().map(EpisodeView::Open).filter(|&o| self.sampleable(o) > 0)
    }

    /// The stacked observation `k` of an episode: frames k - stack + 1 ..= k, the episode's first
    /// frame standing in for those before it.
    fn stack_into(&self, episode: EpisodeView, k: usize, out: &mut Vec<u8>) {
        for back in (0..self.config.frame_stack).rev() {
            out.extend_from_slice(self.frame_at(episode, k.saturating_sub(back)));
        }
    }

    /// A transition drawn as the config's sampling says: (episode, offset of its first slot
    /// within the episode). Stored episodes come first, then the open ones with a transition to
    /// draw, so that a buffer without those draws as it did before open episodes were sampled.
    fn draw_transition(&self, rng: &mut PhiloxStream) -> (EpisodeView<'_>, usize) {
        let open: Vec<EpisodeView> = self.open_sampleable().collect();
        match self.config.sampling {
            ReplaySampling::Episodes => {
                let pick = rng.below(self.episodes.len() + open.len());
                let episode = match pick.checked_sub(self.episodes.len()) {
                    None => EpisodeView::Stored(self.episodes[pick]),
                    Some(k) => open[k],
                };
                (episode, rng.below(self.sampleable(episode)))
            }
            ReplaySampling::Transitions => {
                let stored = self.stored_transitions();
                let mut pick = rng.below(self.len());
                if pick < stored {
                    let episode = self.cumulative.partition_point(|&c| c <= pick);
                    let before = if episode == 0 { 0 } else { self.cumulative[episode - 1] };
                    return (EpisodeView::Stored(self.episodes[episode]), pick - before);
                }
                pick -= stored;
                for episode in open {
                    if pick < self.sampleable(episode) {
                        return (episode, pick);
                    }
                    pick -= self.sampleable(episode);
                }
                unreachable!("len() counts the open episodes' sampleable transitions")
            }
        }
    }

    /// `size` transitions drawn from the finished episodes and the open ones (see [`ReplaySampling`]); `with_step_obs` adds the
    /// observation after each step for rewards labelled at sample time.
    pub fn sample(&self, size: usize, with_step_obs: bool, rng: &mut PhiloxStream) -> Result<Batch, RlError> {
        if self.is_empty() {
            return Err(RlError::ReplayUsage("sampling from an empty buffer; collect episodes first"));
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
            let (episode, offset) = self.draw_transition(rng);
            self.stack_into(episode, offset, &mut batch.obs);
            batch.action.extend_from_slice(self.action_at(episode, offset));
            let (steps, terminated) = match episode {
                EpisodeView::Stored(e) => (n.min(e.transitions() - offset), e.end == EpisodeEnd::Terminated),
                EpisodeView::Open(_) => (n, false),
            };
            let (mut ret, mut weight) = (0.0f32, 1.0f32);
            for k in 0..n {
                if k < steps {
                    ret += weight * self.reward_at(episode, offset + k);
                    batch.step_weights.push(weight);
                    weight *= gamma;
                } else {
                    batch.step_weights.push(0.0);
                }
                if let Some(step_obs) = batch.step_obs.as_mut() {
                    let mut one = Vec::with_capacity(stack_len);
                    self.stack_into(episode, offset + 1 + k.min(steps - 1), &mut one);
                    step_obs.extend_from_slice(&one);
                }
            }
            let next = offset + steps;
            let terminal = terminated && next == self.sampleable(episode);
            batch.reward.push(ret);
            batch.discount.push(if terminal { 0.0 } else { weight });
            self.stack_into(episode, next, &mut batch.next_obs);
        }
        Ok(batch)
    }

    /// `count` stacked observations drawn uniformly from the most recent episodes that together
    /// hold at least `fraction` of the frames (the open episodes, the newest, always among them;
    /// at least one episode): [count, stack * C, H, W].
    pub fn sample_recent(&self, count: usize, fraction: f64, rng: &mut PhiloxStream) -> Result<Vec<u8>, RlError> {
        let window = self.recent_window(fraction);
        let total: usize = window.iter().map(|&e| self.frames_in(e)).sum();
        if total == 0 {
            return Err(RlError::ReplayUsage("sampling from an empty buffer; collect episodes first"));
        }
        let mut out = Vec::with_capacity(count * self.config.stack_len());
        for _ in 0..count {
            let mut pick = rng.below(total);
            for &episode in &window {
                if pick < self.frames_in(episode) {
                    self.stack_into(episode, pick, &mut out);
                    break;
                }
                pick -= self.frames_in(episode);
            }
        }
        Ok(out)
    }

    /// Frames of an episode (one more than its transitions).
    fn frames_in(&self, episode: EpisodeView) -> usize {
        match episode {
            EpisodeView::Stored(e) => e.len,
            EpisodeView::Open(o) => o.rewards.len() + 1,
        }
    }

    /// The open episodes, then the newest stored ones until they hold at least `fraction` of
    /// all frames.
    fn recent_window(&self, fraction: f64) -> Vec<EpisodeView<'_>> {
        let mut window: Vec<EpisodeView> = self.open.iter().flatten().map(EpisodeView::Open).collect();
        let mut held: usize = window.iter().map(|&e| self.frames_in(e)).sum();
        let wanted = (fraction * (self.frames_stored() + held) as f64).ceil() as usize;
        for episode in self.episodes.iter().rev() {
            if held >= wanted.max(1) {
                break;
            }
            held += episode.len;
            window.push(EpisodeView::Stored(*episode));
        }
        window
    }
}
