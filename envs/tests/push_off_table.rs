//! Push ends its episode as a failure once the cube has left the table.

use lfvoid_envs::task::Task;
use lfvoid_envs::{ActionMode, Env, EnvConfig, EpisodeEnd, TaskKind};

/// Pushing the cube over the table's nearer side edge ends the episode as a failure, and says so
/// (driven by position actions, which the scripted pushing below speaks).
#[test]
fn a_cube_pushed_off_the_table_ends_the_episode() {
    let config = EnvConfig { horizon: 600, ..EnvConfig::new(TaskKind::Push) }.driven_by(ActionMode::Position);
    let mut env = Env::new(config, 0);
    let Task::Push(push) = env.task() else { unreachable!() };
    // Push along y, away from the table's centre line, towards the nearer side edge.
    let side = push.cube_position(env.world()).y.signum();
    let mut ended = None;
    for step in 0..600 {
        let Task::Push(push) = env.task() else { unreachable!() };
        let cube = push.cube_position(env.world());
        let tcp = env.arm().tcp();
        // Far enough behind that the fingers (5.6 cm across) clear the cube when lowered.
        let behind = cube.y - side * 0.08;
        let to = |from: f64, goal: f64| ((goal - from) / 0.05).clamp(-1.0, 1.0) as f32;
        let lined_up = (tcp.x - cube.x).abs() <= 0.01 && side * (tcp.y - cube.y) < -0.07;
        let a = if lined_up && tcp.z > 0.015 {
            [0.0, 0.0, -1.0]
        } else if lined_up || (tcp.z <= 0.015 && side * (tcp.y - cube.y) < -0.02) {
            [to(tcp.x, cube.x), side as f32 * 0.6, 0.0]
        } else if tcp.z < 0.06 && side * (tcp.y - cube.y) > -0.07 {
            [0.0, 0.0, 1.0]
        } else {
            [to(tcp.x, cube.x), to(tcp.y, behind), to(tcp.z, 0.1)]
        };
        let t = env.step(a, 0).unwrap();
        if t.terminated || t.truncated {
            ended = Some((step, t.terminated, t.info.end));
            break;
        }
    }
    let (_, terminated, end) = ended.expect("episode never ended");
    assert!(terminated && end == Some(EpisodeEnd::CubeFell), "expected a fallen cube, got {ended:?}");
}
