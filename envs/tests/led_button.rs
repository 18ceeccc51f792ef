//! LED's button is pressed as a real push button is: the gripper resting on its top, its
//! fingertips' centre over the cap, pushed down the button's 5 mm travel. Resting on it with less,
//! running into the light or into the box's side leaves the light off.

mod common;

use common::drive;
use lfvoid_envs::task::{Led, Task, BUTTON_TRAVEL};
use lfvoid_envs::{Env, EnvConfig, TaskKind};
use rapier3d::glamx::DVec3;

fn led(env: &Env) -> &Led {
    match env.task() {
        Task::Led(led) => led,
        _ => unreachable!("an LED env"),
    }
}

/// Drives the gripper over the button's cap, then `steps` steps towards `depth` metres below its top.
fn press(env: &mut Env, depth: f64, steps: usize) {
    let top = led(env).button;
    drive(env, top + DVec3::Z * 0.03, 60);
    drive(env, top - DVec3::Z * depth, steps);
}

#[test]
fn a_press_through_the_buttons_travel_lights_it_and_a_lighter_touch_does_not() {
    let mut env = Env::new(EnvConfig::new(TaskKind::Led), 0);
    // Resting on the cap, commanded 2 mm into it: less than the travel.
    press(&mut env, 0.4 * BUTTON_TRAVEL, 20);
    let top = led(&env).button;
    let tcp = env.arm().tcp();
    assert!(tcp.truncate().distance(top.truncate()) < 0.01, "gripper not over the cap: {tcp:?}, cap {top:?}");
    assert!((tcp.z - top.z).abs() < 0.003, "gripper not resting on the cap: {tcp:?}, cap top at {}", top.z);
    assert!(!led(&env).on, "a 2 mm press lit the light");
    // Twice the travel: the light goes on.
    drive(&mut env, top - DVec3::Z * (2.0 * BUTTON_TRAVEL), 5);
    assert!(led(&env).on, "a press 1 cm into the cap left the light off");
}

#[test]
fn running_into_the_light_or_the_box_leaves_the_light_off() {
    for target in ["light", "box"] {
        let mut env = Env::new(EnvConfig::new(TaskKind::Led), 1);
        let (thing, side) = match target {
            "light" => (led(&env).light, DVec3::NEG_Y),
            _ => (led(&env).button, DVec3::Y),
        };
        // Low beside it, then straight into it (1 cm above the table, below the box's 4 cm top).
        let beside = DVec3::new(thing.x, thing.y, 0.01) + side * 0.12;
        drive(&mut env, beside + DVec3::Z * 0.1, 60);
        drive(&mut env, beside, 30);
        let mut touched = false;
        for _ in 0..30 {
            let t = env.step(common::action_towards(&env, DVec3::new(thing.x, thing.y, 0.01)), 0).unwrap();
            assert!(!t.info.success, "running into the {target} lit the light");
            touched |= env.arm().tcp().truncate().distance(thing.truncate()) < 0.1;
        }
        assert!(touched, "the gripper never reached the {target}: {:?}", env.arm().tcp());
    }
}
