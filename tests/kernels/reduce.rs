//! Reductions along every axis, both kernel paths (rows and strided), in both kernel forms (the
//! tiled form reduces rows with subgroup operations where the adapter has them).

use lfvoid::ops::reduce::{argmax, reduce, ReduceOp};
use lfvoid::reference::reduce as reference;

use crate::common::{assert_close, data, forms, tensor, tensor_on};

/// Sums of up to 10^5 values in [-1, 1] in f32 (tree order) against f64: 1e-5 relative to the
/// reduced length covers the growth; max/min are exact.
fn tolerance(op: ReduceOp, len: usize) -> f32 {
    match op {
        ReduceOp::Max | ReduceOp::Min => 0.0,
        _ => 1e-6 * (len as f32).sqrt().max(1.0) * 4.0,
    }
}

#[test]
fn every_axis_of_awkward_shapes() {
    let ops = [
        ReduceOp::Sum,
        ReduceOp::Mean,
        ReduceOp::Max,
        ReduceOp::Min,
        ReduceOp::Variance { correction: 0.0 },
        ReduceOp::Variance { correction: 1.0 },
    ];
    let shapes: [&[usize]; 6] = [&[1], &[3, 17], &[7, 1, 5], &[2, 77, 3], &[1000, 3], &[4, 100_000]];
    for (gpu, dims) in forms().iter().flat_map(|gpu| shapes.map(|dims| (gpu, dims))) {
        let x = data(dims.iter().product(), dims.len() as u64 * 13 + dims[0] as u64);
        let t = tensor_on(gpu, &x, dims);
        for axis in 0..dims.len() {
            for op in ops {
                if matches!(op, ReduceOp::Variance { correction } if correction >= dims[axis] as f32) {
                    continue;
                }
                let got = reduce(&t, op, axis as isize, false).unwrap();
                let mut want_dims = dims.to_vec();
                want_dims.remove(axis);
                assert_eq!(got.dims(), want_dims.as_slice());
                let want = reference::reduce(&x, dims, axis, op);
                assert_close(
                    &format!("{op:?} {dims:?} axis {axis} ({})", gpu.kernel_form().name()),
                    &got.to_vec_f32().unwrap(),
                    &want,
                    0.0,
                    tolerance(op, dims[axis]),
                );
            }
            let got = argmax(&t, axis as isize, true).unwrap();
            assert_eq!(got.to_vec_u32().unwrap(), reference::argmax(&x, dims, axis), "argmax {dims:?} axis {axis}");
        }
    }
}

#[test]
fn argmax_takes_the_first_of_ties() {
    let x = [1.0, 5.0, 5.0, 2.0, 5.0, 0.0];
    assert_eq!(argmax(&tensor(&x, &[1, 6]), -1, false).unwrap().to_vec_u32().unwrap(), vec![1]);
    let long: Vec<f32> = (0..1000).map(|i| if i % 300 == 7 { 9.0 } else { 0.0 }).collect();
    assert_eq!(argmax(&tensor(&long, &[1000]), 0, false).unwrap().to_vec_u32().unwrap(), vec![7]);
}

#[test]
fn keep_dim_and_negative_axes() {
    let t = tensor(&data(2 * 3 * 4, 5), &[2, 3, 4]);
    assert_eq!(t.sum(-2, true).unwrap().dims(), &[2, 1, 4]);
    assert_eq!(t.mean(0, false).unwrap().dims(), &[3, 4]);
    assert_eq!(t.sum_all().unwrap().dims(), &[] as &[usize]);
}
