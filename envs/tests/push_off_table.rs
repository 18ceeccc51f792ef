//! Push ends its episode as a failure once the cube has left the table.

use lfvoid_envs::task::Task;
use lfvoid_envs::{Env, EnvConfig, TaskKind};

/// Pushing the cube over the table's front edge ends the episode as a failure.
#[test]
fn a_cube_pushed_off_the_table_ends_the_episode() {
    let mut env = Env::new(EnvConfig::new(TaskKind::Push), 0);
    let mut ended = None;
    for step in 0..200 {
        let Task::Push(push) = env.task() else { unreachable!() };
        // Stand behind the cube (towards the robot), low, and keep pushing it to the front edge.
        let cube = push.cube_position(env.world());
        let tcp = env.arm().tcp();
        let behind = cube.x - 0.06;
        let a = if tcp.x > behind && tcp.z < 0.06 && (tcp.y - cube.y).abs() > 0.01 {
            [0.0, 0.0, 1.0]
        } else if (tcp.y - cube.y).abs() > 0.005 || tcp.x > behind + 0.01 {
            let to = |from: f64, goal: f64| ((goal - from) / 0.05).clamp(-1.0, 1.0) as f32;
            [to(tcp.x, behind), to(tcp.y, cube.y), to(tcp.z, 0.1)]
        } else if tcp.z > 0.015 {
            [0.0, 0.0, -1.0]
        } else {
            [1.0, 0.0, 0.0]
        };
        let t = env.step(a, 0).unwrap();
        if t.terminated || t.truncated {
            ended = Some((step, t.terminated, t.info.success));
            break;
        }
    }
    let (_, terminated, success) = ended.expect("episode never ended");
    assert!(terminated && !success, "expected a failed termination, got {ended:?}");
}
