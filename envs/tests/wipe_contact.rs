//! Markers are wiped by contact between pad and table, not by the pad being near them.

mod common;

use common::drive;
use lfvoid_envs::task::{Task, Wipe};
use lfvoid_envs::{Env, EnvConfig, RewardTerms, TaskKind};
use rapier3d::glamx::{DVec2, DVec3};

fn wipe(env: &Env) -> &Wipe {
    match env.task() {
        Task::Wipe(w) => w,
        _ => unreachable!("a Wipe env"),
    }
}

#[test]
fn hovering_two_millimetres_above_wipes_nothing_and_pressing_wipes_what_is_under_the_pad() {
    let mut env = Env::new(EnvConfig::new(TaskKind::Wipe), 2);
    let first = wipe(&env).markers[0];
    drive(&mut env, first.extend(0.002), 30);
    let tcp = env.arm().tcp();
    assert!(tcp.truncate().distance(first) < 0.005 && tcp.z < 0.005, "pad not hovering over the marker: {tcp:?}");
    assert!(tcp.z > 0.0, "pad touches the table while hovering: {tcp:?}");
    assert_eq!(wipe(&env).pad_penetration(env.world(), env.arm()), None);
    assert_eq!(wipe(&env).wiped_count(), 0, "markers wiped without contact");

    let mut wiped_reward = 0.0;
    for _ in 0..5 {
        let t = env.step(common::action_towards(&env, first.extend(-0.003)), 0).unwrap();
        let RewardTerms::Wipe(terms) = t.info.reward_terms else { unreachable!() };
        wiped_reward += terms.wiped;
        assert!(terms.force_penalty == 0.0, "3 mm reads as 30 N, under the 60 N limit");
    }
    let w = wipe(&env);
    assert_eq!(wiped_reward, 50.0 * w.wiped_count() as f32, "+50 per wiped marker");
    assert!(w.pad_penetration(env.world(), env.arm()).is_some(), "pad pressed down but no contact");
    assert!(w.wiped[0], "the marker under the pressed pad is still there");
    let centre = env.arm().tcp().truncate();
    for (m, wiped) in w.markers.iter().zip(&w.wiped) {
        // Pad half side 4 cm; the pad drifted at most 5 mm while descending.
        let under_pad = (*m - centre).abs().max_element() <= 0.045;
        assert!(!*wiped || under_pad, "marker at {m:?} wiped though not under the pad at {centre:?}");
    }
}

#[test]
fn pressing_on_bare_table_wipes_nothing() {
    let mut env = Env::new(EnvConfig::new(TaskKind::Wipe), 5);
    let corners = [DVec2::new(0.2, 0.32), DVec2::new(0.2, -0.32), DVec2::new(-0.15, 0.32), DVec2::new(-0.15, -0.32)];
    let clearance = |c: &DVec2| wipe(&env).markers.iter().map(|m| m.distance(*c)).fold(f64::INFINITY, f64::min);
    let spot = corners.into_iter().max_by(|a, b| clearance(a).total_cmp(&clearance(b))).unwrap();
    assert!(clearance(&spot) > 0.1, "no bare spot on the table for this seed");
    drive(&mut env, spot.extend(0.03), 30);
    drive(&mut env, DVec3::new(spot.x, spot.y, -0.004), 10);
    assert!(wipe(&env).pad_penetration(env.world(), env.arm()).is_some(), "pad not pressing on the table");
    assert_eq!(wipe(&env).wiped_count(), 0);
}
