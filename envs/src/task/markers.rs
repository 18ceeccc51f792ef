//! Wipe's stain: markers along a random walk laid out as robosuite lays out its Wipe markers.
//! The walk starts uniformly inside the coverage box, moves 5 mm per marker, turns by N(0, 0.5) rad
//! with probability 0.3, and turns again whenever the next step would leave the box.

use rand::Rng;
use rand_distr::{Distribution, Normal};
use rapier3d::glamx::DVec2;

use crate::layout::TABLE_HALF;

/// Markers per episode.
pub const MARKER_COUNT: usize = 100;
/// Marker radius, metres.
pub const MARKER_RADIUS: f64 = 0.02;
/// Fraction of the table's half size the walk may cover (robosuite's `coverage_factor`).
const COVERAGE: f64 = 0.6;
/// Distance between consecutive markers, metres.
const STEP: f64 = 0.005;
/// Probability that the heading changes at a step.
const TURN_PROBABILITY: f64 = 0.3;
/// Standard deviation of a heading change, radians.
const TURN_STD: f64 = 0.5;

/// Lays out [`MARKER_COUNT`] marker centres on the table top.
pub fn random_walk(rng: &mut impl Rng) -> Vec<DVec2> {
    let bound = DVec2::new(TABLE_HALF[0] * COVERAGE - MARKER_RADIUS, TABLE_HALF[1] * COVERAGE - MARKER_RADIUS);
    let turn = Normal::new(0.0, TURN_STD).expect("a positive standard deviation");
    let inside = |p: DVec2| p.x.abs() < bound.x && p.y.abs() < bound.y;
    let mut p = DVec2::new(rng.random_range(-bound.x..bound.x), rng.random_range(-bound.y..bound.y));
    let mut heading: f64 = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
    let mut markers = vec![p];
    while markers.len() < MARKER_COUNT {
        if rng.random_bool(TURN_PROBABILITY) {
            heading += turn.sample(rng);
        }
        let mut next = p + STEP * DVec2::new(heading.cos(), heading.sin());
        while !inside(next) {
            heading += turn.sample(rng);
            next = p + STEP * DVec2::new(heading.cos(), heading.sin());
        }
        p = next;
        markers.push(p);
    }
    markers
}
