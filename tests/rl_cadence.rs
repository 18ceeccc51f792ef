//! Learning's cadence does not depend on the number of envs: on Wipe (500-step episodes, so no
//! episode of these short runs ends unless an arm fault ends it) the first update comes once
//! `seed_frames` frames are collected, drawn from the open episodes, and the updates then keep
//! DrQ-v2's pace of one per `update_every_steps` agent steps, with no burst. The count after a run
//! is (frames - seed frames) / (action repeat x update every), within one per env (a step of the
//! loop advances every env at once).

use lfvoid::rl::agent::AgentConfig;
use lfvoid::rl::env::{ActionRepeat, PixelEnvs, TaskEnvs};
use lfvoid::rl::networks::NetworkConfig;
use lfvoid::rl::replay::ReplayBuffer;
use lfvoid::rl::trainer::{LoopSettings, Trainer};
use lfvoid::Gpu;
use lfvoid_envs::{EnvConfig, TaskKind};

const SIZE: u32 = 24;
const SEED_FRAMES: u64 = 128;
const FRAMES: u64 = 384;

/// (updates done, updates expected) after a Wipe run of `FRAMES` frames with `num_envs` envs.
fn updates_after_a_run(gpu: &Gpu, num_envs: usize) -> (u64, u64) {
    let settings = LoopSettings {
        batch_size: 8,
        seed_frames: SEED_FRAMES,
        update_every_steps: 2,
        action_repeat: 2,
        frame_stack: 3,
        seed: 4,
    };
    let envs = ActionRepeat {
        inner: TaskEnvs::new(EnvConfig::new(TaskKind::Wipe), num_envs, SIZE, gpu.device(), gpu.queue()).unwrap(),
        repeat: settings.action_repeat,
    };
    let action_dim = envs.action_dim();
    let size = SIZE as usize;
    let networks = NetworkConfig { obs: [9, size, size], action_dim, conv_channels: 4, feature_dim: 8, hidden_dim: 16 };
    let agent = AgentConfig { shift_pad: 1, ..AgentConfig::drq_v2(networks, 4) };
    let replay_config = Trainer::<TaskEnvs>::replay_config(&settings, [3, size, size], action_dim, 4_000);
    let replay = ReplayBuffer::in_memory(replay_config, num_envs);
    let mut trainer = Trainer::new(gpu, settings, agent, None, replay, envs).unwrap();
    let mut first_update_at = None;
    while trainer.counters.frames < FRAMES {
        trainer.step().unwrap();
        if trainer.counters.updates > 0 && first_update_at.is_none() {
            first_update_at = Some(trainer.counters.frames);
        }
        // At most the updates of one loop step at a time: no burst of owed ones.
        let due = (num_envs as u64).div_ceil(settings.update_every_steps);
        let expected_now = trainer.counters.frames.saturating_sub(SEED_FRAMES) / (2 * settings.update_every_steps);
        assert!(trainer.counters.updates <= expected_now + due, "{num_envs} envs: updates ahead of the pace");
    }
    let first = first_update_at.expect("some update");
    assert!(
        first <= SEED_FRAMES + (num_envs * settings.action_repeat) as u64 * settings.update_every_steps,
        "{num_envs} envs: the first update came at {first} frames, not once the seed frames were collected"
    );
    let expected = (FRAMES - SEED_FRAMES) / (settings.action_repeat as u64 * settings.update_every_steps);
    (trainer.counters.updates, expected)
}

#[test]
fn updates_keep_drqv2s_pace_for_1_4_and_16_envs() {
    let gpu = Gpu::from_env().expect("a GPU or the software adapter");
    for num_envs in [1, 4, 16] {
        let (done, expected) = updates_after_a_run(&gpu, num_envs);
        println!("{num_envs} envs: {done} updates, {expected} expected");
        assert!(done.abs_diff(expected) <= num_envs as u64, "{num_envs} envs: {done} updates, {expected} expected");
    }
}
