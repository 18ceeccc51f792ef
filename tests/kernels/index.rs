//! Embedding, index-select along any axis, one-hot. Exact.

use lfvoid::ops::index::{embedding, index_select, one_hot};
use lfvoid::reference::index as reference;
use lfvoid::Tensor;

use crate::common::{data, gpu, tensor};

#[test]
fn gathers_along_every_axis() {
    let dims = [5, 77, 3];
    let x = data(dims.iter().product(), 1);
    let t = tensor(&x, &dims);
    for axis in 0..3 {
        let ids: Vec<u32> = (0..9).map(|i| (i * 7 % dims[axis]) as u32).collect();
        let got = index_select(&t, axis as isize, &Tensor::from_u32(gpu(), &ids, [9]).unwrap()).unwrap();
        let outer: usize = dims[..axis].iter().product();
        let inner: usize = dims[axis + 1..].iter().product();
        assert_eq!(
            got.to_vec_f32().unwrap(),
            reference::index_select(&x, outer, dims[axis], inner, &ids),
            "axis {axis}"
        );
    }
}

#[test]
fn embedding_rows_and_bad_ids() {
    let (vocab, width) = (1000, 17);
    let table = data(vocab * width, 2);
    let ids = [49u32, 0, 999, 3, 3, 1000];
    let got = embedding(&tensor(&table, &[vocab, width]), &Tensor::from_u32(gpu(), &ids, [2, 3]).unwrap()).unwrap();
    assert_eq!(got.dims(), &[2, 3, width]);
    let values = got.to_vec_f32().unwrap();
    assert_eq!(&values[..5 * width], &reference::index_select(&table, 1, vocab, width, &ids[..5])[..]);
    assert!(values[5 * width..].iter().all(|v| v.is_nan()), "an id past the table gives NaN");
}

#[test]
fn one_hot_rows() {
    let ids = [0u32, 4, 2, 7];
    let got = one_hot(&Tensor::from_u32(gpu(), &ids, [4]).unwrap(), 5).unwrap();
    assert_eq!(got.to_vec_f32().unwrap(), reference::one_hot(&ids, 5));
}
