//! Where things are. World frame: z up, the table top at z = 0 centred on the origin, x towards
//! the camera (the table's front edge at +x), y to the camera's right. Units are metres.

use rapier3d::glamx::DVec3;

/// Half the table's extent along x (depth) and y (width): robosuite's Wipe table, 0.5 × 0.8 m.
pub const TABLE_HALF: [f64; 2] = [0.25, 0.4];
/// Half the extent of Push's and LED's table: robosuite's Lift table, 0.8 × 0.8 m, which fills
/// `agentview`'s frame as in the paper's images.
pub const WIDE_TABLE_HALF: [f64; 2] = [0.4, 0.4];
/// Thickness of the table top.
pub const TABLE_THICKNESS: f64 = 0.05;
/// Friction coefficient of the table top (low, as robosuite's Wipe table).
pub const TABLE_FRICTION: f32 = 0.1;
/// The arm's base: 0.56 m behind the table's centre (0.31 m behind its back edge), level with the
/// table top, where robosuite mounts its Panda for every table task (`base_xpos_offset["table"]`
/// of −0.16 − length/2, with Wipe's table moved 0.15 m forward).
pub const ROBOT_BASE: DVec3 = DVec3::new(-0.56, 0.0, 0.0);

/// Where a Wipe episode starts the tool-centre point: robosuite's Panda home posture puts it about
/// 0.45 m in front of the base and 17–20 cm above the table; each episode jitters it within
/// these bounds (lower, upper corner), metres.
pub const START_BOX: (DVec3, DVec3) = (DVec3::new(-0.15, -0.05, 0.15), DVec3::new(-0.07, 0.05, 0.2));
/// Where a Push or LED episode starts the fingertips: over the middle of the table, 8–12 cm above
/// it, where the paper's `agentview` images show the gripper (large at the top centre, the
/// fingertips at about 0.35 of the image's height, the cube just below them).
pub const GRIPPER_START_BOX: (DVec3, DVec3) = (DVec3::new(-0.11, -0.03, 0.08), DVec3::new(-0.05, 0.03, 0.12));

/// The box the tool-centre point is commanded in: as wide as the arm's reach rather than the
/// table, from 10 cm below the table top (the compliance stops the tool on the table, so a command
/// below it presses; beside the table the tool may go lower than its top) to 45 cm above it.
/// Corners of it lie out of reach: there the arm stretches to its joint limits.
pub const WORKSPACE: (DVec3, DVec3) = (DVec3::new(-0.35, -0.55, -0.1), DVec3::new(0.4, 0.55, 0.45));

/// A box the arm reaches to within 5 mm with every joint clear of its limits: from 7 cm in front
/// of the table's back edge (nearer the base the elbow folds to its limit) to 13 cm short of its
/// front edge (0.68 m from the base), 30 cm either side of its centre line, up to 30 cm above it.
/// Task objects, markers and starts lie in or near it.
pub const REACH_BOX: (DVec3, DVec3) = (DVec3::new(-0.18, -0.3, 0.0), DVec3::new(0.12, 0.3, 0.3));

/// `p` moved to the nearest point of the workspace.
pub fn clamp_to_workspace(p: DVec3) -> DVec3 {
    p.clamp(WORKSPACE.0, WORKSPACE.1)
}
