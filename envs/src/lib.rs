//! lfvoid-envs: the tabletop tasks (Push, Wipe, LED) that lfvoid's agent learns in, simulated on
//! rapier3d and rendered off-screen with wgpu, vectorised over many environments.
