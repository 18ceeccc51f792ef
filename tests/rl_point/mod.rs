//! A tiny pixel task for the learning tests: steer a red point sideways onto a green target in a
//! 24x24 image (one action component: the horizontal velocity). Episodes start the point at a
//! place on the target's row drawn from the episode's seed, end with success within 0.2 of the
//! target (terminated) or after 10 steps (truncated), and the env resets from the next seed of
//! its sequence; the true reward is minus the distance. A variant fails instead of succeeding
//! near the target, for the failure-end rules.

use lfvoid::philox::PhiloxStream;
use lfvoid::rl::env::{EnvStep, PixelEnvs};
use lfvoid_envs::{next_episode_seed, EnvError};

/// Image side.
pub const SIZE: usize = 24;
const TARGET: [f32; 2] = [0.0, 0.0];
const SPEED: f32 = 0.4;
const RADIUS: f32 = 0.2;
const HORIZON: u32 = 10;

/// Draws the target and, when given, the point as 3x3 squares.
pub fn render(point: Option<[f32; 2]>) -> Vec<u8> {
    let mut image = vec![0u8; 3 * SIZE * SIZE];
    let mut square = |channel: usize, at: [f32; 2]| {
        let cell = |v: f32| (((v + 1.0) / 2.0 * (SIZE - 3) as f32).round() as usize + 1).min(SIZE - 2);
        let (cy, cx) = (cell(at[1]), cell(at[0]));
        for y in cy - 1..=cy + 1 {
            for x in cx - 1..=cx + 1 {
                image[(channel * SIZE + y) * SIZE + x] = 255;
            }
        }
    };
    square(1, TARGET);
    if let Some(p) = point {
        square(0, p);
    }
    image
}

/// Goal images: the point on the target, jittered within the success radius.
pub fn goal_images(count: usize, seed: u64) -> Vec<u8> {
    let mut rng = PhiloxStream::new(seed, 77);
    (0..count).flat_map(|_| render(Some([TARGET[0] + (rng.uniform() - 0.5) * RADIUS, TARGET[1]]))).collect()
}

/// A batch of point envs.
pub struct PointEnvs {
    points: Vec<[f32; 2]>,
    steps: Vec<u32>,
    seeds: Vec<u64>,
    failure_radius: Option<f32>,
}

impl PointEnvs {
    /// `num_envs` envs.
    pub fn new(num_envs: usize) -> Self {
        Self {
            points: vec![[0.0; 2]; num_envs],
            steps: vec![0; num_envs],
            seeds: vec![0; num_envs],
            failure_radius: None,
        }
    }

    /// The task with a failure region: coming within `radius` (wider than the success radius) of
    /// the target ends the episode failed, terminated and not solved, so no episode succeeds.
    #[allow(dead_code, reason = "only the failure-end test among the binaries sharing this module uses it")]
    pub fn with_failure_region(mut self, radius: f32) -> Self {
        assert!(radius > RADIUS && radius < 2.0 * RADIUS, "between the success radius and the start distance");
        self.failure_radius = Some(radius);
        self
    }

    fn start(&mut self, i: usize, seed: u64) {
        self.seeds[i] = seed;
        let mut rng = PhiloxStream::new(seed, 5);
        loop {
            let p = [rng.uniform() * 2.0 - 1.0, TARGET[1]];
            if distance(p) > 2.0 * RADIUS {
                self.points[i] = p;
                break;
            }
        }
        self.steps[i] = 0;
    }

    fn frames(&self) -> Vec<u8> {
        self.points.iter().flat_map(|&p| render(Some(p))).collect()
    }
}

fn distance(p: [f32; 2]) -> f32 {
    ((p[0] - TARGET[0]).powi(2) + (p[1] - TARGET[1]).powi(2)).sqrt()
}

impl PixelEnvs for PointEnvs {
    fn num_envs(&self) -> usize {
        self.points.len()
    }

    fn frame(&self) -> [usize; 3] {
        [3, SIZE, SIZE]
    }

    fn action_dim(&self) -> usize {
        1
    }

    fn reset(&mut self, seeds: &[u64]) -> Result<Vec<u8>, EnvError> {
        for (i, &seed) in seeds.iter().enumerate() {
            self.start(i, seed);
        }
        Ok(self.frames())
    }

    fn episode_seeds(&self) -> Vec<u64> {
        self.seeds.clone()
    }

    fn step_masked(&mut self, actions: &[f32], active: &[bool]) -> Result<EnvStep, EnvError> {
        let n = self.num_envs();
        let mut out = EnvStep::default();
        for (i, action) in actions.iter().enumerate().take(n) {
            if !active[i] {
                out.push_idle();
                continue;
            }
            let p = &mut self.points[i];
            p[0] = (p[0] + SPEED * action.clamp(-1.0, 1.0)).clamp(-1.0, 1.0);
            self.steps[i] += 1;
            let d = distance(*p);
            let failed = self.failure_radius.is_some_and(|r| d < r);
            let success = !failed && d < RADIUS;
            let truncated = !success && !failed && self.steps[i] >= HORIZON;
            let ended = success || failed || truncated;
            out.reward.push(-d);
            out.terminated.push(success || failed);
            out.truncated.push(truncated);
            out.success.push(success);
            out.markers_wiped.push(0);
            out.final_obs.push(ended.then(|| render(Some(*p))));
            if ended {
                self.start(i, next_episode_seed(self.seeds[i]));
            }
        }
        out.obs = self.frames();
        Ok(out)
    }
}
