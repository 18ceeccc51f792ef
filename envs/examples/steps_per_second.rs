//! Env steps per second under uniform random pose actions, rendered at 84×84 and physics only, for
//! 1 and 16 envs per task: the figures of `envs/README.md`'s difficulty table, next to
//! `tools/reference/robosuite_wipe_bench.py`'s (which times robosuite the same way: random actions,
//! episodes that end reset inside the timed loop). Timings belong here, never in tests.
//!
//! `cargo run --release -p lfvoid-envs --example steps_per_second [STEPS]` (default 300 env steps
//! per measurement, after 10 untimed vector steps).

use std::time::Instant;

use lfvoid_envs::policy::{Policy, PolicyKind};
use lfvoid_envs::render::{Renderer, RL_SIZE};
use lfvoid_envs::{EnvConfig, EnvError, TaskKind, VecEnv};

/// Env counts measured.
const SIZES: [usize; 2] = [1, 16];
/// Untimed vector steps before each measurement.
const WARMUP: usize = 10;

/// Env steps per second of `steps` env steps (at least 20 vector steps) of `n` envs of `task`.
fn steps_per_second(task: TaskKind, n: usize, renderer: Option<Renderer>, steps: usize) -> Result<f64, EnvError> {
    let mut envs = VecEnv::new(EnvConfig::new(task), n, renderer)?;
    let seeds: Vec<u64> = (0..n as u64).collect();
    envs.reset(&seeds)?;
    let mut policies: Vec<Policy> = seeds.iter().map(|&s| Policy::new(PolicyKind::Random, s)).collect();
    let mut step = |envs: &mut VecEnv| {
        let actions: Vec<Vec<f32>> = envs.envs().iter().zip(&mut policies).map(|(env, p)| p.act(env)).collect();
        envs.step(&actions).map(|_| ())
    };
    for _ in 0..WARMUP {
        step(&mut envs)?;
    }
    let rounds = (steps / n).max(20);
    let start = Instant::now();
    for _ in 0..rounds {
        step(&mut envs)?;
    }
    Ok((rounds * n) as f64 / start.elapsed().as_secs_f64())
}

fn main() -> Result<(), EnvError> {
    let steps = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(300);
    let (device, queue) = lfvoid_envs::gpu::headless_device()?;
    for task in TaskKind::ALL {
        for n in SIZES {
            let rendered = steps_per_second(task, n, Some(Renderer::new(&device, &queue, RL_SIZE)?), steps)?;
            let physics = steps_per_second(task, n, None, steps)?;
            println!("{task}, {n} envs: {rendered:.0} steps/s rendered at 84x84, {physics:.0} physics only");
        }
    }
    Ok(())
}
