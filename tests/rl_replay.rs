//! The replay buffer against hand-computed episodes: frame stacks that never reach into an earlier
//! episode, n-step returns that stop at an episode's end (an early termination and a truncation
//! at the horizon, interleaved from two envs with auto-resets), the recent window the
//! discriminator's negatives come from, eviction of whole episodes, and a resume from a saved state
//! that finds the saved frames even after the ring has wrapped over them.

use std::collections::{BTreeMap, BTreeSet};

use lfvoid::philox::PhiloxStream;
use lfvoid::rl::replay::{EpisodeEnd, ReplayBuffer, ReplayConfig, ReplaySampling, ReplayState};

/// One-byte frames, so a frame's value names its slot; stack 3, 3-step returns, discount 0.5.
fn config(capacity: usize) -> ReplayConfig {
    ReplayConfig {
        capacity,
        frame: [1, 1, 1],
        frame_stack: 3,
        action_dim: 1,
        n_step: 3,
        discount: 0.5,
        sampling: ReplaySampling::Episodes,
    }
}

/// Plays an episode into `env`: frames `first..=first + rewards.len()`, action k = frame k.
fn play(buffer: &mut ReplayBuffer, env: usize, first: u8, rewards: &[f32], end: EpisodeEnd) {
    buffer.begin(env, &[first]).unwrap();
    for (k, &r) in rewards.iter().enumerate() {
        let last = k + 1 == rewards.len();
        buffer.push(env, &[(first + k as u8) as f32], r, &[first + k as u8 + 1], last.then_some(end)).unwrap();
    }
}

#[test]
fn stacks_and_n_step_returns_match_hand_computed_episodes() {
    let mut buffer = ReplayBuffer::in_memory(config(64), 2);
    // Env 0: a 3-step episode ended early by success, then (auto-reset) a 5-step one cut at the
    // horizon; env 1 interleaves a 2-step terminated episode between them.
    buffer.begin(0, &[10]).unwrap();
    buffer.push(0, &[10.0], 1.0, &[11], None).unwrap();
    play(&mut buffer, 1, 40, &[7.0, 8.0], EpisodeEnd::Terminated);
    buffer.push(0, &[11.0], 2.0, &[12], None).unwrap();
    buffer.push(0, &[12.0], 3.0, &[13], Some(EpisodeEnd::Terminated)).unwrap();
    play(&mut buffer, 0, 20, &[1.0, 2.0, 3.0, 4.0, 5.0], EpisodeEnd::Truncated);
    assert_eq!(buffer.len(), 3 + 2 + 5);

    // obs stack -> (action, n-step return, bootstrap discount, next stack, step weights, step obs).
    type Want = (f32, f32, f32, [u8; 3], [f32; 3], [[u8; 3]; 3]);
    let want: BTreeMap<[u8; 3], Want> = [
        (
            [10, 10, 10],
            (
                10.0,
                1.0 + 0.5 * 2.0 + 0.25 * 3.0,
                0.0,
                [11, 12, 13],
                [1.0, 0.5, 0.25],
                [[10, 10, 11], [10, 11, 12], [11, 12, 13]],
            ),
        ),
        (
            [10, 10, 11],
            (11.0, 2.0 + 0.5 * 3.0, 0.0, [11, 12, 13], [1.0, 0.5, 0.0], [[10, 11, 12], [11, 12, 13], [11, 12, 13]]),
        ),
        ([10, 11, 12], (12.0, 3.0, 0.0, [11, 12, 13], [1.0, 0.0, 0.0], [[11, 12, 13], [11, 12, 13], [11, 12, 13]])),
        (
            [40, 40, 40],
            (40.0, 7.0 + 0.5 * 8.0, 0.0, [40, 41, 42], [1.0, 0.5, 0.0], [[40, 40, 41], [40, 41, 42], [40, 41, 42]]),
        ),
        ([40, 40, 41], (41.0, 8.0, 0.0, [40, 41, 42], [1.0, 0.0, 0.0], [[40, 41, 42], [40, 41, 42], [40, 41, 42]])),
        (
            [20, 20, 20],
            (20.0, 1.0 + 1.0 + 0.75, 0.125, [21, 22, 23], [1.0, 0.5, 0.25], [[20, 20, 21], [20, 21, 22], [21, 22, 23]]),
        ),
        (
            [20, 20, 21],
            (21.0, 2.0 + 1.5 + 1.0, 0.125, [22, 23, 24], [1.0, 0.5, 0.25], [[20, 21, 22], [21, 22, 23], [22, 23, 24]]),
        ),
        (
            [20, 21, 22],
            (22.0, 3.0 + 2.0 + 1.25, 0.125, [23, 24, 25], [1.0, 0.5, 0.25], [[21, 22, 23], [22, 23, 24], [23, 24, 25]]),
        ),
        // Truncated, not terminated: the episode's last state is bootstrapped from.
        (
            [21, 22, 23],
            (23.0, 4.0 + 2.5, 0.25, [23, 24, 25], [1.0, 0.5, 0.0], [[22, 23, 24], [23, 24, 25], [23, 24, 25]]),
        ),
        ([22, 23, 24], (24.0, 5.0, 0.5, [23, 24, 25], [1.0, 0.0, 0.0], [[23, 24, 25], [23, 24, 25], [23, 24, 25]])),
    ]
    .into_iter()
    .collect();

    let mut rng = PhiloxStream::new(5, 0);
    let batch = buffer.sample(400, true, &mut rng).unwrap();
    let step_obs = batch.step_obs.as_ref().unwrap();
    let mut seen = BTreeMap::<[u8; 3], usize>::new();
    for b in 0..batch.size {
        let obs: [u8; 3] = batch.obs[3 * b..3 * b + 3].try_into().unwrap();
        let (action, ret, discount, next, weights, steps) =
            want.get(&obs).unwrap_or_else(|| panic!("sampled a stack that no transition has: {obs:?}"));
        assert_eq!(batch.action[b], *action, "{obs:?} action");
        assert!((batch.reward[b] - ret).abs() < 1e-6, "{obs:?} return {} != {ret}", batch.reward[b]);
        assert_eq!(batch.discount[b], *discount, "{obs:?} discount");
        assert_eq!(&batch.next_obs[3 * b..3 * b + 3], next, "{obs:?} next stack");
        assert_eq!(&batch.step_weights[3 * b..3 * b + 3], weights, "{obs:?} step weights");
        for (k, step) in steps.iter().enumerate() {
            assert_eq!(&step_obs[9 * b + 3 * k..9 * b + 3 * k + 3], step, "{obs:?} observation after step {k}");
        }
        *seen.entry(obs).or_default() += 1;
    }
    // Uniform over the 10 transitions: each is drawn 40 times on average; 15 is over 4 standard
    // deviations (sqrt(400 * 0.1 * 0.9) = 6) below that.
    assert_eq!(seen.len(), want.len(), "every transition is drawn: {seen:?}");
    assert!(seen.values().all(|&c| c >= 15), "{seen:?}");
    assert!(buffer.sample(4, false, &mut rng).unwrap().step_obs.is_none());
}

#[test]
fn recent_window_holds_the_newest_episodes_only() {
    let mut buffer = ReplayBuffer::in_memory(config(1000), 1);
    for e in 0..20u8 {
        play(&mut buffer, 0, 10 * e, &[0.0; 9], EpisodeEnd::Truncated);
    }
    let mut rng = PhiloxStream::new(1, 2);
    let newest = |stacks: &[u8]| -> BTreeSet<u8> { stacks.chunks(3).map(|s| s[2] / 10).collect() };
    // 200 frames: 5% is 10, the newest episode alone; 12% is 24, the newest three.
    assert_eq!(newest(&buffer.sample_recent(300, 0.05, &mut rng).unwrap()), BTreeSet::from([19]));
    assert_eq!(newest(&buffer.sample_recent(300, 0.12, &mut rng).unwrap()), BTreeSet::from([17, 18, 19]));
    // Every frame of the window, the last (no action taken from it) included.
    let frames: BTreeSet<u8> = buffer.sample_recent(300, 0.05, &mut rng).unwrap().chunks(3).map(|s| s[2]).collect();
    assert_eq!(frames, (190..200).collect());
}

#[test]
fn full_buffer_evicts_whole_oldest_episodes() {
    let mut buffer = ReplayBuffer::in_memory(config(25), 1);
    play(&mut buffer, 0, 0, &[0.0; 9], EpisodeEnd::Truncated);
    play(&mut buffer, 0, 100, &[0.0; 9], EpisodeEnd::Truncated);
    // The third episode does not fit after the second: it goes to slot 0, evicting the first.
    play(&mut buffer, 0, 200, &[0.0; 9], EpisodeEnd::Truncated);
    assert_eq!(buffer.len(), 18);
    let mut rng = PhiloxStream::new(3, 0);
    let batch = buffer.sample(200, false, &mut rng).unwrap();
    let episodes: BTreeSet<u8> = batch.obs.chunks(3).flat_map(|s| s.iter().map(|f| f / 100)).collect();
    assert_eq!(episodes, BTreeSet::from([1, 2]), "no frame of the evicted episode, no mixed stacks");
    assert!(buffer.push(0, &[0.0], 0.0, &[1], None).is_err(), "push without begin is an error");
    assert!(ReplayBuffer::in_memory(config(5), 1).sample(1, false, &mut rng).is_err(), "empty buffer");
    let mut small = ReplayBuffer::in_memory(config(5), 1);
    small.begin(0, &[0]).unwrap();
    for _ in 0..4 {
        small.push(0, &[0.0], 0.0, &[0], None).unwrap();
    }
    assert!(small.push(0, &[0.0], 0.0, &[0], Some(EpisodeEnd::Truncated)).is_err(), "episode longer than capacity");
}

#[test]
fn mapped_buffer_resumes_from_its_state() {
    let dir = tempfile::tempdir().unwrap();
    let (path, state_file) = (dir.path().join("replay.frames"), dir.path().join("replay.bin"));
    let mut buffer = ReplayBuffer::mapped(config(64), 1, &path).unwrap();
    play(&mut buffer, 0, 10, &[1.0, 2.0, 3.0], EpisodeEnd::Terminated);
    play(&mut buffer, 0, 20, &[1.0, 2.0, 3.0, 4.0, 5.0], EpisodeEnd::Truncated);
    buffer.state().unwrap().write(&state_file).unwrap();
    let mut rng = PhiloxStream::new(9, 0);
    let before = buffer.sample(50, true, &mut rng.clone()).unwrap();
    drop(buffer);
    let mut reopened = ReplayBuffer::mapped(config(64), 1, &path).unwrap();
    reopened.restore(ReplayState::read(&state_file).unwrap(), &dir.path().join("replay.undo")).unwrap();
    assert_eq!(reopened.sample(50, true, &mut rng).unwrap(), before);

    std::fs::write(&state_file, b"LFVREPLAY1 and then nothing useful").unwrap();
    let damaged = ReplayState::read(&state_file).map(|_| ()).unwrap_err().to_string();
    assert!(damaged.contains("damaged") && damaged.contains("replay.bin"), "{damaged}");
}

#[test]
fn resume_after_the_ring_wraps_reads_the_checkpoints_frames() {
    let dir = tempfile::tempdir().unwrap();
    let file = |name: &str| dir.path().join(name);
    let mut live = ReplayBuffer::mapped(config(12), 1, &file("replay.frames")).unwrap();
    // Episodes of 4 frames: the fourth wraps onto the first's slots.
    for first in [10, 20, 30, 40] {
        play(&mut live, 0, first, &[1.0, 2.0, 3.0], EpisodeEnd::Terminated);
    }
    live.state().unwrap().write(&file("replay.bin")).unwrap();
    live.protect(&file("replay.undo")).unwrap();
    let rng = PhiloxStream::new(5, 0);
    let at_checkpoint = live.sample(64, true, &mut rng.clone()).unwrap();
    // The run goes on past the checkpoint and overwrites every slot it holds, some twice.
    for first in [50, 60, 70, 80, 90] {
        play(&mut live, 0, first, &[1.0, 2.0, 3.0], EpisodeEnd::Terminated);
    }
    drop(live);

    // Without the undo log the checkpoint's episodes would read the later frames.
    let mut unguarded = ReplayBuffer::mapped(config(12), 1, &file("replay.frames")).unwrap();
    unguarded.restore(ReplayState::read(&file("replay.bin")).unwrap(), &file("elsewhere.undo")).unwrap();
    assert_ne!(unguarded.sample(64, true, &mut rng.clone()).unwrap(), at_checkpoint);
    drop(unguarded);

    let mut resumed = ReplayBuffer::mapped(config(12), 1, &file("replay.frames")).unwrap();
    resumed.restore(ReplayState::read(&file("replay.bin")).unwrap(), &file("replay.undo")).unwrap();
    assert_eq!(resumed.sample(64, true, &mut rng.clone()).unwrap(), at_checkpoint);
    // A second crash before the next checkpoint resumes the same way.
    play(&mut resumed, 0, 100, &[1.0, 2.0, 3.0], EpisodeEnd::Terminated);
    drop(resumed);
    let mut again = ReplayBuffer::mapped(config(12), 1, &file("replay.frames")).unwrap();
    again.restore(ReplayState::read(&file("replay.bin")).unwrap(), &file("replay.undo")).unwrap();
    assert_eq!(again.sample(64, true, &mut rng.clone()).unwrap(), at_checkpoint);
}

#[test]
fn episode_sampling_weighs_episodes_equally_and_transition_sampling_weighs_steps() {
    // A 1-step episode (frames 10, 11) and a 9-step one (frames 20..=29).
    let fraction_short = |sampling: ReplaySampling| {
        let mut buffer = ReplayBuffer::in_memory(ReplayConfig { sampling, ..config(64) }, 1);
        play(&mut buffer, 0, 10, &[1.0], EpisodeEnd::Truncated);
        play(&mut buffer, 0, 20, &[1.0; 9], EpisodeEnd::Truncated);
        let batch = buffer.sample(4000, false, &mut PhiloxStream::new(4, 0)).unwrap();
        let steps_of_long: BTreeSet<u32> = batch.action.iter().filter(|&&a| a >= 20.0).map(|&a| a as u32).collect();
        assert_eq!(steps_of_long, (20..29).collect(), "{sampling:?}: every step of the long episode is drawn");
        batch.action.iter().filter(|&&a| a == 10.0).count() as f64 / 4000.0
    };
    // Binomial standard errors over 4000 draws are 0.008 (p = 0.5) and 0.005 (p = 0.1): the
    // tolerance is four of them; the two laws are 0.4 apart.
    let episodes = fraction_short(ReplaySampling::Episodes);
    assert!((episodes - 0.5).abs() < 0.032, "episodes: the short episode drawn {episodes}");
    let transitions = fraction_short(ReplaySampling::Transitions);
    assert!((transitions - 0.1).abs() < 0.02, "transitions: the short episode drawn {transitions}");
}

#[test]
fn open_episodes_are_drawn_once_their_n_steps_are_stored() {
    for sampling in [ReplaySampling::Episodes, ReplaySampling::Transitions] {
        let mut buffer = ReplayBuffer::in_memory(ReplayConfig { sampling, ..config(64) }, 2);
        // Env 1 finished a 2-step episode; env 0 plays one with 5 steps so far (frames 10..=15).
        play(&mut buffer, 1, 40, &[7.0, 8.0], EpisodeEnd::Terminated);
        buffer.begin(0, &[10]).unwrap();
        for k in 0..5u8 {
            assert_eq!(buffer.len(), 2 + (k as usize).saturating_sub(2), "{sampling:?}: after {k} steps");
            buffer.push(0, &[(10 + k) as f32], (k + 1) as f32, &[11 + k], None).unwrap();
        }
        // Offsets 0..=2 have all 3 steps stored; 3 and 4 would need rewards not played yet.
        assert_eq!(buffer.len(), 2 + 3);
        type Want = (f32, f32, [u8; 3], [[u8; 3]; 3]);
        let want: BTreeMap<[u8; 3], Want> = [
            (
                [10, 10, 10],
                (1.0 + 0.5 * 2.0 + 0.25 * 3.0, 0.125, [11, 12, 13], [[10, 10, 11], [10, 11, 12], [11, 12, 13]]),
            ),
            (
                [10, 10, 11],
                (2.0 + 0.5 * 3.0 + 0.25 * 4.0, 0.125, [12, 13, 14], [[10, 11, 12], [11, 12, 13], [12, 13, 14]]),
            ),
            (
                [10, 11, 12],
                (3.0 + 0.5 * 4.0 + 0.25 * 5.0, 0.125, [13, 14, 15], [[11, 12, 13], [12, 13, 14], [13, 14, 15]]),
            ),
        ]
        .into_iter()
        .collect();
        let batch = buffer.sample(600, true, &mut PhiloxStream::new(8, 0)).unwrap();
        let step_obs = batch.step_obs.as_ref().unwrap();
        let mut open_draws = BTreeMap::<[u8; 3], usize>::new();
        for b in 0..batch.size {
            let obs: [u8; 3] = batch.obs[3 * b..3 * b + 3].try_into().unwrap();
            if obs[2] >= 40 {
                continue;
            }
            let (ret, discount, next, steps) = want
                .get(&obs)
                .unwrap_or_else(|| panic!("{sampling:?}: drew an open transition without its n steps: {obs:?}"));
            assert_eq!(batch.action[b], obs[2] as f32, "{obs:?} action");
            assert!((batch.reward[b] - ret).abs() < 1e-6, "{obs:?} return {} != {ret}", batch.reward[b]);
            assert_eq!(batch.discount[b], *discount, "{obs:?}: an open episode is bootstrapped from");
            assert_eq!(&batch.next_obs[3 * b..3 * b + 3], next, "{obs:?} next stack");
            assert_eq!(&batch.step_weights[3 * b..3 * b + 3], [1.0, 0.5, 0.25], "{obs:?} step weights");
            for (k, step) in steps.iter().enumerate() {
                assert_eq!(&step_obs[9 * b + 3 * k..9 * b + 3 * k + 3], step, "{obs:?} observation after step {k}");
            }
            *open_draws.entry(obs).or_default() += 1;
        }
        // Episodes: the open episode is one of two (p = 0.5); transitions: 3 of 5 (p = 0.6). The
        // standard error over 600 draws is 0.02; the tolerance is four of them.
        let share = open_draws.values().sum::<usize>() as f64 / 600.0;
        let p = if sampling == ReplaySampling::Episodes { 0.5 } else { 0.6 };
        assert!((share - p).abs() < 0.08, "{sampling:?}: the open episode drawn {share}");
        assert_eq!(open_draws.len(), 3, "{sampling:?}: every complete open transition is drawn: {open_draws:?}");

        // The open episode's frames are the newest: the recent window holds them.
        let recent: BTreeSet<u8> =
            buffer.sample_recent(200, 0.01, &mut PhiloxStream::new(2, 0)).unwrap().chunks(3).map(|s| s[2]).collect();
        assert_eq!(recent, (10..16).collect(), "{sampling:?}: the recent window is the open episode");
    }
}
