//! Helpers shared by the integration tests.

#![allow(dead_code)]

use lfvoid_envs::action::action_for;
use lfvoid_envs::arm::{servo::rotation_between, DOWN};
use lfvoid_envs::Env;
use rapier3d::glamx::DVec3;

/// The action (in `env`'s action form) that sets the step's goal at `goal`, or as far towards it
/// as a full action goes, and in pose form turns the hand back to pointing straight down (Wipe
/// starts tilted as robosuite's home posture holds the hand; the other tasks start straight down).
pub fn action_towards(env: &Env, goal: DVec3) -> Vec<f32> {
    let servo = &env.arm().servo;
    action_for(env.config().action, goal - servo.position, rotation_between(servo.orientation, DOWN), 1.0)
}

/// A full downward action in `env`'s action form.
pub fn full_down(env: &Env) -> Vec<f32> {
    action_for(env.config().action, DVec3::NEG_Z, DVec3::ZERO, 1.0)
}

/// Steps `env` towards `goal` for `steps` control steps.
pub fn drive(env: &mut Env, goal: DVec3, steps: usize) {
    for _ in 0..steps {
        let a = action_towards(env, goal);
        env.step(a, 0).unwrap();
    }
}

/// A fresh, empty folder under the system's temp dir for one test.
pub fn scratch_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("lfvoid-envs-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
