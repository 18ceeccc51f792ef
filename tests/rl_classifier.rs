//! The discriminator's inputs and streams on the point task (tests/rl_point), frame stack 3:
//! with "goals" that are frames of the buffer itself, a classifier can only tell them apart from
//! buffer observations by motion; `last-frame` input gives it none, `stack` does. And the logged
//! accuracy draws nothing from the training streams.

mod rl_point;

use lfvoid::philox::PhiloxStream;
use lfvoid::rl::agent::AgentConfig;
use lfvoid::rl::discriminator::EnsembleConfig;
use lfvoid::rl::networks::NetworkConfig;
use lfvoid::rl::replay::ReplayBuffer;
use lfvoid::rl::reward::{ClassifierInput, RewardLabels};
use lfvoid::rl::trainer::{ClassifierSettings, DiscriminatorSetup, FailureEnds, LoopSettings, Trainer};
use lfvoid::Gpu;
use rl_point::{goal_images, PointEnvs, SIZE};

const NUM_ENVS: usize = 4;
const STACK: usize = 3;
const FRAME_LEN: usize = 3 * SIZE * SIZE;

/// A trainer whose classifier rounds come every `every_steps` agent steps.
fn trainer(
    gpu: &Gpu,
    input: ClassifierInput,
    seed_frames: u64,
    labels: RewardLabels,
    every_steps: u64,
) -> Trainer<PointEnvs> {
    let settings = LoopSettings {
        batch_size: 16,
        seed_frames,
        update_every_steps: 2,
        action_repeat: 1,
        frame_stack: STACK,
        seed: 3,
    };
    let networks = NetworkConfig {
        obs: [3 * STACK, SIZE, SIZE],
        action_dim: 1,
        conv_channels: 8,
        feature_dim: 16,
        hidden_dim: 64,
    };
    let agent = AgentConfig { lr: 1e-3, shift_pad: 1, ..AgentConfig::drq_v2(networks, 3) };
    let replay =
        ReplayBuffer::in_memory(Trainer::<PointEnvs>::replay_config(&settings, [3, SIZE, SIZE], 1, 4_000), NUM_ENVS);
    let ensemble = EnsembleConfig { heads: 2, in_dim: 0, hidden_dim: 64, lr: 1e-3, seed: 3 };
    let classifier = ClassifierSettings {
        every_steps,
        steps: 10,
        batch: 32,
        negative_fraction: 1.0,
        trains_encoder: true,
        labels,
        input,
        ..Default::default()
    };
    let disc = Some(DiscriminatorSetup {
        ensemble,
        positives: goal_images(8, 1),
        held_out: goal_images(8, 2),
        settings: classifier,
    });
    Trainer::new(gpu, settings, agent, disc, replay, PointEnvs::new(NUM_ENVS)).unwrap()
}

/// The mean of the held-out accuracies on goals and on buffer observations after training on
/// goals that are the newest frames of buffer stacks.
fn accuracy_on_buffer_goals(gpu: &Gpu, input: ClassifierInput) -> f32 {
    // Rewards labelled at sample time: nothing scores the seed phase's steps.
    let mut t = trainer(gpu, input, 1_000_000, RewardLabels::Sample, 1_000);
    while t.counters.frames < 300 {
        t.step().unwrap();
    }
    let mut rng = PhiloxStream::new(9, 9);
    let stacks = t.replay.sample_recent(160, 1.0, &mut rng).unwrap();
    let newest: Vec<u8> =
        stacks.chunks(STACK * FRAME_LEN).flat_map(|s| s[(STACK - 1) * FRAME_LEN..].to_vec()).collect();
    let d = t.discriminator.as_mut().unwrap();
    d.positives = newest[..120 * FRAME_LEN].to_vec();
    d.held_out = newest[120 * FRAME_LEN..].to_vec();
    for _ in 0..12 {
        t.classifier_round().unwrap();
    }
    let (goals, recent) = t.classifier_accuracy().unwrap().unwrap();
    println!("{input:?}: held-out accuracy on goals {goals:.2}, on buffer observations {recent:.2}");
    (goals + recent) / 2.0
}

#[test]
fn last_frame_input_leaves_no_motion_shortcut_that_stack_input_offers() {
    let gpu = Gpu::from_env().expect("a GPU or the software adapter");
    let last_frame = accuracy_on_buffer_goals(&gpu, ClassifierInput::LastFrame);
    let stack = accuracy_on_buffer_goals(&gpu, ClassifierInput::Stack);
    // Goals and negatives are then one distribution: chance is 0.5, and 40 held-out goals give
    // a standard error near 0.08 on its half of the mean (0.44 seen).
    assert!(last_frame <= 0.6, "last-frame accuracy {last_frame}");
    // Still stacks against moving ones; but the stacks right after a reset and those of a point
    // pinned at the image's edge are still too, so buffer observations stay near 0.6 (0.76 seen).
    assert!(stack >= 0.7, "stack accuracy {stack}");
}

/// Every parameter's bits, by name.
fn bits(store: &lfvoid::nn::ParamStore) -> Vec<(String, Vec<u32>)> {
    store.iter().map(|(n, t)| (n.to_owned(), t.to_vec_f32().unwrap().iter().map(|v| v.to_bits()).collect())).collect()
}

#[test]
fn logging_the_accuracy_changes_no_weight() {
    let gpu = Gpu::from_env().expect("a GPU or the software adapter");
    let run = |log: bool| {
        let mut t = trainer(&gpu, ClassifierInput::LastFrame, 80, RewardLabels::Collect, 8);
        while t.counters.frames < 100 {
            t.step().unwrap();
            if log {
                t.classifier_accuracy().unwrap();
            }
        }
        assert!(t.counters.updates > 0 && t.counters.classifier_rounds > 1);
        let d = t.discriminator.as_ref().unwrap();
        [&t.agent.stores.encoder, &t.agent.stores.actor, &t.agent.stores.critic, &d.ensemble.store].map(bits)
    };
    assert_eq!(run(true), run(false));
}

/// Transitions whose n-step return ends at a terminal state (discount 0), among 512 drawn after
/// `steps` seed-phase steps of the failure-region point task.
fn terminal_draws(gpu: &Gpu, failure_ends: Option<FailureEnds>, steps: usize) -> usize {
    let settings = LoopSettings {
        batch_size: 16,
        seed_frames: 1 << 20,
        update_every_steps: 2,
        action_repeat: 1,
        frame_stack: 1,
        seed: 5,
    };
    let networks =
        NetworkConfig { obs: [3, SIZE, SIZE], action_dim: 1, conv_channels: 8, feature_dim: 16, hidden_dim: 32 };
    let agent = AgentConfig::drq_v2(networks, 5);
    let replay =
        ReplayBuffer::in_memory(Trainer::<PointEnvs>::replay_config(&settings, [3, SIZE, SIZE], 1, 4_000), NUM_ENVS);
    let disc = failure_ends.map(|failure_ends| {
        let ensemble = EnsembleConfig { heads: 2, in_dim: 0, hidden_dim: 32, lr: 1e-3, seed: 5 };
        let settings = ClassifierSettings { failure_ends, ..Default::default() };
        DiscriminatorSetup { ensemble, positives: goal_images(8, 1), held_out: goal_images(8, 2), settings }
    });
    let envs = PointEnvs::new(NUM_ENVS).with_failure_region(0.3);
    let mut trainer = Trainer::new(gpu, settings, agent, disc, replay, envs).unwrap();
    for _ in 0..steps {
        trainer.step().unwrap();
    }
    let batch = trainer.replay.sample(512, false, &mut PhiloxStream::new(9, 9)).unwrap();
    batch.discount.iter().filter(|&&d| d == 0.0).count()
}

#[test]
fn failures_are_bootstrapped_under_a_learned_reward_unless_terminal() {
    let gpu = Gpu::from_env().unwrap();
    // Random actions over 60 steps of 4 envs end many episodes in the failure region (none can
    // succeed there) and the rest at the 10-step horizon.
    let (learned, terminal, true_reward) = (
        terminal_draws(&gpu, Some(FailureEnds::Truncation), 60),
        terminal_draws(&gpu, Some(FailureEnds::Terminal), 60),
        terminal_draws(&gpu, None, 60),
    );
    println!("terminal draws of 512: learned {learned}, --failure-ends terminal {terminal}, true reward {true_reward}");
    assert_eq!(learned, 0, "under a learned reward a failure is a truncation the critic bootstraps through");
    assert!(terminal > 0, "--failure-ends terminal keeps the env's terminal failures");
    assert_eq!(true_reward, terminal, "the true reward keeps the env's semantics");
}
