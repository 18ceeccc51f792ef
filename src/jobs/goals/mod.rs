//! `lfvoid goals`: a task's whole goal set from a folder of source observations with the paper's
//! presets, resumably, by the paper's method or by its InstructPix2Pix baseline.

pub mod baseline;
pub mod batch;
pub mod manifest;
pub mod presets;
