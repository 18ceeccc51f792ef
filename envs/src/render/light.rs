//! The key light: one directional light from the front left and above, with ambient fill, and
//! the orthographic view it casts shadows from.

use rapier3d::glamx::glam::camera::rh::{proj::directx::orthographic, view::look_at_mat4};
use rapier3d::glamx::{Mat4, Vec3};

/// Unit vector towards the light: high above the table, a little in front of it and to the left,
/// so shadows fall just behind and under what casts them (the arm's away from the table, a
/// hovering hand's right beneath it), never as a patch detached from its caster.
pub const DIRECTION: [f32; 3] = [0.35, -0.2, 0.915];
/// Ambient strength (the light every surface gets, shadowed or not).
pub const AMBIENT: f32 = 0.4;
/// Diffuse (Lambert) strength of the key light.
pub const DIFFUSE: f32 = 0.65;
/// Shadow-map texels per image pixel along each side: 1, so the shadow pass fills no more pixels
/// than the colour pass (its cost on the software rasteriser); the sampler's 2×2 filter softens
/// the edges.
pub const SHADOW_TEXELS_PER_PIXEL: u32 = 1;
/// Half the side of the square the shadow map covers, metres: the table, the arm and the floor
/// around them.
const HALF_EXTENT: f32 = 0.85;
/// Where the light's view is centred, metres (above the table's centre).
const CENTRE: Vec3 = Vec3::new(-0.1, 0.0, 0.0);
/// Distance of the light's eye from the centre, metres, and its depth range.
const DISTANCE: f32 = 2.5;
const FAR: f32 = 5.0;

/// World to the light's clip space (depth 0..1).
pub fn view_projection() -> Mat4 {
    let towards = Vec3::from(DIRECTION).normalize();
    let eye = CENTRE + towards * DISTANCE;
    let projection = orthographic(-HALF_EXTENT, HALF_EXTENT, -HALF_EXTENT, HALF_EXTENT, 0.1, FAR);
    projection * look_at_mat4(eye, CENTRE, Vec3::Z)
}
