//! The end-effector's response to a command, as robosuite's default OSC_POSE controller gives it:
//! each control step sets a goal `action · 5 cm` from where the tool is, and the tool is pulled
//! towards it by a critically damped spring (kp = 150 s⁻², kd = 2·√kp), integrated over the
//! physics sub-steps. A command is therefore not reached in one step: a constant full action
//! settles at about 1.5 cm per step, and random actions mostly cancel out, as on robosuite's Panda.
//! The hand's orientation follows its goal through the same spring (robosuite uses one `kp` for
//! both parts of the pose), so a constant full turn settles at about 0.15 rad per step.

use rapier3d::glamx::{DQuat, DVec3};

/// Position gain, s⁻² (robosuite's OSC_POSE `kp` default).
pub const KP: f64 = 150.0;
/// Velocity gain, s⁻¹: critical damping, robosuite's `damping_ratio` 1 (kd = 2·√kp).
fn kd() -> f64 {
    2.0 * KP.sqrt()
}

/// The tool's servo state: where its centre point and its orientation are being driven and how
/// fast they move.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Servo {
    /// The point the tool is driven through (the last reachable point), metres.
    pub position: DVec3,
    /// Its velocity, m/s.
    pub velocity: DVec3,
    /// The orientation the tool frame is driven through (world frame).
    pub orientation: DQuat,
    /// Its angular velocity (world frame), rad/s.
    pub angular_velocity: DVec3,
}

/// The rotation vector (axis times angle, world frame, at most π) that turns `from` into `to`.
pub fn rotation_between(from: DQuat, to: DQuat) -> DVec3 {
    let mut q = to * from.inverse();
    if q.w < 0.0 {
        q = -q;
    }
    q.to_scaled_axis()
}

impl Servo {
    /// At rest at `position` with the tool frame at `orientation`.
    pub fn at_rest(position: DVec3, orientation: DQuat) -> Self {
        Self { position, velocity: DVec3::ZERO, orientation, angular_velocity: DVec3::ZERO }
    }

    /// Turns the orientation `dt` seconds along the spring towards `goal` (semi-implicit Euler);
    /// nothing stops a turn.
    pub fn turn(&mut self, goal: DQuat, dt: f64) {
        let acceleration = KP * rotation_between(self.orientation, goal) - kd() * self.angular_velocity;
        self.angular_velocity += acceleration * dt;
        self.orientation = (DQuat::from_scaled_axis(self.angular_velocity * dt) * self.orientation).normalize();
    }

    /// The point the spring towards `goal` moves the tool to over `dt` seconds (semi-implicit
    /// Euler), before anything stops it.
    pub fn desired(&self, goal: DVec3, dt: f64) -> DVec3 {
        let acceleration = KP * (goal - self.position) - kd() * self.velocity;
        self.position + (self.velocity + acceleration * dt) * dt
    }

    /// Moves to `reached` after `dt` seconds: the velocity is what was actually covered, so a
    /// motion stopped by the table or an object loses its speed along the blocked direction.
    pub fn advance(&mut self, reached: DVec3, dt: f64) {
        self.velocity = (reached - self.position) / dt;
        self.position = reached;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A goal kept 5 cm ahead (a constant full action) settles at a steady speed of 1–2 cm per
    /// 50 ms control step; a goal at a fixed point is reached without overshoot.
    #[test]
    fn a_constant_command_settles_at_a_steady_speed_and_a_fixed_goal_is_reached() {
        let dt = 0.005;
        let mut servo = Servo::at_rest(DVec3::ZERO, DQuat::IDENTITY);
        let mut per_step = 0.0;
        for _ in 0..40 {
            let start = servo.position;
            let goal = start + DVec3::X * 0.05;
            for _ in 0..10 {
                servo.advance(servo.desired(goal, dt), dt);
            }
            per_step = servo.position.x - start.x;
        }
        assert!((0.01..0.02).contains(&per_step), "steady speed {per_step} m per step");
        let goal = servo.position + DVec3::X * 0.1;
        let mut furthest: f64 = 0.0;
        for _ in 0..400 {
            servo.advance(servo.desired(goal, dt), dt);
            furthest = furthest.max(servo.position.x);
        }
        assert!((servo.position.x - goal.x).abs() < 1e-3, "settled at {:?}, goal {goal:?}", servo.position);
        assert!(furthest < goal.x + 0.03, "overshot to {furthest}");
    }

    /// A goal kept 0.5 rad ahead about one axis (a constant full turn) settles at 0.1–0.2 rad per
    /// 50 ms step, as the position part settles at a third of its 5 cm.
    #[test]
    fn a_constant_turn_settles_at_a_steady_rate() {
        let dt = 0.005;
        let mut servo = Servo::at_rest(DVec3::ZERO, DQuat::IDENTITY);
        let mut per_step = 0.0;
        for _ in 0..40 {
            let start = servo.orientation;
            let goal = DQuat::from_rotation_z(0.5) * start;
            for _ in 0..10 {
                servo.turn(goal, dt);
            }
            per_step = rotation_between(start, servo.orientation).z;
        }
        assert!((0.1..0.2).contains(&per_step), "steady turn {per_step} rad per step");
    }
}
