//! Goal generation as jobs on files: invert source observations, edit them into goal images, and
//! make a task's whole goal set from the paper's presets, resumably.

pub mod attn_maps;
pub mod batch;
pub mod edit;
pub mod instruct;
pub mod invert;
pub mod manifest;
pub mod presets;
