//! What the trainer needs of its environments: a batch of pixel envs with auto-reset, the
//! tabletop tasks behind that shape, action repeat over any of them, and frame stacks.

use lfvoid_envs::render::Renderer;
use lfvoid_envs::{EnvConfig, EnvError, VecEnv};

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
    /// Steps env i with `actions[i * A..(i + 1) * A]`.
    fn step(&mut self, actions: &[f32]) -> Result<EnvStep, EnvError>;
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

    fn step(&mut self, actions: &[f32]) -> Result<EnvStep, EnvError> {
        let actions: Vec<&[f32]> = actions.chunks(self.action_dim()).collect();
        let step = self.envs.step(&actions)?;
        Ok(EnvStep {
            obs: step.obs.pixels,
            reward: step.reward,
            terminated: step.terminated,
            truncated: step.truncated,
            success: step.info.iter().map(|i| i.success).collect(),
            markers_wiped: step.info.iter().map(|i| i.markers_wiped).collect(),
            final_obs: step.final_observations,
        })
    }
}

/// Repeats each action `repeat` times, summing rewards (DrQ-v2's action repeat 2). An env whose
/// episode ends within the repeats takes zero actions in the remaining ones; its next episode's
/// first frame is the one after them.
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

    fn step(&mut self, actions: &[f32]) -> Result<EnvStep, EnvError> {
        let (n, a) = (self.num_envs(), self.action_dim());
        let mut total = EnvStep::default();
        let mut actions = actions.to_vec();
        for k in 0..self.repeat.max(1) {
            let step = self.inner.step(&actions)?;
            if k == 0 {
                total = step;
            } else {
                for i in 0..n {
                    let ended = total.terminated[i] || total.truncated[i];
                    if !ended {
                        total.reward[i] += step.reward[i];
                        total.terminated[i] = step.terminated[i];
                        total.truncated[i] = step.truncated[i];
                        total.success[i] = step.success[i];
                        total.markers_wiped[i] = step.markers_wiped[i];
                        total.final_obs[i] = step.final_obs[i].clone();
                    }
                }
                total.obs = step.obs;
            }
            for i in 0..n {
                if total.terminated[i] || total.truncated[i] {
                    actions[i * a..(i + 1) * a].iter_mut().for_each(|x| *x = 0.0);
                }
            }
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
