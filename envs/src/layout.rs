//! Where things are. World frame: z up, the table top at z = 0 centred on the origin, x towards
//! the camera (the table's front edge at +x), y to the camera's right. Units are metres.

use rapier3d::glamx::DVec3;

use crate::arm::ToolKind;

/// Half the table's extent along x (depth) and y (width): robosuite's Wipe table, 0.5 × 0.8 m.
pub const TABLE_HALF: [f64; 2] = [0.25, 0.4];
/// Thickness of the table top.
pub const TABLE_THICKNESS: f64 = 0.05;
/// Friction coefficient of the table top (low, as robosuite's Wipe table).
pub const TABLE_FRICTION: f32 = 0.1;
/// The arm's base: behind the table's back edge, level with the table top.
pub const ROBOT_BASE: DVec3 = DVec3::new(-0.46, 0.0, 0.0);

/// The box the tool-centre point is kept in: x and y inside the table (with a margin the arm can
/// reach), z from just above the table (or slightly into it for the pad, so it can press) to
/// 0.3 m above it.
pub fn workspace(tool: ToolKind) -> (DVec3, DVec3) {
    let floor = match tool {
        ToolKind::Gripper => 0.005,
        ToolKind::Pad => -0.008,
    };
    (DVec3::new(-0.15, -0.32, floor), DVec3::new(0.2, 0.32, 0.3))
}

/// `p` moved to the nearest point of the tool's workspace.
pub fn clamp_to_workspace(p: DVec3, tool: ToolKind) -> DVec3 {
    let (lo, hi) = workspace(tool);
    p.clamp(lo, hi)
}
