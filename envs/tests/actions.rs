//! Bad actions: NaN or infinity, or the wrong number of components for the env's action form, is
//! an error that leaves every env as it was; finite values outside [-1, 1] are clipped.

use lfvoid_envs::{ActionMode, Env, EnvConfig, EnvError, TaskKind, VecEnv};

fn states(envs: &VecEnv) -> Vec<String> {
    envs.envs().iter().map(|e| serde_json::to_string(&e.state()).unwrap()).collect()
}

#[test]
fn non_finite_actions_are_rejected_without_touching_any_env() {
    let config = EnvConfig::new(TaskKind::Push);
    let mut envs = VecEnv::new(config, 3, None).unwrap();
    envs.reset(&[1, 2, 3]).unwrap();
    let first = [0.5, 0.0, -1.0, 0.2, 0.0, 0.0];
    envs.step(&[first; 3]).unwrap();
    let before = states(&envs);
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        let err = envs.step(&[first, [0.0, 0.0, 0.0, 0.0, bad, 0.0], [0.1; 6]]).unwrap_err();
        assert!(matches!(err, EnvError::NonFiniteAction { env: 1, .. }), "{err}");
        assert_eq!(states(&envs), before, "a rejected step changed the state");
    }
    // And the run goes on exactly as one that never saw the bad calls.
    let mut clean = VecEnv::new(config, 3, None).unwrap();
    clean.reset(&[1, 2, 3]).unwrap();
    clean.step(&[first; 3]).unwrap();
    let next = [[0.2, -0.4, 0.0, 0.0, 0.0, -0.3]; 3];
    assert_eq!(envs.step(&next).unwrap().reward, clean.step(&next).unwrap().reward);
    assert_eq!(states(&envs), states(&clean));
}

#[test]
fn out_of_range_actions_are_clipped() {
    let config = EnvConfig::new(TaskKind::Wipe);
    let (mut wild, mut clipped) = (Env::new(config, 4), Env::new(config, 4));
    for _ in 0..5 {
        let a = wild.step([5.0, -7.0, -1e9, 2.0, 0.5, -3.0], 0).unwrap();
        let b = clipped.step([1.0, -1.0, -1.0, 1.0, 0.5, -1.0], 0).unwrap();
        assert_eq!(a, b);
    }
    assert_eq!(serde_json::to_string(&wild.state()).unwrap(), serde_json::to_string(&clipped.state()).unwrap());
}

#[test]
fn batch_calls_with_the_wrong_length_are_errors() {
    let mut envs = VecEnv::new(EnvConfig::new(TaskKind::Led), 2, None).unwrap();
    assert!(matches!(envs.step(&[[0.0; 6]; 2]), Err(EnvError::NotReset)));
    assert!(matches!(envs.reset(&[1]), Err(EnvError::BatchSize { what: "seeds", expected: 2, got: 1 })));
    envs.reset(&[1, 2]).unwrap();
    assert!(matches!(envs.step(&[[0.0; 6]; 3]), Err(EnvError::BatchSize { what: "actions", expected: 2, got: 3 })));
    assert!(matches!(VecEnv::new(EnvConfig::new(TaskKind::Led), 0, None), Err(EnvError::NoEnvs)));
}

/// A pose env takes 6 components and a position env 3; the other length is an error naming both
/// and nothing is stepped.
#[test]
fn actions_of_the_other_form_are_errors_naming_the_expected_width() {
    for (mode, wrong) in [(ActionMode::Pose, vec![0.0; 3]), (ActionMode::Position, vec![0.0; 6])] {
        let mut envs = VecEnv::new(EnvConfig::new(TaskKind::Push).driven_by(mode), 2, None).unwrap();
        envs.reset(&[1, 2]).unwrap();
        let before = states(&envs);
        let err = envs.step(&[vec![0.0; mode.dim()], wrong.clone()]).unwrap_err();
        assert!(matches!(err, EnvError::ActionLength { env: 1, got, .. } if got == wrong.len()), "{err}");
        assert!(err.to_string().contains(&format!("{mode} actions take {}", mode.dim())), "{err}");
        assert_eq!(states(&envs), before, "a rejected step changed the state");
        envs.step(&vec![vec![0.0; mode.dim()]; 2]).unwrap();
    }
}

/// In pose mode the rotation part turns the hand (and in position mode the hand never turns);
/// both start pointing straight down.
#[test]
fn rotation_components_turn_the_hand_only_in_pose_mode() {
    let tilt = |mode: ActionMode| {
        let mut env = Env::new(EnvConfig::new(TaskKind::Push).driven_by(mode), 2);
        let start = env.arm().tool_pose().z_axis.truncate();
        let action: Vec<f32> = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0].into_iter().take(mode.dim()).collect();
        for _ in 0..3 {
            env.step(&action, 0).unwrap();
        }
        (start.z, start.angle_between(env.arm().tool_pose().z_axis.truncate()))
    };
    let (pose_start, pose_tilt) = tilt(ActionMode::Pose);
    let (position_start, position_tilt) = tilt(ActionMode::Position);
    assert!(pose_start < -0.999 && position_start < -0.999, "the hand does not start pointing down");
    // Three full turns about x: the servo covers 0.1–0.2 rad of each 0.5 rad goal.
    assert!((0.2..0.8).contains(&pose_tilt), "three full turns tilted the hand by {pose_tilt} rad");
    assert!(position_tilt < 0.01, "position actions tilted the hand by {position_tilt} rad");
}
