//! Every WGSL kernel against its plain-Rust reference (`lfvoid::reference`) on awkward shapes
//! (1, 3, 17, 77, 1000, non-multiples of the tiles, large K, batch 1 and 7) and on randomised
//! shapes. One module per op family; all run on whatever adapter `LFVOID_ADAPTER` picks (the
//! software adapter in CI).

mod attention;
mod attention_edit;
mod augment;
mod backward;
mod common;
mod compile;
mod conv;
mod coopmat;
mod elementwise;
mod errors;
mod half;
mod index;
mod layout;
mod matmul;
mod norm;
mod random;
mod reduce;
mod resample;
mod runtime;
mod softmax;
