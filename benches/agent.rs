//! The RL agent at DrQ-v2's sizes: one full update (critic and encoder, actor, target critic) at
//! batch 256 on 84x84x9 stacks, one classifier round (10 mixup steps of 128 positives and 128
//! negatives through the encoder and the 10-head ensemble), and the loop's seed-phase agent step
//! (physics, rendering and replay) in frames/s. The PyTorch DrQ-v2 baseline for the first two is
//! tools/reference/bench_agent_torch.py, run on the same machine in the same session.
//!
//! An update takes seconds on the software adapter, so each sample is one iteration (flat
//! sampling, 10 samples) after one warm-up.

use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode, Throughput};
use lfvoid::philox::PhiloxStream;
use lfvoid::rl::agent::{Agent, AgentConfig, UpdateNoise};
use lfvoid::rl::batch::GpuBatch;
use lfvoid::rl::discriminator::{ClassifierBatch, Ensemble, EnsembleConfig, Mixup};
use lfvoid::rl::env::{ActionRepeat, PixelEnvs, TaskEnvs};
use lfvoid::rl::networks::NetworkConfig;
use lfvoid::rl::replay::{Batch, ReplayBuffer};
use lfvoid::rl::trainer::{LoopSettings, Trainer};
use lfvoid::Gpu;
use lfvoid_envs::{EnvConfig, TaskKind};

const BATCH: usize = 256;
const SIZE: usize = 84;
const STACK: usize = 9;
/// Action components of the update's batch, as tools/reference/bench_agent_torch.py has them.
const ACTIONS: usize = 3;

/// DrQ-v2's networks on 84x84x9 stacks driving `action_dim` components.
fn networks(action_dim: usize) -> NetworkConfig {
    NetworkConfig {
        obs: [STACK, SIZE, SIZE],
        action_dim,
        conv_channels: NetworkConfig::DRQ_V2_CONV_CHANNELS,
        feature_dim: NetworkConfig::DRQ_V2_FEATURE_DIM,
        hidden_dim: NetworkConfig::DRQ_V2_HIDDEN_DIM,
    }
}

/// A batch of random pixels and actions.
fn batch(rng: &mut PhiloxStream) -> Batch {
    let pixels =
        |rng: &mut PhiloxStream| (0..BATCH * STACK * SIZE * SIZE).map(|_| (rng.uniform() * 255.0) as u8).collect();
    Batch {
        size: BATCH,
        obs: pixels(rng),
        action: (0..BATCH * ACTIONS).map(|_| rng.uniform() * 2.0 - 1.0).collect(),
        reward: (0..BATCH).map(|_| rng.normal()).collect(),
        discount: vec![0.99f32.powi(3); BATCH],
        next_obs: pixels(rng),
        step_weights: Vec::new(),
        step_obs: None,
    }
}

fn group<'a>(c: &'a mut Criterion, name: &str) -> criterion::BenchmarkGroup<'a, criterion::measurement::WallTime> {
    let mut group = c.benchmark_group(name);
    group
        .sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_millis(1))
        .measurement_time(Duration::from_secs(1));
    group
}

fn agent_update(c: &mut Criterion) {
    let gpu = Gpu::from_env().expect("a GPU or the software adapter");
    let mut agent = Agent::new(&gpu, AgentConfig::drq_v2(networks(ACTIONS), 1)).expect("agent");
    let mut rng = PhiloxStream::new(1, 0);
    let host = batch(&mut rng);
    let mut update = 0u64;
    let name = gpu.adapter_info().name.clone();
    let mut group = group(c, "agent");
    group.bench_function(format!("update batch {BATCH} ({name})"), |b| {
        b.iter(|| {
            let on_gpu = GpuBatch::upload(&gpu, &host, [STACK, SIZE, SIZE], None).unwrap();
            let noise = UpdateNoise::draw(&gpu, BATCH, ACTIONS, 4, 1, update).unwrap();
            update += 1;
            agent.update(&on_gpu, &noise, 0).unwrap().critic_loss.to_scalar().unwrap()
        })
    });
    let config = EnsembleConfig {
        heads: 10,
        in_dim: agent.encoder.repr_dim,
        hidden_dim: NetworkConfig::DRQ_V2_HIDDEN_DIM,
        lr: EnsembleConfig::PAPER_LR,
        seed: 1,
    };
    let rows = 128;
    match Ensemble::new(&gpu, config, 2 * rows) {
        Ok(mut ensemble) => {
            let half = |rng: &mut PhiloxStream| {
                let bytes: Vec<u8> = (0..rows * STACK * SIZE * SIZE).map(|_| (rng.uniform() * 255.0) as u8).collect();
                lfvoid::ops::layout::unpack_u8(&gpu, &bytes, [rows, STACK, SIZE, SIZE]).unwrap()
            };
            let (positives, negatives) = (half(&mut rng), half(&mut rng));
            group.bench_function(format!("classifier round 10 x {rows}+{rows} ({name})"), |b| {
                b.iter(|| {
                    for _ in 0..10 {
                        let pos = agent.encoder.forward(&positives).unwrap().detach();
                        let neg = agent.encoder.forward(&negatives).unwrap().detach();
                        let mixup = Mixup::draw(10, 2 * rows, &mut rng);
                        let round = ClassifierBatch { positives: &pos, negatives: &neg };
                        ensemble.train_step(&round, &mixup).unwrap().0.to_scalar().unwrap();
                    }
                })
            });
        }
        Err(e) => println!("classifier round skipped: {e}"),
    }
    group.finish();
}

fn loop_frames(c: &mut Criterion) {
    let gpu = Gpu::from_env().expect("a GPU or the software adapter");
    let envs = ActionRepeat {
        inner: TaskEnvs::new(EnvConfig::new(TaskKind::Led), 8, SIZE as u32, gpu.device(), gpu.queue()).unwrap(),
        repeat: 2,
    };
    let settings = LoopSettings {
        batch_size: BATCH,
        seed_frames: u64::MAX,
        update_every_steps: LoopSettings::DRQ_V2_UPDATE_EVERY_STEPS,
        action_repeat: 2,
        frame_stack: 3,
        seed: 1,
    };
    let action_dim = envs.action_dim();
    let replay =
        ReplayBuffer::in_memory(Trainer::<TaskEnvs>::replay_config(&settings, [3, SIZE, SIZE], action_dim, 20_000), 8);
    let agent = AgentConfig::drq_v2(networks(action_dim), 1);
    let mut trainer = Trainer::new(&gpu, settings, agent, None, replay, envs).unwrap();
    let mut group = group(c, "loop");
    group.throughput(Throughput::Elements(16));
    group.bench_function("seed-phase agent step, 8 LED envs, action repeat 2 (frames)", |b| {
        b.iter(|| trainer.step().unwrap())
    });
    group.finish();
}

criterion_group!(benches, agent_update, loop_frames);
criterion_main!(benches);
