//! Nearest upsampling and average / max pooling.

use lfvoid::ops::resample::{pool2d, upsample_nearest, Pool2dOptions, PoolKind};

use crate::common::{check, Input, SMOOTH};

#[test]
fn upsample_sums_blocks() {
    check("upsample x2", &[Input::new(&[2, 3, 3, 4], 1)], SMOOTH, |t| upsample_nearest(&t[0], 2));
    check("upsample x3", &[Input::new(&[1, 1, 2, 1], 2)], SMOOTH, |t| upsample_nearest(&t[0], 3));
}

#[test]
fn pooling_average_and_max() {
    let windows = [
        Pool2dOptions { kernel: (2, 2), stride: (2, 2), padding: (0, 0) },
        Pool2dOptions { kernel: (3, 3), stride: (2, 1), padding: (1, 1) },
        Pool2dOptions { kernel: (3, 2), stride: (1, 2), padding: (0, 1) },
    ];
    for options in windows {
        check(&format!("avg {options:?}"), &[Input::new(&[2, 3, 7, 6], 3)], SMOOTH, |t| {
            pool2d(&t[0], PoolKind::Average, &options)
        });
        // A shuffled ramp 6/252 apart: no two elements of a window within the step of each other.
        let n = 2 * 3 * 7 * 6;
        let mut values: Vec<f32> = (0..n).map(|i| -3.0 + 6.0 * ((i * 97) % n) as f32 / n as f32).collect();
        values.rotate_left(5);
        let input = Input { dims: vec![2, 3, 7, 6], values };
        check(&format!("max {options:?}"), &[input], SMOOTH, |t| pool2d(&t[0], PoolKind::Max, &options));
    }
}
