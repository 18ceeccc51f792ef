//! Damped least-squares inverse kinematics for the tool frame: position and a fixed orientation,
//! with a null-space pull towards the home posture so the redundant seventh joint stays put.

use rapier3d::glamx::{DMat3, DMat4, DQuat, DVec3};

use super::servo::rotation_between;

use super::linalg::solve_spd6;
use super::panda::{self, JOINTS};

/// Damping λ of the least-squares step; larger is steadier near singularities, slower elsewhere.
const DAMPING: f64 = 0.05;
/// Weight of the orientation error against the position error (metres per radian): equal, as
/// robosuite's OSC_POSE drives both parts of the pose with one gain, so the hand follows the
/// servo's orientation as closely as its position (about 1 mrad behind under random pose actions;
/// a weight of 0.3 left it 6 mrad behind on average and up to 70 mrad).
const ORIENTATION_WEIGHT: f64 = 1.0;
/// Gain of the null-space pull towards [`panda::HOME`] per iteration.
const POSTURE_GAIN: f64 = 0.1;
/// Largest change of one joint in one iteration, radians.
const MAX_JOINT_STEP: f64 = 0.15;

/// Where the tool frame should be: a position and an orientation, both in world coordinates.
#[derive(Clone, Copy, Debug)]
pub struct ToolTarget {
    /// Tool-centre-point position, metres.
    pub position: DVec3,
    /// Tool-frame orientation.
    pub rotation: DMat3,
}

/// Runs `iterations` damped least-squares steps from `q`, where `tool` maps the flange frame to
/// the tool frame, and returns the world poses of the chain's frames at the final `q`.
pub fn solve(
    q: &mut [f64; JOINTS],
    base: DMat4,
    tool: DMat4,
    target: &ToolTarget,
    iterations: usize,
) -> [DMat4; JOINTS + 1] {
    let mut frames = panda::forward(base, q);
    for _ in 0..iterations {
        let tcp = frames[JOINTS] * tool;
        let p = tcp.w_axis.truncate();
        let rotation = DMat3::from_mat4(tcp);
        let e_pos = target.position - p;
        let e_rot = rotation_error(target.rotation, rotation) * ORIENTATION_WEIGHT;
        let err = [e_pos.x, e_pos.y, e_pos.z, e_rot.x, e_rot.y, e_rot.z];

        let jac = jacobian(&frames, p);
        let mut a = [[0.0f64; 6]; 6];
        for (i, row) in a.iter_mut().enumerate() {
            for (j, cell) in row.iter_mut().enumerate() {
                *cell = (0..JOINTS).map(|k| jac[k][i] * jac[k][j]).sum::<f64>();
            }
            row[i] += DAMPING * DAMPING;
        }
        let y = solve_spd6(&a, &err);
        let posture: [f64; JOINTS] = std::array::from_fn(|k| POSTURE_GAIN * (panda::HOME[k] - q[k]));
        let j_posture: [f64; 6] = std::array::from_fn(|i| (0..JOINTS).map(|k| jac[k][i] * posture[k]).sum());
        let v = solve_spd6(&a, &j_posture);
        for k in 0..JOINTS {
            let task: f64 = (0..6).map(|i| jac[k][i] * y[i]).sum();
            let null: f64 = posture[k] - (0..6).map(|i| jac[k][i] * v[i]).sum::<f64>();
            q[k] += (task + null).clamp(-MAX_JOINT_STEP, MAX_JOINT_STEP);
        }
        panda::clamp_to_limits(q);
        frames = panda::forward(base, q);
    }
    frames
}

/// Columns of the geometric Jacobian (linear then weighted angular rows) for a tool point `p`.
fn jacobian(frames: &[DMat4; JOINTS + 1], p: DVec3) -> [[f64; 6]; JOINTS] {
    std::array::from_fn(|k| {
        let axis = frames[k].z_axis.truncate();
        let origin = frames[k].w_axis.truncate();
        let v = axis.cross(p - origin);
        let w = axis * ORIENTATION_WEIGHT;
        [v.x, v.y, v.z, w.x, w.y, w.z]
    })
}

/// The rotation vector (axis × angle, world frame) that turns `current` into `target`.
fn rotation_error(target: DMat3, current: DMat3) -> DVec3 {
    rotation_between(DQuat::from_mat3(&current), DQuat::from_mat3(&target))
}
