//! Bad actions: NaN or infinity is an error that leaves every env as it was; finite values outside
//! [-1, 1] are clipped.

use lfvoid_envs::{Env, EnvConfig, EnvError, TaskKind, VecEnv};

fn states(envs: &VecEnv) -> Vec<String> {
    envs.envs().iter().map(|e| serde_json::to_string(&e.state()).unwrap()).collect()
}

#[test]
fn non_finite_actions_are_rejected_without_touching_any_env() {
    let config = EnvConfig::new(TaskKind::Push);
    let mut envs = VecEnv::new(config, 3, None).unwrap();
    envs.reset(&[1, 2, 3]).unwrap();
    envs.step(&[[0.5, 0.0, -1.0]; 3]).unwrap();
    let before = states(&envs);
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        let err = envs.step(&[[0.5, 0.0, -1.0], [0.0, bad, 0.0], [0.1, 0.1, 0.1]]).unwrap_err();
        assert!(matches!(err, EnvError::NonFiniteAction { env: 1, .. }), "{err}");
        assert_eq!(states(&envs), before, "a rejected step changed the state");
    }
    // And the run goes on exactly as one that never saw the bad calls.
    let mut clean = VecEnv::new(config, 3, None).unwrap();
    clean.reset(&[1, 2, 3]).unwrap();
    clean.step(&[[0.5, 0.0, -1.0]; 3]).unwrap();
    let next = [[0.2, -0.4, 0.0]; 3];
    assert_eq!(envs.step(&next).unwrap().reward, clean.step(&next).unwrap().reward);
    assert_eq!(states(&envs), states(&clean));
}

#[test]
fn out_of_range_actions_are_clipped() {
    let config = EnvConfig::new(TaskKind::Wipe);
    let (mut wild, mut clipped) = (Env::new(config, 4), Env::new(config, 4));
    for _ in 0..5 {
        let a = wild.step([5.0, -7.0, -1e9], 0).unwrap();
        let b = clipped.step([1.0, -1.0, -1.0], 0).unwrap();
        assert_eq!(a, b);
    }
    assert_eq!(serde_json::to_string(&wild.state()).unwrap(), serde_json::to_string(&clipped.state()).unwrap());
}

#[test]
fn batch_calls_with_the_wrong_length_are_errors() {
    let mut envs = VecEnv::new(EnvConfig::new(TaskKind::Led), 2, None).unwrap();
    assert!(matches!(envs.step(&[[0.0; 3]; 2]), Err(EnvError::NotReset)));
    assert!(matches!(envs.reset(&[1]), Err(EnvError::BatchSize { what: "seeds", expected: 2, got: 1 })));
    envs.reset(&[1, 2]).unwrap();
    assert!(matches!(envs.step(&[[0.0; 3]; 3]), Err(EnvError::BatchSize { what: "actions", expected: 2, got: 3 })));
    assert!(matches!(VecEnv::new(EnvConfig::new(TaskKind::Led), 0, None), Err(EnvError::NoEnvs)));
}
