//! Scripted policies: each reads the task's privileged state and sets each step's goal for the tool
//! with a few geometric rules, keeping the hand pointing straight down (in pose mode, its rotation
//! part turns the hand back whenever it drifts). Stateless, so any state can be handed to them.

use rapier3d::glamx::{DVec2, DVec3};

use crate::action::action_for;
use crate::arm::{servo::rotation_between, DOWN};
use crate::env::Env;
use crate::task::{Led, Push, Task, Wipe, CUBE_HALF};

/// Push: distance behind the cube's centre at which the fingers line up, metres (the finger pair
/// spans 5.6 cm across, so a diagonal line-up needs room for it).
const PUSH_STANDOFF: f64 = CUBE_HALF as f64 + 0.045;
/// Push: fingertip heights while pushing and while travelling over the cube, metres.
const PUSH_LOW: f64 = 0.012;
const PUSH_HIGH: f64 = 0.085;
/// Push: largest sideways offset from the cube–dot line at which pushing goes on, metres.
const PUSH_LATERAL_TOLERANCE: f64 = 0.02;
/// Push: the fingers back off to this distance from the cube's centre before lifting, metres.
const PUSH_CLEARANCE: f64 = 0.085;
/// Push: how far ahead of the fingers the step's goal is set while pushing, metres (the servo
/// covers about a third of it per step).
const PUSH_ADVANCE: f64 = 0.05;
/// Wipe: how far below the table top the pad is commanded, metres (1.5 cm reads as 22.5 N, in
/// robosuite's rewarded band (0.5, 60] N).
const WIPE_PRESS: f64 = -0.015;

/// The scripted action for `env`'s current state, in `env`'s action form.
pub fn scripted_action(env: &Env) -> Vec<f32> {
    let tcp = env.arm().tcp();
    let (desired, speed) = match env.task() {
        Task::Push(push) => push_target(push, env, tcp),
        Task::Wipe(wipe) => (wipe_target(wipe, tcp), 0.6),
        Task::Led(led) => (led_target(led, tcp), 0.8),
    };
    let servo = &env.arm().servo;
    action_for(env.config().action, desired - servo.position, rotation_between(servo.orientation, DOWN), speed)
}

/// Line up behind the cube on the cube–dot line, lower, push along it; back off, lift and go
/// round when the cube drifts off the line.
fn push_target(push: &Push, env: &Env, tcp: DVec3) -> (DVec3, f64) {
    let cube = push.cube_position(env.world()).truncate();
    let to_goal = push.goal - cube;
    if to_goal.length() < 0.005 {
        return (tcp, 1.0);
    }
    let u = to_goal.normalize();
    let side = u.perp();
    let rel = tcp.truncate() - cube;
    let along = rel.dot(u);
    let lateral = rel.dot(side);
    let behind = (-0.12..-0.03).contains(&along);
    if behind && lateral.abs() < PUSH_LATERAL_TOLERANCE && tcp.z < 0.04 {
        let advance = PUSH_ADVANCE.min(to_goal.length() + 0.005);
        let xy = tcp.truncate() + u * advance - side * lateral;
        return (xy.extend(PUSH_LOW), 1.0);
    }
    let line_up = cube - u * PUSH_STANDOFF;
    if tcp.truncate().distance(line_up) > 0.01 {
        if rel.length() < PUSH_CLEARANCE && tcp.z < PUSH_HIGH - 0.03 {
            // Back away from the cube before lifting, so the fingers do not drag it along.
            let away = tcp.truncate() + rel.normalize_or_zero() * 0.02;
            return (away.extend(tcp.z), 0.4);
        }
        if tcp.z < PUSH_HIGH - 0.01 && rel.length() < PUSH_CLEARANCE + 0.03 {
            return (tcp.truncate().extend(PUSH_HIGH), 0.6);
        }
        return (line_up.extend(PUSH_HIGH), 1.0);
    }
    (line_up.extend(PUSH_LOW), 1.0)
}

/// Press the pad onto the table and sweep to the nearest remaining marker, over and over.
fn wipe_target(wipe: &Wipe, tcp: DVec3) -> DVec3 {
    let here = tcp.truncate();
    let nearest = wipe
        .markers
        .iter()
        .zip(&wipe.wiped)
        .filter(|(_, w)| !**w)
        .map(|(m, _)| *m)
        .min_by(|a, b| a.distance(here).total_cmp(&b.distance(here)));
    match nearest {
        Some(m) => m.extend(if m.distance(here) < 0.15 { WIPE_PRESS } else { 0.03 }),
        None => tcp,
    }
}

/// Go above the button, then press down on it.
fn led_target(led: &Led, tcp: DVec3) -> DVec3 {
    let button: DVec2 = led.button.truncate();
    if tcp.truncate().distance(button) > 0.015 {
        button.extend(led.button.z + 0.03)
    } else {
        button.extend(led.button.z - 0.01)
    }
}
