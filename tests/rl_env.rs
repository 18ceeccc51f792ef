//! Action repeat stops at an episode's end: an env whose episode ends within the repeats sits out
//! the rest of them, so the end is reported (never overwritten by the next episode's steps), the
//! reward is the ended episode's alone, and the next observation is the new episode's reset
//! frame. Checked on a stub whose episodes end after 1 or 3 steps, side by side in one batch, and
//! on a real task with a horizon of one step.

use lfvoid::rl::env::{ActionRepeat, EnvStep, PixelEnvs, TaskEnvs};
use lfvoid::Gpu;
use lfvoid_envs::{next_episode_seed, EnvConfig, EnvError, TaskKind};

/// Envs whose episodes end (terminated, solved) after `lengths[i]` steps, each step paying 1.
/// A frame is two bytes: the episode's number in its env and the steps taken in it.
struct FixedLengths {
    lengths: Vec<u8>,
    episode: Vec<u8>,
    steps: Vec<u8>,
    /// Env steps taken, over all episodes.
    taken: Vec<u32>,
}

impl FixedLengths {
    fn new(lengths: &[u8]) -> Self {
        let n = lengths.len();
        Self { lengths: lengths.to_vec(), episode: vec![0; n], steps: vec![0; n], taken: vec![0; n] }
    }

    fn frames(&self) -> Vec<u8> {
        self.episode.iter().zip(&self.steps).flat_map(|(&e, &s)| [e, s]).collect()
    }
}

impl PixelEnvs for FixedLengths {
    fn num_envs(&self) -> usize {
        self.lengths.len()
    }

    fn frame(&self) -> [usize; 3] {
        [1, 1, 2]
    }

    fn action_dim(&self) -> usize {
        1
    }

    fn reset(&mut self, _seeds: &[u64]) -> Result<Vec<u8>, EnvError> {
        self.steps.iter_mut().for_each(|s| *s = 0);
        Ok(self.frames())
    }

    /// Any seed restarts an env's running episode: its number stays, its steps go back to 0.
    fn episode_seeds(&self) -> Vec<u64> {
        vec![0; self.num_envs()]
    }

    fn step_masked(&mut self, _actions: &[f32], active: &[bool]) -> Result<EnvStep, EnvError> {
        let mut out = EnvStep::default();
        for (i, &on) in active.iter().enumerate() {
            if !on {
                out.push_idle();
                continue;
            }
            self.steps[i] += 1;
            self.taken[i] += 1;
            let ended = self.steps[i] == self.lengths[i];
            out.reward.push(1.0);
            out.terminated.push(ended);
            out.truncated.push(false);
            out.success.push(ended);
            out.markers_wiped.push(0);
            out.final_obs.push(ended.then(|| vec![self.episode[i], self.steps[i]]));
            if ended {
                self.episode[i] += 1;
                self.steps[i] = 0;
            }
        }
        out.obs = self.frames();
        Ok(out)
    }
}

#[test]
fn a_repeat_stops_where_an_episode_ends() {
    // Env 0's episodes last 1 step, env 1's 3 steps; 2 repeats per agent step.
    let mut envs = ActionRepeat { inner: FixedLengths::new(&[1, 3]), repeat: 2 };
    assert_eq!(envs.reset(&[0, 0]).unwrap(), [0, 0, 0, 0]);
    let actions = [0.5, 0.5];

    let first = envs.step(&actions).unwrap();
    // Env 0 ended after its one step: one step's reward, the end reported, the next episode's
    // reset frame (episode 1, step 0) observed, the ended episode's last frame kept.
    assert_eq!((first.reward[0], first.terminated[0], first.success[0]), (1.0, true, true));
    assert_eq!(&first.obs[..2], [1, 0]);
    assert_eq!(first.final_obs[0], Some(vec![0, 1]));
    // Env 1 ran both repeats.
    assert_eq!((first.reward[1], first.terminated[1]), (2.0, false));
    assert_eq!(&first.obs[2..], [0, 2]);
    assert_eq!(envs.inner.taken, [1, 2]);

    let second = envs.step(&actions).unwrap();
    assert_eq!((second.reward[0], second.terminated[0]), (1.0, true));
    assert_eq!(&second.obs[..2], [2, 0]);
    // Env 1's episode ended at the first repeat: the second one is not taken.
    assert_eq!((second.reward[1], second.terminated[1], second.success[1]), (1.0, true, true));
    assert_eq!(&second.obs[2..], [1, 0], "the new episode starts from its reset frame");
    assert_eq!(second.final_obs[1], Some(vec![0, 3]));
    assert_eq!(envs.inner.taken, [2, 3]);

    // An env left out by the caller is not stepped at all.
    let third = envs.step_masked(&actions, &[false, true]).unwrap();
    assert_eq!((third.reward[0], third.terminated[0], third.final_obs[0].is_some()), (0.0, false, false));
    assert_eq!(&third.obs[..2], [2, 0]);
    assert_eq!(envs.inner.taken, [2, 5]);
}

#[test]
fn a_real_task_with_a_one_step_horizon_shows_each_new_episodes_reset_frame() {
    let gpu = Gpu::from_env().expect("a GPU or the software adapter");
    let (device, queue) = (gpu.device(), gpu.queue());
    let config = EnvConfig { horizon: 1, ..EnvConfig::new(TaskKind::Led) };
    let seeds = [7, 8];
    let mut envs = ActionRepeat { inner: TaskEnvs::new(config, 2, 16, device, queue).unwrap(), repeat: 2 };
    let mut fresh = TaskEnvs::new(config, 2, 16, device, queue).unwrap();
    envs.reset(&seeds).unwrap();
    let mut next = seeds;
    let actions: Vec<f32> = (0..2 * envs.action_dim()).map(|k| (k % 3) as f32 * 0.3 - 0.3).collect();
    for _ in 0..2 {
        let step = envs.step(&actions).unwrap();
        assert_eq!(step.truncated, [true, true], "a one-step episode ends at every agent step");
        next = next.map(next_episode_seed);
        assert_eq!(step.obs, fresh.reset(&next).unwrap(), "the observation is the next episode's reset frame");
    }
}
