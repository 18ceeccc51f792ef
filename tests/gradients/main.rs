//! Finite-difference gradient checks for every differentiable op, on random and awkward shapes,
//! plus composite checks through a small attention block and a small conv net, and the
//! behaviour of the graph itself (accumulation, no_grad, detach, consumed graphs, typed errors).
//! Each check runs its forward in f32 on the adapter `LFVOID_ADAPTER` picks.

mod attention;
mod checkpoint;
mod common;
mod composite;
mod conv;
mod elementwise;
mod engine;
mod matmul;
mod norm;
mod resample;
mod row_blocks;
mod shapes;
