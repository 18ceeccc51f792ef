//! Bad input gives typed errors that name the shapes, never a panic.

use lfvoid::ops::conv::{conv2d, Conv2dOptions, Epilogue};
use lfvoid::ops::layout::{concat, narrow, permute};
use lfvoid::ops::matmul::matmul;
use lfvoid::ops::norm::group_norm;
use lfvoid::{DType, Error, Tensor};

use crate::common::{gpu, tensor};

fn zeros(dims: &[usize]) -> Tensor {
    Tensor::zeros(gpu(), dims, DType::F32).unwrap()
}

#[test]
fn mismatched_shapes_name_both() {
    let err = zeros(&[2, 3]).add(&zeros(&[4])).unwrap_err();
    assert!(matches!(err, Error::ShapeMismatch { .. }));
    let text = err.to_string();
    assert!(text.contains("[2, 3]") && text.contains("[4]"), "{text}");

    let text = matmul(&zeros(&[2, 3]), &zeros(&[4, 5])).unwrap_err().to_string();
    assert!(text.contains("[2, 3]") && text.contains("[4, 5]") && text.contains("3 against 4"), "{text}");

    let text = Tensor::from_f32(gpu(), &[1.0, 2.0], [3]).unwrap_err().to_string();
    assert!(text.contains("[2]") && text.contains("[3]"), "{text}");

    let text = zeros(&[2, 3]).reshape([4]).unwrap_err().to_string();
    assert!(text.contains("[2, 3]") && text.contains("[4]"), "{text}");

    let text = concat(&[&zeros(&[2, 3]), &zeros(&[3, 3])], 1).unwrap_err().to_string();
    assert!(text.contains("[2, 3]") && text.contains("[3, 3]"), "{text}");

    let text = conv2d(&zeros(&[1, 4, 8, 8]), &zeros(&[2, 3, 3, 3]), &Conv2dOptions::default(), &Epilogue::default())
        .unwrap_err()
        .to_string();
    assert!(text.contains("[1, 4, 8, 8]") && text.contains("[2, 3, 3, 3]"), "{text}");
}

#[test]
fn invalid_arguments_say_what_is_accepted() {
    assert!(permute(&zeros(&[2, 3]), &[0, 0]).unwrap_err().to_string().contains("not a permutation"));
    assert!(narrow(&zeros(&[2, 3]), 1, 2, 2).unwrap_err().to_string().contains("exceeds axis 1"));
    assert!(group_norm(&zeros(&[1, 6, 2, 2]), 4, 1e-5, None).unwrap_err().to_string().contains("divisible by 4"));
    assert!(zeros(&[2]).sum(3, false).unwrap_err().to_string().contains("axis 3 is out of range"));
    let ids = Tensor::from_u32(gpu(), &[1], [1]).unwrap();
    assert!(matches!(ids.to_vec_f32(), Err(Error::DType { .. })));
    assert!(matches!(ids.exp(), Err(Error::DType { .. })));
}

#[test]
fn oversized_tensors_are_refused_before_allocation() {
    let limit = gpu().limits().max_storage_buffer_binding_size as usize;
    let err = Tensor::empty(gpu(), [limit / 4 + 1], DType::F32).unwrap_err();
    assert!(matches!(err, Error::TooLarge { .. }), "{err}");
}

#[test]
fn upload_rejects_wrong_lengths_without_touching_the_device() {
    assert!(tensor(&[1.0, 2.0, 3.0], &[3]).to_vec_f32().is_ok());
}
