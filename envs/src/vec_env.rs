//! Many envs behind gymnasium's vector-env shape: `reset(seeds) -> obs` and
//! `step(actions) -> (obs, reward, terminated, truncated, info)`, with automatic reset. Physics of
//! all envs runs in parallel (each env owns its world, so results do not depend on scheduling);
//! observations come from one batched render.

use rayon::prelude::*;

use crate::action::checked_action;
use crate::env::{Env, EnvConfig, StepInfo, Transition};
use crate::error::EnvError;
use crate::render::{Frames, Renderer};
use crate::scene::Scene;

/// What one vectorised step returns, one entry per env.
#[derive(Clone, Debug)]
pub struct VecStep {
    /// Observations [N, 3, H, W] after the step; for envs whose episode just ended, the first
    /// observation of the next episode (the final one is in `final_observations`).
    pub obs: Frames,
    /// True rewards.
    pub reward: Vec<f32>,
    /// Episodes that ended before the horizon: solved, or failed (`info[i].end` says which).
    pub terminated: Vec<bool>,
    /// Episodes that ended at the horizon.
    pub truncated: Vec<bool>,
    /// Per-env details of the step taken (before any automatic reset).
    pub info: Vec<StepInfo>,
    /// For envs whose episode just ended, the last observation of that episode, [3, H, W].
    pub final_observations: Vec<Option<Vec<u8>>>,
}

/// What a step of some of the envs returns ([`VecEnv::step_masked`]), one entry per env.
#[derive(Clone, Debug)]
pub struct MaskedStep {
    /// Observations [N, 3, H, W] after the step, as in [`VecStep::obs`]; an env left out shows
    /// its unchanged state.
    pub obs: Frames,
    /// The transition each stepped env took; `None` for the envs left out.
    pub transitions: Vec<Option<Transition>>,
    /// For envs whose episode just ended, the last observation of that episode, [3, H, W].
    pub final_observations: Vec<Option<Vec<u8>>>,
}

/// A batch of envs of one task.
pub struct VecEnv {
    config: EnvConfig,
    envs: Vec<Env>,
    seeds: Vec<u64>,
    renderer: Option<Renderer>,
}

/// The seed of the episode after one reset with `seed` (SplitMix64's output function), so that a
/// batch reset once with given seeds replays identically.
pub fn next_episode_seed(seed: u64) -> u64 {
    let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl VecEnv {
    /// `num_envs` envs of `config`. With a renderer, observations are its frames through
    /// `config.camera`; without, they are empty ([N, 3, 0, 0]), for physics-only use.
    pub fn new(config: EnvConfig, num_envs: usize, renderer: Option<Renderer>) -> Result<Self, EnvError> {
        if num_envs == 0 {
            return Err(EnvError::NoEnvs);
        }
        Ok(Self { config, envs: Vec::new(), seeds: vec![0; num_envs], renderer })
    }

    /// The configuration every env runs (its `action_dim()` is the width each action must have).
    pub fn config(&self) -> EnvConfig {
        self.config
    }

    /// Number of envs.
    pub fn num_envs(&self) -> usize {
        self.seeds.len()
    }

    /// The seed each env's running episode was reset from (with automatic resets, the next of
    /// its sequence): a reset with them starts these episodes again.
    pub fn seeds(&self) -> &[u64] {
        &self.seeds
    }

    /// The envs (for scripted policies, state dumps and tests); empty before the first reset.
    pub fn envs(&self) -> &[Env] {
        &self.envs
    }

    /// Starts a new episode in every env, env `i` from `seeds[i]`.
    pub fn reset(&mut self, seeds: &[u64]) -> Result<Frames, EnvError> {
        self.check_len("seeds", seeds.len())?;
        let config = self.config;
        self.envs = seeds.par_iter().map(|&seed| Env::new(config, seed)).collect();
        self.seeds = seeds.to_vec();
        let scenes: Vec<Scene> = self.envs.iter().map(|e| e.scene(false)).collect();
        self.observe(&scenes)
    }

    /// Steps every env with its action of `config().action_dim()` components (each clipped to
    /// [-1, 1]); envs whose episode ends are reset at once from the next seed of their sequence.
    /// An action of the wrong length or with a NaN or infinite component is an error and no env
    /// is stepped.
    pub fn step<A: AsRef<[f32]> + Sync>(&mut self, actions: &[A]) -> Result<VecStep, EnvError> {
        let step = self.step_masked(actions, &vec![true; self.num_envs()])?;
        let transitions: Vec<Transition> = step.transitions.into_iter().flatten().collect();
        Ok(VecStep {
            obs: step.obs,
            reward: transitions.iter().map(|t| t.reward).collect(),
            terminated: transitions.iter().map(|t| t.terminated).collect(),
            truncated: transitions.iter().map(|t| t.truncated).collect(),
            info: transitions.into_iter().map(|t| t.info).collect(),
            final_observations: step.final_observations,
        })
    }

    /// [`VecEnv::step`] for the envs with `active[i]` only: the others are neither stepped nor
    /// reset (an action repeat that stops at an episode's end, an evaluation env whose episode
    /// is over); every env is observed.
    pub fn step_masked<A: AsRef<[f32]> + Sync>(
        &mut self,
        actions: &[A],
        active: &[bool],
    ) -> Result<MaskedStep, EnvError> {
        self.check_len("actions", actions.len())?;
        self.check_len("active flags", active.len())?;
        if self.envs.is_empty() {
            return Err(EnvError::NotReset);
        }
        for (i, a) in actions.iter().enumerate().filter(|&(i, _)| active[i]) {
            checked_action(i, self.config.action, a.as_ref())?;
        }
        let transitions = self
            .envs
            .par_iter_mut()
            .zip(actions)
            .enumerate()
            .map(|(i, (env, action))| if active[i] { env.step(action, i).map(Some) } else { Ok(None) })
            .collect::<Result<Vec<_>, _>>()?;

        let mut final_scenes = Vec::new();
        let mut ended = Vec::new();
        for (i, t) in transitions.iter().enumerate() {
            if t.as_ref().is_some_and(|t| t.terminated || t.truncated) {
                final_scenes.push(self.envs[i].scene(false));
                ended.push(i);
            }
        }
        let config = self.config;
        for &i in &ended {
            self.seeds[i] = next_episode_seed(self.seeds[i]);
        }
        let seeds = &self.seeds;
        self.envs.par_iter_mut().enumerate().filter(|(i, _)| ended.contains(i)).for_each(|(i, env)| {
            *env = Env::new(config, seeds[i]);
        });

        let mut scenes: Vec<Scene> = self.envs.iter().map(|e| e.scene(false)).collect();
        scenes.extend(final_scenes);
        let mut obs = self.observe(&scenes)?;
        let n = self.num_envs();
        let mut final_observations = vec![None; n];
        for (k, &i) in ended.iter().enumerate() {
            final_observations[i] = Some(obs.frame(n + k).to_vec()).filter(|f| !f.is_empty());
        }
        obs.pixels.truncate(n * obs.frame_len());
        obs.shape[0] = n;
        Ok(MaskedStep { obs, transitions, final_observations })
    }

    fn observe(&mut self, scenes: &[Scene]) -> Result<Frames, EnvError> {
        match &mut self.renderer {
            Some(renderer) => renderer.render(scenes),
            None => Ok(Frames::zeros(scenes.len(), 0)),
        }
    }

    fn check_len(&self, what: &'static str, got: usize) -> Result<(), EnvError> {
        let expected = self.num_envs();
        if got == expected {
            Ok(())
        } else {
            Err(EnvError::BatchSize { what, expected, got })
        }
    }
}
