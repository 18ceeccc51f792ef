//! The replay buffer: single u8 frames stored once, episodes kept whole, and everything a
//! transition needs (frame stacks, n-step returns, bootstrap discounts) assembled at sample time,
//! so stacks never cross an episode start and returns stop at an episode's end.
//!
//! Slot k of an episode holds the frame of observation k, the action taken from it and the reward
//! that followed; its last slot holds only a frame. Each env fills an open episode of its own,
//! which joins the ring of slots when it ends (as DrQ-v2 stores finished episodes); the oldest
//! whole episodes make room for new ones. An open episode's transitions are sampled too, once all
//! n steps of their return are stored, so that many envs with long episodes do not hold back
//! learning.

mod sample;
mod state;
mod storage;
mod undo;

use std::collections::VecDeque;
use std::path::Path;

use serde::{Deserialize, Serialize};

pub use sample::Batch;
pub use state::ReplayState;
use storage::FrameStore;
use undo::UndoLog;

use crate::rl::error::RlError;

/// The error of an I/O failure on `path`, as a `map_err` argument.
fn io_at(path: &Path) -> impl Fn(std::io::Error) -> RlError + '_ {
    move |source| RlError::ReplayIo { path: path.to_owned(), source }
}

/// The buffer's shapes and return settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReplayConfig {
    /// Frame slots (about one per transition).
    pub capacity: usize,
    /// One frame: [channels, height, width].
    pub frame: [usize; 3],
    /// Frames per observation (the newest last).
    pub frame_stack: usize,
    /// Action components.
    pub action_dim: usize,
    /// Agent steps summed into a return before bootstrapping (DrQ-v2: [`Self::DRQ_V2_N_STEP`]).
    pub n_step: usize,
    /// Per-agent-step discount (DrQ-v2: [`Self::DRQ_V2_DISCOUNT`]).
    pub discount: f32,
    /// How a transition is drawn (DrQ-v2: an episode, then a step in it).
    #[serde(default = "ReplaySampling::transitions")]
    pub sampling: ReplaySampling,
}

/// How [`ReplayBuffer::sample`] draws a transition (`--replay-sampling`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ReplaySampling {
    /// An episode uniformly, then a step of it uniformly, as DrQ-v2's replay buffer does
    /// (default): each episode weighs the same, short ones as much as long ones.
    #[default]
    Episodes,
    /// A transition uniformly over all stored ones: long episodes weigh more.
    Transitions,
}

impl ReplaySampling {
    /// `Transitions`: what runs configured before the choice existed used.
    pub fn transitions() -> Self {
        ReplaySampling::Transitions
    }
}

impl ReplayConfig {
    /// DrQ-v2's n-step return length, in agent steps.
    pub const DRQ_V2_N_STEP: usize = 3;

    /// DrQ-v2's per-agent-step discount.
    pub const DRQ_V2_DISCOUNT: f32 = 0.99;

    /// Bytes of one frame.
    pub fn frame_len(&self) -> usize {
        self.frame.iter().product()
    }

    /// Bytes of one stacked observation.
    pub fn stack_len(&self) -> usize {
        self.frame_len() * self.frame_stack
    }
}

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum EpisodeEnd {
    /// The task was solved or failed: the last state has no future, so no bootstrap from it.
    Terminated,
    /// The horizon (or a failure end under a learned reward) cut it: its last state is bootstrapped from.
    Truncated,
}

/// A stored episode: `len` consecutive slots from `start`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Episode {
    start: usize,
    len: usize,
    end: EpisodeEnd,
}

impl Episode {
    fn transitions(&self) -> usize {
        self.len - 1
    }
}

/// An episode still being played by one env.
#[derive(Debug, Clone, Default)]
struct OpenEpisode {
    frames: Vec<u8>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
}

/// An env's running episode as [`ReplayBuffer::open_episode`] shows it.
#[derive(Debug, Clone, Copy)]
pub struct OpenEpisodeView<'a> {
    /// Its frames so far, the first one included.
    pub frames: &'a [u8],
    /// The actions taken.
    pub actions: &'a [f32],
    /// The rewards stored with them.
    pub rewards: &'a [f32],
}

/// Episodes of u8 frames, sampled as stacked observations with n-step returns.
pub struct ReplayBuffer {
    config: ReplayConfig,
    frames: FrameStore,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    episodes: VecDeque<Episode>,
    head: usize,
    open: Vec<Option<OpenEpisode>>,
    /// Transitions in episodes 0..=i, rebuilt when episodes change.
    cumulative: Vec<usize>,
    /// Saves the last checkpoint's frames before they are overwritten.
    undo: Option<UndoLog>,
}

impl ReplayBuffer {
    /// An empty buffer for `num_envs` envs, its frames in memory.
    pub fn in_memory(config: ReplayConfig, num_envs: usize) -> Self {
        let frames = FrameStore::memory(config.capacity, config.frame_len());
        Self::with_store(config, num_envs, frames)
    }

    /// An empty buffer whose frames live in the file `path` (created, or reused when it has the
    /// right size: [`ReplayBuffer::restore`] then says which frames are valid).
    pub fn mapped(config: ReplayConfig, num_envs: usize, path: &Path) -> Result<Self, RlError> {
        let frames = FrameStore::mapped(path, config.capacity, config.frame_len())?;
        Ok(Self::with_store(config, num_envs, frames))
    }

    fn with_store(config: ReplayConfig, num_envs: usize, frames: FrameStore) -> Self {
        Self {
            actions: vec![0.0; config.capacity * config.action_dim],
            rewards: vec![0.0; config.capacity],
            config,
            frames,
            episodes: VecDeque::new(),
            head: 0,
            open: vec![None; num_envs],
            cumulative: Vec::new(),
            undo: None,
        }
    }

    /// The shapes and settings.
    pub fn config(&self) -> &ReplayConfig {
        &self.config
    }

    /// Transitions that can be sampled: all of the finished episodes', and those of the open
    /// episodes whose n-step window is complete.
    pub fn len(&self) -> usize {
        self.stored_transitions() + self.open_sampleable().map(|o| self.sampleable(o)).sum::<usize>()
    }

    /// Transitions in finished episodes.
    fn stored_transitions(&self) -> usize {
        self.cumulative.last().copied().unwrap_or(0)
    }

    /// Whether no transition can be sampled.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Frames stored in finished episodes.
    pub fn frames_stored(&self) -> usize {
        self.episodes.iter().map(|e| e.len).sum()
    }

    /// Starts an episode for `env` from its first frame (dropping an unfinished one).
    pub fn begin(&mut self, env: usize, frame: &[u8]) -> Result<(), RlError> {
        self.check_len("frame", self.config.frame_len(), frame.len())?;
        let slot =
            self.open.get_mut(env).ok_or(RlError::ReplayUsage("begin for an env the buffer was not made for"))?;
        *slot = Some(OpenEpisode { frames: frame.to_vec(), ..Default::default() });
        Ok(())
    }

    /// Records that `env` took `action`, got `reward` and saw `next_frame`; with `end`, its
    /// episode is finished and stored (call [`ReplayBuffer::begin`] for the next one).
    pub fn push(
        &mut self,
        env: usize,
        action: &[f32],
        reward: f32,
        next_frame: &[u8],
        end: Option<EpisodeEnd>,
    ) -> Result<(), RlError> {
        self.check_len("action", self.config.action_dim, action.len())?;
        self.check_len("frame", self.config.frame_len(), next_frame.len())?;
        let open = self
            .open
            .get_mut(env)
            .and_then(Option::as_mut)
            .ok_or(RlError::ReplayUsage("push before begin: start each env's episode with its first frame"))?;
        open.actions.extend_from_slice(action);
        open.rewards.push(reward);
        open.frames.extend_from_slice(next_frame);
        if let Some(end) = end {
            let episode = self.open[env].take().expect("checked above");
            self.store(episode, end)?;
        }
        Ok(())
    }

    /// What `env` has played of its running episode: frames [steps + 1, C, H, W], actions
    /// [steps, A] and rewards [steps]; None before its first [`ReplayBuffer::begin`].
    pub fn open_episode(&self, env: usize) -> Option<OpenEpisodeView<'_>> {
        self.open.get(env)?.as_ref().map(|o| OpenEpisodeView {
            frames: &o.frames,
            actions: &o.actions,
            rewards: &o.rewards,
        })
    }

    fn store(&mut self, episode: OpenEpisode, end: EpisodeEnd) -> Result<(), RlError> {
        let (frame_len, capacity) = (self.config.frame_len(), self.config.capacity);
        let len = episode.rewards.len() + 1;
        if len > capacity {
            return Err(RlError::EpisodeTooLong { slots: len, capacity });
        }
        let start = if self.head + len > capacity { 0 } else { self.head };
        let end_slot = start + len;
        self.episodes.retain(|e| e.start + e.len <= start || e.start >= end_slot);
        if let Some(undo) = self.undo.as_mut() {
            undo.save(start, len, &self.frames, frame_len)?;
        }
        self.frames.write(start, &episode.frames, frame_len);
        let a = self.config.action_dim;
        self.actions[start * a..(start + len - 1) * a].copy_from_slice(&episode.actions);
        self.rewards[start..start + len - 1].copy_from_slice(&episode.rewards);
        self.episodes.push_back(Episode { start, len, end });
        self.head = end_slot;
        self.rebuild_index();
        Ok(())
    }

    fn rebuild_index(&mut self) {
        let mut total = 0;
        self.cumulative = self
            .episodes
            .iter()
            .map(|e| {
                total += e.transitions();
                total
            })
            .collect();
    }

    fn check_len(&self, what: &'static str, expected: usize, got: usize) -> Result<(), RlError> {
        if expected == got {
            Ok(())
        } else {
            Err(RlError::ReplayShape { what, expected, got })
        }
    }

    /// The bookkeeping to save with a checkpoint; frames are made durable in their file.
    pub fn state(&self) -> Result<ReplayState, RlError> {
        self.frames.flush()?;
        Ok(ReplayState {
            episodes: self.episodes.iter().copied().collect(),
            head: self.head,
            actions: self.actions.clone(),
            rewards: self.rewards.clone(),
        })
    }

    /// Guards the frames of the stored episodes with a fresh undo log at `path`, to call once the
    /// checkpoint holding [`ReplayBuffer::state`] is in place: until the next call, a frame about
    /// to be overwritten is saved there first, so a resume from that checkpoint finds it.
    pub fn protect(&mut self, path: &Path) -> Result<(), RlError> {
        let slots = self.episodes.iter().flat_map(|e| e.start..e.start + e.len);
        self.undo = Some(UndoLog::create(path, self.config.capacity, slots, self.config.frame_len())?);
        Ok(())
    }

    /// Takes back a saved [`ReplayState`] over the same frames file, first writing back the frames
    /// the undo log at `undo` saved since (see [`ReplayBuffer::protect`]), then guarding them
    /// again with a fresh log there; open episodes are dropped.
    pub fn restore(&mut self, state: ReplayState, undo: &Path) -> Result<(), RlError> {
        self.check_len("saved actions", self.actions.len(), state.actions.len())?;
        self.check_len("saved rewards", self.rewards.len(), state.rewards.len())?;
        if let Some(e) = state.episodes.iter().find(|e| e.len == 0 || e.start + e.len > self.config.capacity) {
            return Err(RlError::ReplayUsage(if e.len == 0 {
                "the saved state holds an empty episode; start a fresh run"
            } else {
                "the saved state holds an episode past the buffer's end; resume with the same --replay-capacity"
            }));
        }
        undo::apply(undo, &mut self.frames, self.config.frame_len())?;
        self.episodes = state.episodes.into();
        self.head = state.head;
        self.actions = state.actions;
        self.rewards = state.rewards;
        self.open.iter_mut().for_each(|o| *o = None);
        self.rebuild_index();
        self.protect(undo)
    }
}
