//! The vectorised env's episode bookkeeping: automatic reset with the final observation kept,
//! and the seed sequence that makes a reset batch replay identically.

use lfvoid_envs::gpu::headless_device;
use lfvoid_envs::policy::scripted_action;
use lfvoid_envs::render::Renderer;
use lfvoid_envs::{next_episode_seed, Env, EnvConfig, TaskKind, VecEnv};

#[test]
fn ended_episodes_reset_at_once_and_keep_their_final_observation() {
    let (device, queue) = headless_device().unwrap();
    let config = EnvConfig { horizon: 60, ..EnvConfig::new(TaskKind::Led) };
    let renderer = Renderer::new(&device, &queue, 24).unwrap();
    let mut envs = VecEnv::new(config, 2, Some(renderer)).unwrap();
    let obs = envs.reset(&[8, 9]).unwrap();
    assert_eq!(obs.shape, [2, 3, 24, 24]);
    // Env 0 presses the button (terminates); env 1 idles until the 60-step horizon (truncates).
    let mut ended = [None, None];
    for step in 1..=60 {
        let actions = [scripted_action(&envs.envs()[0]), vec![0.0; config.action_dim()]];
        let out = envs.step(&actions).unwrap();
        for (i, first_end) in ended.iter_mut().enumerate() {
            assert_eq!(out.final_observations[i].is_some(), out.terminated[i] || out.truncated[i]);
            if out.terminated[i] || out.truncated[i] {
                first_end.get_or_insert((step, out.terminated[i], out.info[i].success));
                assert_eq!(envs.envs()[i].state().episode_steps, 0, "env {i} was not reset");
                assert_eq!(out.final_observations[i].as_ref().unwrap().len(), 3 * 24 * 24);
            }
        }
    }
    let (step0, terminated0, success0) = ended[0].expect("env 0 never ended");
    assert!(step0 < 60 && terminated0 && success0, "env 0: {:?}", ended[0]);
    assert_eq!(ended[1], Some((60, false, false)));
    // Env 1 restarted from the next seed of its sequence.
    assert_eq!(envs.envs()[1].state().seed, next_episode_seed(9));
    let fresh = Env::new(config, next_episode_seed(9));
    assert_eq!(serde_json::to_value(envs.envs()[1].state()).unwrap(), serde_json::to_value(fresh.state()).unwrap());
}
