//! Push's layout and contact: the dot sits inside the paper's edit box of the image for every
//! seed, the cube starts away from it, and pressing down on the cube never launches it.

mod common;

use common::drive;
use lfvoid_envs::render::RL_SIZE;
use lfvoid_envs::task::{Task, CUBE_HALF, DOT_RADIUS, EDIT_BOX};
use lfvoid_envs::{Env, EnvConfig, TaskKind};
use rapier3d::glamx::{DVec3, Vec3};

#[test]
fn the_dot_projects_inside_the_edit_box_and_the_cube_starts_away_from_it() {
    let [x0, x1, y0, y1] = EDIT_BOX;
    let size = RL_SIZE;
    for seed in 0..20 {
        let env = Env::new(EnvConfig::new(TaskKind::Push), seed);
        let Task::Push(push) = env.task() else { unreachable!() };
        for k in 0..16 {
            let a = k as f32 / 16.0 * std::f32::consts::TAU;
            let rim =
                Vec3::new(push.goal.x as f32 + DOT_RADIUS * a.cos(), push.goal.y as f32 + DOT_RADIUS * a.sin(), 0.0);
            let (col, row) = env.config().camera.camera().project(rim, size).expect("the dot is in view");
            let (u, v) = (col as f32 / size as f32, row as f32 / size as f32);
            assert!((x0..=x1).contains(&u) && (y0..=y1).contains(&v), "seed {seed}: dot rim at ({u}, {v})");
        }
        let cube = push.cube_position(env.world());
        assert!(cube.truncate().distance(push.goal) >= 0.15, "seed {seed}: cube starts {cube:?}, too near the dot");
    }
}

#[test]
fn pressing_down_on_the_cube_never_moves_it_more_than_a_centimetre_in_a_step() {
    for seed in 0..6 {
        let mut env = Env::new(EnvConfig::new(TaskKind::Push), seed);
        let Task::Push(push) = env.task() else { unreachable!() };
        let cube = push.cube_position(env.world());
        drive(&mut env, cube.truncate().extend(0.12), 40);
        for step in 0..20 {
            let Task::Push(push) = env.task() else { unreachable!() };
            let before = push.cube_position(env.world());
            let t = env.step(common::full_down(&env), 0).unwrap();
            let Task::Push(push) = env.task() else { unreachable!() };
            let after = push.cube_position(env.world());
            let moved = after.distance(before);
            assert!(moved <= 0.01, "seed {seed} step {step}: the pressed cube moved {moved} m");
            assert!(after.z > 0.0 && after.z < f64::from(CUBE_HALF) + 0.005, "seed {seed}: cube at {after:?}");
            assert!(!t.terminated, "seed {seed}: pressing on the cube ended the episode: {:?}", t.info.end);
        }
        let tcp = env.arm().tcp();
        assert!(tcp.z > 2.0 * f64::from(CUBE_HALF) - 0.005, "seed {seed}: the fingers sank into the cube: {tcp:?}");
        let Task::Push(push) = env.task() else { unreachable!() };
        assert!(
            push.cube_position(env.world()).truncate().distance(cube.truncate()) < 0.02,
            "seed {seed}: cube slid away"
        );
    }
}

#[test]
fn push_reports_a_joint_limit_without_ending() {
    let mut env = Env::new(EnvConfig::new(TaskKind::Push), 3);
    let mut reported = false;
    // Pulled in towards its base, the arm folds its elbow to the limit (this ends Wipe).
    for _ in 0..40 {
        let t = env.step(common::action_towards(&env, DVec3::new(-0.3, 0.0, 0.1)), 0).unwrap();
        reported |= t.info.joint_limit;
        assert!(t.info.end.is_none(), "Push ended on {:?}", t.info.end);
    }
    assert!(reported, "the elbow folded to its limit, unreported");
}
