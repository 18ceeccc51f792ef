//! Wipe as robosuite scores it: markers go only under a pad pressing past the 1 N contact
//! threshold; pressing past 60 N is penalised; pressing with the whole pad on the table pays
//! robosuite's many-contacts bonus; an arm–table contact or a joint limit pays −10 and ends the
//! episode.

mod common;

use common::drive;
use lfvoid_envs::task::{Task, Wipe, WipeReward, CONTACT_THRESHOLD, MANY_CONTACTS, PRESSURE_THRESHOLD_MAX};
use lfvoid_envs::{Env, EnvConfig, EpisodeEnd, RewardTerms, TaskKind, Transition};
use rapier3d::glamx::{DVec2, DVec3};

fn wipe(env: &Env) -> &Wipe {
    match env.task() {
        Task::Wipe(w) => w,
        _ => unreachable!("a Wipe env"),
    }
}

fn terms(t: &Transition) -> WipeReward {
    let RewardTerms::Wipe(terms) = t.info.reward_terms else { unreachable!("a Wipe step") };
    terms
}

#[test]
fn a_hovering_pad_wipes_nothing_and_a_pressing_pad_wipes_what_is_under_it() {
    let mut env = Env::new(EnvConfig::new(TaskKind::Wipe), 2);
    let first = wipe(&env).markers[0];
    drive(&mut env, first.extend(0.03), 40);
    // Hover 2 mm above the marker: no force, however close.
    drive(&mut env, first.extend(0.002), 15);
    let tcp = env.arm().tcp();
    assert!(tcp.truncate().distance(first) < 0.005 && tcp.z < 0.004, "pad not hovering over the marker: {tcp:?}");
    let t = env.step(common::action_towards(&env, first.extend(0.002)), 0).unwrap();
    assert!(
        f64::from(t.info.contact_force) <= CONTACT_THRESHOLD,
        "a still pad presses with {} N",
        t.info.contact_force
    );
    assert_eq!(wipe(&env).wiped_count(), 0, "markers wiped by a pad that does not press");
    assert_eq!(terms(&t).contact, 0.0);

    let mut t = env.step(common::action_towards(&env, first.extend(-0.015)), 0).unwrap();
    for _ in 0..3 {
        t = env.step(common::action_towards(&env, first.extend(-0.015)), 0).unwrap();
    }
    let r = terms(&t);
    let force = f64::from(t.info.contact_force);
    assert!(force > 15.0 && force < PRESSURE_THRESHOLD_MAX, "1.5 cm of press reads {force} N");
    let w = wipe(&env);
    assert!(w.wiped[0], "the marker under the pressing pad is still there");
    assert!(r.wiped <= 50.0 * w.wiped_count() as f32 && r.wiped % 50.0 == 0.0, "+50 per wiped marker");
    assert_eq!(r.contact, 0.01);
    assert!((f64::from(r.pressure) - (0.01 + 0.01 * force)).abs() < 1e-4, "pressure term {}", r.pressure);
    assert_eq!(r.force_penalty, 0.0);
    assert_eq!(r.many_contacts, 0.1, "the whole pad on the table: robosuite's bonus for more than 50 contacts");
    assert!((t.reward - r.total()).abs() < 1e-6 && r.scale > 0.0 && r.scale < 1.0, "reward is the normalised sum");
    let centre = env.arm().tcp().truncate();
    for (m, wiped) in w.markers.iter().zip(&w.wiped) {
        let under_pad = (*m - centre).abs().max_element() <= 0.045;
        assert!(!*wiped || under_pad, "marker at {m:?} wiped though not under the pad at {centre:?}");
    }
}

#[test]
fn pressing_past_sixty_newtons_is_penalised() {
    let mut env = Env::new(EnvConfig::new(TaskKind::Wipe), 5);
    drive(&mut env, DVec3::new(0.0, 0.0, 0.0), 40);
    let t = env.step(common::full_down(&env), 0).unwrap();
    let r = terms(&t);
    let force = f64::from(t.info.contact_force);
    assert!(force > PRESSURE_THRESHOLD_MAX, "a full downward command reads only {force} N");
    assert!((f64::from(r.force_penalty) + 0.05 * force).abs() < 1e-3, "penalty {} for {force} N", r.force_penalty);
    assert_eq!(r.pressure, 0.0, "no pressure reward past the limit");
    assert!(t.info.end.is_none(), "pressing hard is penalised, not ended");
}

/// Pressing with the pad 1 cm past the table's right edge: fewer than half its contact points
/// touch, so the pressure is paid without robosuite's many-contacts bonus.
#[test]
fn a_pad_overhanging_the_edge_presses_without_the_many_contacts_bonus() {
    let mut env = Env::new(EnvConfig::new(TaskKind::Wipe), 5);
    let spot = DVec2::new(0.0, 0.41);
    drive(&mut env, spot.extend(0.03), 50);
    let mut t = env.step(common::action_towards(&env, spot.extend(-0.015)), 0).unwrap();
    for _ in 0..3 {
        t = env.step(common::action_towards(&env, spot.extend(-0.015)), 0).unwrap();
    }
    let force = f64::from(t.info.contact_force);
    assert!(force > 15.0 && force < PRESSURE_THRESHOLD_MAX, "1.5 cm of press reads {force} N");
    let points = wipe(&env).contact_points(env.arm(), force);
    assert!(points > 1 && points <= MANY_CONTACTS, "{points} contact points on the edge");
    let r = terms(&t);
    assert!(r.pressure > 0.0 && r.many_contacts == 0.0, "{r:?}");
}

#[test]
fn pressing_on_bare_table_wipes_nothing() {
    let mut env = Env::new(EnvConfig::new(TaskKind::Wipe), 5);
    let corners = [DVec2::new(0.2, 0.32), DVec2::new(0.2, -0.32), DVec2::new(-0.15, 0.32), DVec2::new(-0.15, -0.32)];
    let clearance = |c: &DVec2| wipe(&env).markers.iter().map(|m| m.distance(*c)).fold(f64::INFINITY, f64::min);
    let spot = corners.into_iter().max_by(|a, b| clearance(a).total_cmp(&clearance(b))).unwrap();
    assert!(clearance(&spot) > 0.1, "no bare spot on the table for this seed");
    drive(&mut env, spot.extend(0.03), 50);
    let mut pressed = 0.0f32;
    for _ in 0..5 {
        pressed =
            pressed.max(env.step(common::action_towards(&env, spot.extend(-0.02)), 0).unwrap().info.contact_force);
    }
    assert!(f64::from(pressed) > CONTACT_THRESHOLD, "pad not pressing on the table: {pressed} N");
    assert_eq!(wipe(&env).wiped_count(), 0);
}

/// Steps towards `goal` until the episode ends or `steps` run out; returns the ending step.
fn drive_until_end(env: &mut Env, goal: DVec3, steps: usize) -> Option<Transition> {
    for _ in 0..steps {
        let t = env.step(common::action_towards(env, goal), 0).unwrap();
        if t.terminated || t.truncated {
            return Some(t);
        }
    }
    None
}

#[test]
fn an_arm_table_contact_ends_the_episode_with_minus_ten() {
    let mut env = Env::new(EnvConfig::new(TaskKind::Wipe), 3);
    // Beside the table's right edge, then down below its top: nothing ends while above the table.
    assert_eq!(drive_until_end(&mut env, DVec3::new(0.0, 0.5, 0.1), 50), None, "ended above the table");
    let end = drive_until_end(&mut env, DVec3::new(0.0, 0.5, -0.1), 30)
        .or_else(|| drive_until_end(&mut env, DVec3::new(0.0, 0.2, -0.1), 30))
        .expect("the arm went below the table top beside it and into it without ending the episode");
    assert_eq!(end.info.end, Some(EpisodeEnd::ArmTableContact), "{:?}", end.info);
    assert!(end.terminated && end.info.arm_table_contact);
    let r = terms(&end);
    assert_eq!(r.arm_limit_collision, -10.0);
    assert_eq!(r.total(), -10.0 * r.scale, "the penalty replaces every other term");
    assert_eq!(end.reward, r.total());
}

#[test]
fn a_joint_at_its_limit_ends_the_episode_with_minus_ten() {
    let mut env = Env::new(EnvConfig::new(TaskKind::Wipe), 3);
    // Pulled in towards its base, the arm folds its elbow to the limit.
    let end = drive_until_end(&mut env, DVec3::new(-0.3, 0.0, 0.1), 40).expect("folding in never ended the episode");
    assert_eq!(end.info.end, Some(EpisodeEnd::JointLimit), "{:?}", end.info);
    assert_eq!(terms(&end).arm_limit_collision, -10.0);
}
