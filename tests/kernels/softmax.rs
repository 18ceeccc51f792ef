//! Softmax and log-softmax along the last axis, including huge logits, in both kernel forms.

use lfvoid::gpu::{KernelForm, Reductions};
use lfvoid::ops::softmax::{log_softmax, softmax};
use lfvoid::reference::reduce::softmax as reference;
use lfvoid::Gpu;

use crate::common::{assert_close, data, forms, tensor_on};

/// exp's relative error (a few ulp) on probabilities <= 1: 1e-6 absolute; log-softmax values
/// are O(log L), 1e-5.
#[test]
fn rows_of_awkward_lengths() {
    // Rows up to 128 take the one-thread-per-row kernel (more rows than one workgroup's 64 among
    // them), longer ones a workgroup per row.
    let shapes = [(1, 1), (3, 17), (7, 77), (1000, 77), (65, 128), (3, 129), (2, 1000), (1, 4096), (77, 4096)];
    for (gpu, (rows, len)) in forms().iter().flat_map(|gpu| shapes.map(|shape| (gpu, shape))) {
        let x: Vec<f32> = data(rows * len, len as u64).iter().map(|v| v * 8.0).collect();
        let t = tensor_on(gpu, &x, &[rows, len]);
        let form = gpu.kernel_form().name();
        assert_close(
            &format!("softmax {rows}x{len} ({form})"),
            &softmax(&t).unwrap().to_vec_f32().unwrap(),
            &reference(&x, len, false),
            0.0,
            1e-6,
        );
        assert_close(
            &format!("log_softmax {rows}x{len} ({form})"),
            &log_softmax(&t).unwrap().to_vec_f32().unwrap(),
            &reference(&x, len, true),
            0.0,
            1e-5,
        );
    }
}

#[test]
fn large_logits_do_not_overflow() {
    let x = [1e30f32, 1e30, -1e30, 0.0, 88.0, 89.0, 1000.0, -1000.0];
    for gpu in forms() {
        let got = softmax(&tensor_on(&gpu, &x, &[2, 4])).unwrap().to_vec_f32().unwrap();
        assert!(got.iter().all(|v| v.is_finite()), "{got:?}");
        assert_close(&format!("huge logits ({})", gpu.kernel_form().name()), &got, &reference(&x, 4, false), 0.0, 1e-6);
    }
}

/// The kernel tests run both forms so that both reductions are checked: where the device has
/// `SUBGROUP` the tiled form's are the subgroup kernels and the portable form's the
/// workgroup-memory tree.
#[test]
fn the_tiled_form_reduces_in_subgroups_where_the_device_can() {
    // A private context, so the kernels counted are this test's.
    let gpu = Gpu::from_env().unwrap();
    let x = data(3 * 300, 3);
    for form in [KernelForm::Portable, KernelForm::Tiled] {
        softmax(&tensor_on(&gpu.with_kernel_form(form), &x, &[3, 300])).unwrap().to_vec_f32().unwrap();
    }
    let ran = |reductions| {
        gpu.dispatches_by_kernel()
            .iter()
            .any(|(kernel, _)| kernel.entry == "softmax_rows" && kernel.reductions == reductions)
    };
    assert!(ran(Reductions::Workgroup));
    if gpu.features().contains(wgpu::Features::SUBGROUP) {
        assert!(ran(Reductions::Subgroup));
    } else {
        eprintln!("skipping subgroup reductions: the adapter has no SUBGROUP");
        assert_eq!(gpu.with_kernel_form(KernelForm::Tiled).reductions(), Reductions::Workgroup);
    }
}
