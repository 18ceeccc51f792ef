//! Rendered frames show the right colours where the objects are: the cube is red, the dot
//! green, markers dirt brown, the light red until the task is solved and green after; goal renders show
//! the solved scene.

use lfvoid_envs::gpu::headless_device;
use lfvoid_envs::policy::scripted_action;
use lfvoid_envs::render::{CameraView, Frames, Renderer};
use lfvoid_envs::task::{Task, CUBE_HALF};
use lfvoid_envs::{Env, EnvConfig, EnvError, TaskKind};
use rapier3d::glamx::DVec3;

const SIZE: u32 = 84;

/// `env`'s scene (solved with `goal`) through `env`'s camera.
fn render(renderer: &mut Renderer, env: &Env, goal: bool) -> Frames {
    renderer.render(&[env.scene(goal)]).unwrap()
}

/// The pixel of `frames`' first image where `env`'s camera sees `p`.
fn pixel_at(frames: &Frames, env: &Env, p: DVec3) -> [u8; 3] {
    let (col, row) = env.config().camera.camera().project(p.as_vec3(), SIZE).expect("point in view");
    frames.pixel(0, col as usize, row as usize)
}

/// Saturated red: red channel at least twice the others (shading keeps hue) and brighter than
/// 70, below the cube's red lit by the ambient light alone (0.4 · 0.85 · 255 ≈ 87, a face turned
/// from the key light or in the arm's shadow) and far above the dark markers and pedestal (< 35).
fn is_red([r, g, b]: [u8; 3]) -> bool {
    r > 70 && u16::from(r) > 2 * u16::from(g.max(b))
}

fn is_green([r, g, b]: [u8; 3]) -> bool {
    g > 100 && u16::from(g) > 2 * u16::from(r.max(b))
}

/// robosuite's dirt brown: red over green over blue, darker than the white table (a lit marker
/// reads about (92, 56, 23)).
fn is_dirt([r, g, b]: [u8; 3]) -> bool {
    r > g && g > b && r < 150 && b < 60
}

fn is_white(p: [u8; 3]) -> bool {
    p.iter().all(|&c| c > 170)
}

#[test]
fn push_cube_is_red_dot_green_table_white_and_goal_puts_the_cube_on_the_dot() {
    let (device, queue) = headless_device().unwrap();
    let mut renderer = Renderer::new(&device, &queue, SIZE).unwrap();
    // The fingertips start above and behind the cube, farther from the camera than its top.
    for seed in 0..8 {
        let env = Env::new(EnvConfig::new(TaskKind::Push), seed);
        let Task::Push(push) = env.task() else { unreachable!() };
        let cube = push.cube_position(env.world());
        let goal = push.goal.extend(0.0);
        let frame = render(&mut renderer, &env, false);
        let top = cube + DVec3::new(0.0, 0.0, f64::from(CUBE_HALF));
        assert!(is_red(pixel_at(&frame, &env, top)), "seed {seed}: cube top is {:?}", pixel_at(&frame, &env, top));
        assert!(is_green(pixel_at(&frame, &env, goal)), "seed {seed}: dot is {:?}", pixel_at(&frame, &env, goal));
        let bare = DVec3::new(0.0, if cube.y > 0.0 { -0.15 } else { 0.15 }, 0.0);
        assert!(is_white(pixel_at(&frame, &env, bare)), "seed {seed}: table is {:?}", pixel_at(&frame, &env, bare));
        let solved = render(&mut renderer, &env, true);
        let on_dot = goal + DVec3::new(0.0, 0.0, 2.0 * f64::from(CUBE_HALF));
        assert!(
            is_red(pixel_at(&solved, &env, on_dot)),
            "seed {seed}: goal render shows {:?} on the dot",
            pixel_at(&solved, &env, on_dot)
        );
        assert!(
            !is_red(pixel_at(&solved, &env, top)) || top.truncate().distance(push.goal) < 0.05,
            "seed {seed}: cube still drawn where it was"
        );
    }
}

/// The cube is large enough to see in an RL frame: in the goal render it sits on the dot (near the
/// table's centre) and spans at least 6 pixels.
#[test]
fn the_cube_spans_at_least_six_pixels_at_84() {
    let (device, queue) = headless_device().unwrap();
    let mut renderer = Renderer::new(&device, &queue, SIZE).unwrap();
    let env = Env::new(EnvConfig::new(TaskKind::Push), 0);
    let frame = render(&mut renderer, &env, true);
    let red: Vec<(usize, usize)> = (0..SIZE as usize)
        .flat_map(|row| (0..SIZE as usize).map(move |col| (col, row)))
        .filter(|&(col, row)| is_red(frame.pixel(0, col, row)))
        .collect();
    let span =
        |f: fn(&(usize, usize)) -> usize| red.iter().map(f).max().unwrap() - red.iter().map(f).min().unwrap() + 1;
    let (width, height) = (span(|p| p.0), span(|p| p.1));
    assert!(width.max(height) >= 6, "the cube spans {width}×{height} pixels");
}

#[test]
fn led_light_is_red_and_turns_green_when_the_button_is_pressed() {
    let (device, queue) = headless_device().unwrap();
    let mut renderer = Renderer::new(&device, &queue, SIZE).unwrap();
    let mut env = Env::new(EnvConfig::new(TaskKind::Led), 3);
    let Task::Led(led) = env.task() else { unreachable!() };
    let light = led.light + DVec3::new(0.0, 0.0, 0.05);
    assert!(is_red(pixel_at(&render(&mut renderer, &env, false), &env, light)));
    assert!(is_green(pixel_at(&render(&mut renderer, &env, true), &env, light)), "goal render keeps the light red");
    let mut solved = false;
    for _ in 0..env.config().horizon {
        let t = env.step(scripted_action(&env), 0).unwrap();
        if t.terminated {
            solved = true;
            break;
        }
    }
    assert!(solved, "scripted policy did not press the button");
    let after = render(&mut renderer, &env, false);
    assert!(is_green(pixel_at(&after, &env, light)), "light is {:?} after success", pixel_at(&after, &env, light));
}

#[test]
fn wipe_markers_are_brown_and_gone_in_the_goal_render() {
    let (device, queue) = headless_device().unwrap();
    let mut renderer = Renderer::new(&device, &queue, SIZE).unwrap();
    let env = Env::new(EnvConfig::new(TaskKind::Wipe), 1);
    let Task::Wipe(wipe) = env.task() else { unreachable!() };
    let now = render(&mut renderer, &env, false);
    let goal = render(&mut renderer, &env, true);
    let at = |f: &Frames| wipe.markers.iter().map(|m| pixel_at(f, &env, m.extend(0.0))).collect::<Vec<_>>();
    let dark = at(&now).into_iter().filter(|p| is_dirt(*p)).count();
    let white = at(&goal).into_iter().filter(|p| is_white(*p)).count();
    // The arm starts at least 12 cm above the table and may hide a few markers from the camera.
    assert!(dark >= 90, "only {dark} of 100 marker centres render dirt brown");
    assert!(white >= 90, "only {white} of 100 marker centres render as bare table in the goal image");
}

#[test]
fn frames_are_laid_out_frame_channel_row_column() {
    let (device, queue) = headless_device().unwrap();
    let mut renderer = Renderer::new(&device, &queue, SIZE).unwrap();
    let scenes: Vec<_> = (0..70).map(|s| Env::new(EnvConfig::new(TaskKind::Push), s).scene(false)).collect();
    // 70 scenes take two passes of at most 64 tiles; each frame must equal the scene rendered alone
    // up to the few pixels where surfaces intersect (see the determinism test).
    let batch = renderer.render(&scenes).unwrap();
    assert_eq!(batch.shape, [70, 3, SIZE as usize, SIZE as usize]);
    for i in [0, 1, 63, 64, 69] {
        let alone = renderer.render(&scenes[i..=i]).unwrap();
        let differing = batch.frame(i).iter().zip(alone.frame(0)).filter(|(a, b)| a != b).count();
        assert!(differing * 100 <= alone.frame_len(), "frame {i}: {differing} values differ");
    }
}

/// A scene is drawn through its own env's camera, and one call cannot mix cameras.
#[test]
fn scenes_are_seen_through_their_cameras_and_one_call_holds_one_camera() {
    let (device, queue) = headless_device().unwrap();
    let mut renderer = Renderer::new(&device, &queue, SIZE).unwrap();
    let paper = Env::new(EnvConfig::new(TaskKind::Push), 2);
    let front = Env::new(EnvConfig::new(TaskKind::Push).seen_through(Some(CameraView::Front)), 2);
    let (a, b) = (render(&mut renderer, &paper, false), render(&mut renderer, &front, false));
    let differing = a.pixels.iter().zip(&b.pixels).filter(|(x, y)| x != y).count();
    assert!(differing * 2 > a.pixels.len(), "agentview and front renders share {differing} values");
    // Rendering agentview again after front gives agentview's frame back.
    assert_eq!(render(&mut renderer, &paper, false).pixels, a.pixels);
    let err = renderer.render(&[paper.scene(false), front.scene(false)]).unwrap_err();
    assert!(matches!(err, EnvError::MixedCameras { .. }), "{err}");
}
