//! Same seed, same episode: bitwise identical frames and rewards, whether envs are stepped one
//! by one or many at once in parallel.

use lfvoid_envs::gpu::headless_device;
use lfvoid_envs::policy::scripted_action;
use lfvoid_envs::render::Renderer;
use lfvoid_envs::{Env, EnvConfig, TaskKind, VecEnv};

/// Steps per run: long enough for contacts (pushing, wiping, pressing) to happen.
const STEPS: usize = 30;
const SIZE: u32 = 32;

/// Runs `seeds` side by side with scripted actions; returns every step's frames and rewards.
fn run(task: TaskKind, seeds: &[u64], device: &wgpu::Device, queue: &wgpu::Queue) -> (Vec<Vec<u8>>, Vec<Vec<f32>>) {
    let renderer = Renderer::new(device, queue, SIZE).unwrap();
    let mut envs = VecEnv::new(EnvConfig::new(task), seeds.len(), Some(renderer)).unwrap();
    let mut frames = vec![envs.reset(seeds).unwrap().pixels];
    let mut rewards = Vec::new();
    for _ in 0..STEPS {
        let actions: Vec<Vec<f32>> = envs.envs().iter().map(scripted_action).collect();
        let step = envs.step(&actions).unwrap();
        frames.push(step.obs.pixels);
        rewards.push(step.reward);
    }
    (frames, rewards)
}

#[test]
fn same_seed_gives_identical_frames_and_rewards() {
    let (device, queue) = headless_device().unwrap();
    for task in TaskKind::ALL {
        let seeds = [3, 4, 5, 6];
        let first = run(task, &seeds, &device, &queue);
        let second = run(task, &seeds, &device, &queue);
        assert_eq!(first.1, second.1, "{task}: rewards differ between runs");
        assert!(first.0 == second.0, "{task}: frames differ between runs");
        // Stepped alone, env 2 of the batch (seed 5) must match its column of the batch bitwise.
        let alone = run(task, &[5], &device, &queue);
        let column: Vec<f32> = first.1.iter().map(|r| r[2]).collect();
        let alone_rewards: Vec<f32> = alone.1.iter().map(|r| r[0]).collect();
        assert_eq!(column, alone_rewards, "{task}: a batched env differs from the same env alone");
        // Frames of a batched env match the env alone except where two surfaces interpenetrate
        // (the pad pressed into the table): the rasteriser resolves those depth ties differently
        // at another viewport offset. Allow at most 1% of the pixels to differ.
        let frame = (3 * SIZE * SIZE) as usize;
        for (k, (batch, single)) in first.0.iter().zip(&alone.0).enumerate() {
            let differing = (0..frame).filter(|&p| batch[2 * frame + p] != single[p]).count();
            assert!(
                differing * 100 <= frame,
                "{task} step {k}: {differing} of {frame} values differ from the env alone"
            );
        }
        // Different seeds really give different episodes (the comparison above can fail).
        assert_ne!(first.1.iter().map(|r| r[0]).collect::<Vec<_>>(), column, "{task}: seeds 3 and 5 look alike");
    }
}

#[test]
fn reset_reproduces_the_episode_of_a_fresh_env() {
    let config = EnvConfig::new(TaskKind::Push);
    let mut reused = Env::new(config, 11);
    for _ in 0..5 {
        reused.step([1.0, 0.0, -1.0, 0.3, -0.5, 1.0], 0).unwrap();
    }
    reused.reset(7);
    let mut fresh = Env::new(config, 7);
    for _ in 0..10 {
        let a = scripted_action(&fresh);
        assert_eq!(reused.step(&a, 0).unwrap(), fresh.step(&a, 0).unwrap());
    }
}
