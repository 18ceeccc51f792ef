//! The tasks are laid out for their cameras as the paper's images show them: seen through
//! `agentview`, Push's cube starts near the image's centre under the gripper and LED's button sits
//! at the bottom left, its light at the bottom right; through `sideview`, Wipe's arm stands on the
//! left and its table on the right; the gripper is in view at the start of every episode. Seeds
//! 0–19 and 1000–1019 (unseen by the other tests).

use lfvoid_envs::render::CameraView;
use lfvoid_envs::task::Task;
use lfvoid_envs::{Env, EnvConfig, TaskKind};
use rapier3d::glamx::{DVec3, Vec3};

fn seeds() -> impl Iterator<Item = u64> {
    (0..20).chain(1000..1020)
}

/// Where `env`'s camera sees `p`, as fractions of the image (u right, v down).
fn seen(env: &Env, p: DVec3) -> (f32, f32) {
    env.config().camera.camera().image_point(p.as_vec3()).expect("in front of the camera")
}

fn inside(u: f32, v: f32) -> bool {
    (0.0..=1.0).contains(&u) && (0.0..=1.0).contains(&v)
}

#[test]
fn the_tasks_default_to_the_papers_cameras() {
    assert_eq!(EnvConfig::new(TaskKind::Push).camera, CameraView::Agentview);
    assert_eq!(EnvConfig::new(TaskKind::Led).camera, CameraView::Agentview);
    assert_eq!(EnvConfig::new(TaskKind::Wipe).camera, CameraView::Sideview);
    for view in CameraView::ALL {
        assert_eq!(view.name().parse::<CameraView>().unwrap(), view);
    }
    let err = "top".parse::<CameraView>().unwrap_err().to_string();
    assert!(err.contains("agentview, sideview or front"), "{err}");
}

/// The cube starts within the middle fifth of the image (0.4–0.6 of each side, the paper's cube
/// sits at about (0.47, 0.55)) with the fingertips above it in the top half, within 12 cm in the
/// table plane (both start boxes' jitter together).
#[test]
fn push_cube_starts_near_the_image_centre_under_the_gripper() {
    for seed in seeds() {
        let env = Env::new(EnvConfig::new(TaskKind::Push), seed);
        let Task::Push(push) = env.task() else { unreachable!() };
        let cube = push.cube_position(env.world());
        let (u, v) = seen(&env, cube);
        assert!((0.4..=0.6).contains(&u) && (0.4..=0.6).contains(&v), "seed {seed}: cube seen at ({u}, {v})");
        let tcp = env.arm().tcp();
        let (gu, gv) = seen(&env, tcp);
        assert!(inside(gu, gv) && gv < 0.5, "seed {seed}: fingertips seen at ({gu}, {gv})");
        let off = tcp.truncate().distance(cube.truncate());
        assert!(off < 0.12, "seed {seed}: the cube starts {off} m from under the fingertips");
    }
}

/// The button's box in the bottom-left quarter, the light's base in the bottom-right one.
#[test]
fn led_button_is_bottom_left_and_light_bottom_right() {
    for seed in seeds() {
        let env = Env::new(EnvConfig::new(TaskKind::Led), seed);
        let Task::Led(led) = env.task() else { unreachable!() };
        let (bu, bv) = seen(&env, led.button);
        let (lu, lv) = seen(&env, led.light);
        assert!(bu < 0.35 && bv > 0.6 && bv < 1.0, "seed {seed}: button seen at ({bu}, {bv})");
        assert!(lu > 0.65 && lv > 0.6 && lv < 1.0, "seed {seed}: light seen at ({lu}, {lv})");
    }
}

/// The gripper's hand and fingertips (or the pad) lie inside the image at every episode's start,
/// through the task's own camera and the front one.
#[test]
fn the_tool_is_in_view_at_every_start() {
    for task in TaskKind::ALL {
        for camera in [task.default_camera(), CameraView::Front] {
            for seed in seeds() {
                let env = Env::new(EnvConfig::new(task).seen_through(Some(camera)), seed);
                let tool = env.arm().tool_pose();
                for p in [env.arm().tcp(), tool.transform_point3(DVec3::new(0.0, 0.0, -0.08))] {
                    let (u, v) = seen(&env, p);
                    assert!(inside(u, v), "{task} {camera} seed {seed}: tool point {p:?} seen at ({u}, {v})");
                }
            }
        }
    }
}

/// Through `sideview` the arm's base is in the left third and the table's centre right of the
/// middle (its front end runs out of the frame on the right, as in the paper's images).
#[test]
fn wipe_sideview_shows_the_arm_left_and_the_table_right() {
    let env = Env::new(EnvConfig::new(TaskKind::Wipe), 0);
    let camera = env.config().camera.camera();
    let (base_u, _) = camera.image_point(Vec3::new(-0.56, 0.0, 0.3)).unwrap();
    let (table_u, table_v) = camera.image_point(Vec3::ZERO).unwrap();
    assert!(base_u < 0.33, "the arm's base is seen at u = {base_u}");
    assert!(table_u > 0.5 && inside(table_u, table_v), "the table's centre is seen at ({table_u}, {table_v})");
}
