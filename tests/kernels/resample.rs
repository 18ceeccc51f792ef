//! Nearest upsampling (exact) and pooling.

use lfvoid::ops::resample::{pool2d, upsample_nearest, Pool2dOptions, PoolKind};
use lfvoid::reference::resample as reference;

use crate::common::{assert_close, data, tensor};

#[test]
fn upsampling_repeats_pixels() {
    for (n, c, h, w, f) in [(1, 1, 1, 1, 2), (7, 3, 5, 17, 2), (1, 4, 8, 8, 3)] {
        let x = data(n * c * h * w, h as u64);
        let got = upsample_nearest(&tensor(&x, &[n, c, h, w]), f).unwrap();
        assert_eq!(got.dims(), &[n, c, h * f, w * f]);
        assert_eq!(got.to_vec_f32().unwrap(), reference::upsample_nearest(&x, n * c, h, w, f));
    }
}

#[test]
fn pooling_windows() {
    let cases =
        [((1, 1), (1, 1), (0, 0)), ((2, 2), (2, 2), (0, 0)), ((3, 3), (2, 2), (1, 1)), ((3, 2), (1, 2), (1, 0))];
    for (kernel, stride, padding) in cases {
        let (n, c, h, w) = (7, 3, 9, 17);
        let x = data(n * c * h * w, kernel.0 as u64);
        let options = Pool2dOptions { kernel, stride, padding };
        for kind in [PoolKind::Average, PoolKind::Max] {
            let got = pool2d(&tensor(&x, &[n, c, h, w]), kind, &options).unwrap();
            let (want, (ho, wo)) = reference::pool2d(&x, n * c, h, w, kind, &options);
            assert_eq!(got.dims(), &[n, c, ho, wo]);
            assert_close(&format!("{kind:?} {options:?}"), &got.to_vec_f32().unwrap(), &want, 1e-6, 1e-7);
        }
    }
}
