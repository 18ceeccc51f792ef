//! What the trainer needs of its environments: a batch of pixel envs with auto-reset, the
//! tabletop tasks behind that shape, action repeat over any of them, and frame stacks.

use lfvoid_envs::render::Renderer;
use lfvoid_envs::{EnvConfig, EnvError, Transition, VecEnv};

/// One step of every env; for an env whose episode ended, `obs` is the next episode's first
/// observation and `final_obs` the last one of the episode that ended.
#[derive(Debug, Clone, Default)]
pub struct EnvStep {
    /// Frames [N, C, H, W] after the step.
    pub obs: Vec<u8>,
    /// True rewards.
    pub reward: Vec<f32>,
    /// Episodes that ended with no future (solved or failed).
    pub terminated: Vec<bool>,
    /// Episodes cut at the horizon.
    pub truncated: Vec<bool>,
    /// Whether the task is solved.
    pub success: Vec<bool>,
    /// Markers wiped so far in the episode (Wipe; 0 elsewhere).
    pub markers_wiped: Vec<u32>,
    /// The last frame [C, H, W] of episodes that just ended.
    pub final_obs: Vec<Option<Vec<u8>>>,
}

impl EnvStep {
    /// Appends the entry of an env left out of a masked step (see [`PixelEnvs::step_masked`]).
    pub fn push_idle(&mut self) {
        self.reward.push(0.0);
        self.terminated.push(false);
        self.truncated.push(false);
        self.success.push(false);
        self.markers_wiped.push(0);
        self.final_obs.push(None);
    }
}

/// A batch of pixel envs with gymnasium's vector-env shape and automatic reset.
pub trait PixelEnvs {
    /// Envs in the batch.
    fn num_envs(&self) -> usize;
    /// One frame: [channels, height, width].
    fn frame(&self) -> [usize; 3];
    /// Action components, each in [-1, 1].
    fn action_dim(&self) -> usize;
    /// Starts env i from `seeds[i]`; frames [N, C, H, W].
    fn reset(&mut self, seeds: &[u64]) -> Result<Vec<u8>, EnvError>;
    /// The seed each env's running episode started from: `reset` with them and the same actions
    /// play these episodes again, frame for frame (a checkpoint relies on it).
    fn episode_seeds(&self) -> Vec<u64>;
    /// Steps env i with `actions[i * A..(i + 1) * A]`.
    fn step(&mut self, actions: &[f32]) -> Result<EnvStep, EnvError> {
        self.step_masked(actions, &vec![true; self.num_envs()])
    }
    /// Steps the envs with `active[i]` only; one left out keeps its state (no reset either), shows
    /// its current frame in `obs` and reports reward 0, no end, no success and no final frame.
    fn step_masked(&mut self, actions: &[f32], active: &[bool]) -> Result<EnvStep, EnvError>;
}

/// The tabletop tasks of lfvoid-envs as [`PixelEnvs`].
pub struct TaskEnvs {
    envs: VecEnv,
    size: usize,
}

impl TaskEnvs {
    /// `num_envs` envs of `config` rendered at `size` x `size` on the given device.
    pub fn new(
        config: EnvConfig,
        num_envs: usize,
        size: u32,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
    ) -> Result<Self, EnvError> {
        let renderer = Renderer::new(device, queue, size)?;
        Ok(Self { envs: VecEnv::new(config, num_envs, Some(renderer))?, size: size as usize })
    }
}

impl PixelEnvs for TaskEnvs {
    fn num_envs(&self) -> usize {
        self.envs.num_envs()
    }

    fn frame(&self) -> [usize; 3] {
        [3, self.size, self.size]
    }

    fn action_dim(&self) -> usize {
        self.envs.config().action_dim()
    }

    fn reset(&mut self, seeds: &[u64]) -> Result<Vec<u8>, EnvError> {
        Ok(self.envs.reset(seeds)?.pixels)
    }

    fn episode_seeds(&self) -> Vec<u64> {
        self.envs.seeds().to_vec()
    }

    fn step_masked(&mut self, actions: &[f32], active: &[bool]) -> Result<EnvStep, EnvError> {
        let actions: Vec<&[f32]> = actions.chunks(self.action_dim()).collect();
        let step = self.envs.step_masked(&actions, active)?;
        let field = |f: fn(&Transition) -> _| step.transitions.iter().map(|t| t.as_ref().is_some_and(f)).collect();
        Ok(EnvStep {
            reward: step.transitions.iter().map(|t| t.as_ref().map_or(0.0, |t| t.reward)).collect(),
            terminated: field(|t| t.terminated),
            truncated: field(|t| t.truncated),
            success: field(|t| t.info.success),
            markers_wiped: step.transitions.iter().map(|t| t.as_ref().map_or(0, |t| t.info.markers_wiped)).collect(),
            obs: step.obs.pixels,
            final_obs: step.final_observations,
        })
    }
}

/// Repeats each action `repeat` times, summing rewards (DrQ-v2's action repeat 2). An env's
/// repeat stops at its episode's end: it sits out the remaining repeats, so a new episode takes
/// no step before the agent sees its first frame, the reset observation.
pub struct ActionRepeat<E> {
    /// The wrapped envs.
    pub inner: E,
    /// Env steps per agent step.
    pub repeat: usize,
}

impl<E: PixelEnvs> PixelEnvs for ActionRepeat<E> {
    fn num_envs(&self) -> usize {
        self.inner.num_envs()
    }

    fn frame(&self) -> [usize; 3] {
        self.inner.frame()
    }

    fn action_dim(&self) -> usize {
        self.inner.action_dim()
    }

    fn reset(&mut self, seeds: &[u64]) -> Result<Vec<u8>, EnvError> {
        self.inner.reset(seeds)
    }

    fn episode_seeds(&self) -> Vec<u64> {
        self.inner.episode_seeds()
    }

    fn step_masked(&mut self, actions: &[f32], active: &[bool]) -> Result<EnvStep, EnvError> {
        let mut total = self.inner.step_masked(actions, active)?;
        let mut active = active.to_vec();
        for _ in 1..self.repeat.max(1) {
            for (i, run) in active.iter_mut().enumerate() {
                *run &= !(total.terminated[i] || total.truncated[i]);
            }
            if !active.contains(&true) {
                break;
            }
            let step = self.inner.step_masked(actions, &active)?;
            for i in (0..active.len()).filter(|&i| active[i]) {
                total.reward[i] += step.reward[i];
                total.terminated[i] = step.terminated[i];
                total.truncated[i] = step.truncated[i];
                total.success[i] = step.success[i];
                total.markers_wiped[i] = step.markers_wiped[i];
                total.final_obs[i] = step.final_obs[i].clone();
            }
            total.obs = step.obs;
        }
        Ok(total)
    }
}

/// The last `depth` frames of each env, the newest last, as the agent's observation.
pub struct FrameStacks {
    frame_len: usize,
    depth: usize,
    stacks: Vec<Vec<u8>>,
}

impl FrameStacks {
    /// Stacks of `depth` frames of `frame_len` bytes for `num_envs` envs, filled from `first`
    /// [N, C, H, W] (each env's first frame repeated, as after a reset).
    pub fn new(first: &[u8], num_envs: usize, frame_len: usize, depth: usize) -> Self {
        let stacks = (0..num_envs).map(|i| first[i * frame_len..(i + 1) * frame_len].repeat(depth)).collect();
        Self { frame_len, depth, stacks }
    }

    /// Pushes env `i`'s new frame; `reset` refills its stack with it.
    pub fn push(&mut self, i: usize, frame: &[u8], reset: bool) {
        let stack = &mut self.stacks[i];
        if reset {
            *stack = frame.repeat(self.depth);
        } else {
            stack.drain(..self.frame_len);
            stack.extend_from_slice(frame);
        }
    }

    /// All stacks, [N, depth * C, H, W].
    pub fn all(&self) -> Vec<u8> {
        self.stacks.concat()
    }
}
