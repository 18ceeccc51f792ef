//! Copy kernels: permute, transpose, narrow, concat, broadcast, fill, zeros. Exact.

use lfvoid::ops::layout::{broadcast_to, concat, full, narrow, permute, transpose, unpack_u8};
use lfvoid::reference::{elementwise::broadcast_map, layout as reference};
use lfvoid::{DType, Tensor};

use crate::common::{data, gpu, tensor};

#[test]
fn permutations_of_awkward_shapes() {
    let dims = [3, 1, 17, 5];
    let x = data(dims.iter().product(), 1);
    let t = tensor(&x, &dims);
    for axes in [[0, 1, 2, 3], [3, 2, 1, 0], [0, 2, 1, 3], [2, 0, 3, 1], [1, 3, 0, 2]] {
        assert_eq!(permute(&t, &axes).unwrap().to_vec_f32().unwrap(), reference::permute(&x, &dims, &axes), "{axes:?}");
    }
    assert_eq!(transpose(&t, -1, 0).unwrap().dims(), &[5, 1, 17, 3]);
}

#[test]
fn narrow_and_concat_round_trip() {
    let dims = [7, 77, 3];
    let x = data(dims.iter().product(), 2);
    let t = tensor(&x, &dims);
    for axis in 0..3 {
        let len = dims[axis];
        let cut = len / 3 + 1;
        let left = narrow(&t, axis as isize, 0, cut).unwrap();
        let right = narrow(&t, axis as isize, cut, len - cut).unwrap();
        assert_eq!(left.to_vec_f32().unwrap(), reference::narrow(&x, &dims, axis, 0, cut));
        let joined = concat(&[&left, &right], axis as isize).unwrap();
        assert_eq!(joined.dims(), &dims);
        assert_eq!(joined.to_vec_f32().unwrap(), x, "axis {axis}");
    }
    let a = data(2 * 3, 3);
    let b = data(2 * 5, 4);
    let joined = concat(&[&tensor(&a, &[2, 3]), &tensor(&b, &[2, 5])], -1).unwrap();
    assert_eq!(joined.to_vec_f32().unwrap(), reference::concat(&[(&a, &[2, 3]), (&b, &[2, 5])], 1));
}

#[test]
fn broadcast_fill_zeros_and_u32_copies() {
    let x = data(3, 5);
    let got = broadcast_to(&tensor(&x, &[3, 1]), [2, 3, 4]).unwrap();
    let target = [0.0; 24];
    let (want, _) = broadcast_map(&[(&x, &[3, 1]), (&target, &[2, 3, 4])], |v| v[0]);
    assert_eq!(got.to_vec_f32().unwrap(), want);
    assert_eq!(full(gpu(), [1000], 2.5, DType::F32).unwrap().to_vec_f32().unwrap(), vec![2.5; 1000]);
    assert_eq!(Tensor::zeros(gpu(), [17], DType::F32).unwrap().to_vec_f32().unwrap(), vec![0.0; 17]);
    let ids = Tensor::from_u32(gpu(), &[1, 2, 3, 4, 5, 6], [2, 3]).unwrap();
    assert_eq!(transpose(&ids, 0, 1).unwrap().to_vec_u32().unwrap(), vec![1, 4, 2, 5, 3, 6]);
}

#[test]
fn packed_bytes_widen_exactly() {
    // Lengths that are not multiples of the four bytes in a word or of the 256-thread workgroup,
    // a single byte, and every byte value. Widening is exact.
    for len in [1usize, 3, 5, 255, 257, 1031] {
        let bytes: Vec<u8> = (0..len).map(|i| (i * 37 + len) as u8).collect();
        let got = unpack_u8(gpu(), &bytes, [len]).unwrap().to_vec_f32().unwrap();
        assert_eq!(got, reference::unpack_u8(&bytes), "{len} bytes");
    }
    let all: Vec<u8> = (0..=255u8).collect();
    assert_eq!(unpack_u8(gpu(), &all, [4, 8, 8]).unwrap().to_vec_f32().unwrap(), reference::unpack_u8(&all));
    assert!(unpack_u8(gpu(), &all, [3, 8, 8]).is_err(), "a shape that does not fit the bytes is an error");
}
