//! Evaluation counts exactly the episodes of its seed list, whatever the number of envs: a stub
//! env whose episodes from some seeds succeed early (3 steps) and from the others fail at the
//! horizon (20 steps) gives a known success rate. Counting the first episodes to finish, as a
//! batch of auto-resetting envs offers them, reports the early successes first.

use lfvoid::rl::agent::{Agent, AgentConfig};
use lfvoid::rl::env::{EnvStep, PixelEnvs};
use lfvoid::rl::eval::{evaluate, evaluation_seeds};
use lfvoid::rl::networks::NetworkConfig;
use lfvoid::Gpu;
use lfvoid_envs::EnvError;

const SIZE: usize = 24;
const SUCCESS_STEPS: u32 = 3;
const HORIZON: u32 = 20;

/// An episode from `seed` succeeds iff the seed is a multiple of 3.
fn succeeds(seed: u64) -> bool {
    seed.is_multiple_of(3)
}

/// Envs that ignore their actions: the seed decides the episode. They reset automatically, the
/// next episode from the seed one above.
struct SeededOutcomes {
    seeds: Vec<u64>,
    steps: Vec<u32>,
}

impl PixelEnvs for SeededOutcomes {
    fn num_envs(&self) -> usize {
        self.seeds.len()
    }

    fn frame(&self) -> [usize; 3] {
        [3, SIZE, SIZE]
    }

    fn action_dim(&self) -> usize {
        2
    }

    fn reset(&mut self, seeds: &[u64]) -> Result<Vec<u8>, EnvError> {
        self.seeds = seeds.to_vec();
        self.steps = vec![0; seeds.len()];
        Ok(vec![0; seeds.len() * 3 * SIZE * SIZE])
    }

    fn episode_seeds(&self) -> Vec<u64> {
        self.seeds.clone()
    }

    fn step_masked(&mut self, _actions: &[f32], active: &[bool]) -> Result<EnvStep, EnvError> {
        let mut out = EnvStep::default();
        for (i, &on) in active.iter().enumerate() {
            if !on {
                out.push_idle();
                continue;
            }
            self.steps[i] += 1;
            let seed = self.seeds[i];
            let success = succeeds(seed) && self.steps[i] >= SUCCESS_STEPS;
            let truncated = !success && self.steps[i] >= HORIZON;
            out.reward.push(if success { 10.0 } else { -1.0 });
            out.terminated.push(success);
            out.truncated.push(truncated);
            out.success.push(success);
            out.markers_wiped.push((seed % 5) as u32);
            out.final_obs.push((success || truncated).then(|| vec![0; 3 * SIZE * SIZE]));
            if success || truncated {
                self.seeds[i] = seed + 1;
                self.steps[i] = 0;
            }
        }
        out.obs = vec![0; self.num_envs() * 3 * SIZE * SIZE];
        Ok(out)
    }
}

#[test]
fn the_success_rate_is_exact_for_1_4_and_16_envs() {
    let gpu = Gpu::from_env().expect("a GPU or the software adapter");
    let networks =
        NetworkConfig { obs: [3, SIZE, SIZE], action_dim: 2, conv_channels: 4, feature_dim: 8, hidden_dim: 16 };
    let agent = Agent::new(&gpu, AgentConfig::drq_v2(networks, 1)).unwrap();
    // Seeds 3000..3010: 3000, 3003, 3006, 3009 succeed.
    let seeds = evaluation_seeds(3000, 10);
    let expected_rate = seeds.iter().filter(|&&s| succeeds(s)).count() as f32 / seeds.len() as f32;
    assert_eq!(expected_rate, 0.4);
    let mut first = None;
    for num_envs in [1, 4, 16] {
        let mut envs = SeededOutcomes { seeds: vec![0; num_envs], steps: vec![0; num_envs] };
        let result = evaluate(&agent, None, &mut envs, &seeds, 1).unwrap();
        assert_eq!(result.success_rate, expected_rate, "{num_envs} envs");
        assert_eq!(result.episodes.iter().map(|e| e.seed).collect::<Vec<_>>(), seeds, "{num_envs} envs");
        for e in &result.episodes {
            let steps = if succeeds(e.seed) { SUCCESS_STEPS } else { HORIZON };
            assert_eq!((e.success, e.steps), (succeeds(e.seed), steps), "{num_envs} envs, seed {}", e.seed);
            assert_eq!(e.episode_return, if e.success { 10.0 - (steps - 1) as f32 } else { -(steps as f32) });
            assert_eq!(e.markers_wiped, (e.seed % 5) as u32);
        }
        let mean_wiped = seeds.iter().map(|s| (s % 5) as f32).sum::<f32>() / seeds.len() as f32;
        assert_eq!(result.mean_markers_wiped, mean_wiped);
        match &first {
            None => first = Some(result),
            Some(f) => assert_eq!(&result, f, "{num_envs} envs evaluate as 1 env does"),
        }
    }
}
