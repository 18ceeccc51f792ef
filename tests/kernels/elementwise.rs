//! Unary, binary (broadcasting), comparison and `where` kernels.

use lfvoid::ops::elementwise::{binary, compare, unary, where_, BinaryOp, CompareOp, UnaryOp};
use lfvoid::ops::Activation;
use lfvoid::reference::elementwise as reference;

use crate::common::{assert_close, data, tensor};

/// exp/log/pow and friends: the GPU's transcendentals are accurate to a few ulp (relative 2e-6
/// leaves room for 16 ulp); GELU's erf approximation adds 1.5e-7 absolute.
const TRANSCENDENTAL_RTOL: f32 = 2e-6;
const ERF_ATOL: f32 = 5e-7;

#[test]
fn unary_ops_match_reference_on_odd_sizes() {
    let ops = [
        UnaryOp::Neg,
        UnaryOp::Exp,
        UnaryOp::Abs,
        UnaryOp::Square,
        UnaryOp::Sin,
        UnaryOp::Cos,
        UnaryOp::Clamp { min: -0.3, max: 0.6 },
        UnaryOp::LeakyRelu(0.2),
        UnaryOp::Affine { mul: 3.0, add: -1.0 },
    ];
    for n in [1, 3, 17, 77, 1000, 70_001] {
        let x = data(n, n as u64);
        let t = tensor(&x, &[n]);
        for op in ops.into_iter().chain(Activation::ALL.map(UnaryOp::Activation)) {
            let want: Vec<f32> = x.iter().map(|&v| reference::unary(op, v)).collect();
            assert_close(
                &format!("{op:?} n={n}"),
                &unary(&t, op).unwrap().to_vec_f32().unwrap(),
                &want,
                TRANSCENDENTAL_RTOL,
                ERF_ATOL,
            );
        }
    }
}

#[test]
fn positive_domain_ops_match_reference() {
    let x: Vec<f32> = data(1000, 9).iter().map(|v| v.abs() * 10.0 + 1e-3).collect();
    let t = tensor(&x, &[10, 100]);
    for op in [UnaryOp::Log, UnaryOp::Sqrt, UnaryOp::Rsqrt, UnaryOp::Recip, UnaryOp::Pow(1.7), UnaryOp::Pow(-0.5)] {
        let want: Vec<f32> = x.iter().map(|&v| reference::unary(op, v)).collect();
        assert_close(
            &format!("{op:?}"),
            &unary(&t, op).unwrap().to_vec_f32().unwrap(),
            &want,
            TRANSCENDENTAL_RTOL,
            0.0,
        );
    }
}

#[test]
fn activations_are_stable_at_extremes() {
    let x = [-1e4f32, -90.0, -20.0, 0.0, 20.0, 90.0, 1e4];
    let t = tensor(&x, &[7]);
    for activation in Activation::ALL {
        let got = unary(&t, UnaryOp::Activation(activation)).unwrap().to_vec_f32().unwrap();
        assert!(got.iter().all(|v| v.is_finite()), "{activation:?} gave {got:?}");
        let want: Vec<f32> = x.iter().map(|&v| reference::activate(activation, v)).collect();
        assert_close(&format!("{activation:?}"), &got, &want, 1e-6, 1e-6);
    }
}

#[test]
fn binary_ops_broadcast_like_numpy() {
    let cases: [(&[usize], &[usize]); 6] = [
        (&[1], &[1]),
        (&[17], &[17]),
        (&[7, 1, 5], &[3, 1]),
        (&[2, 3, 77], &[77]),
        (&[1, 1000], &[3, 1]),
        (&[4, 1, 3, 1], &[1, 5, 1, 6]),
    ];
    for (i, (da, db)) in cases.into_iter().enumerate() {
        let a = data(da.iter().product(), 100 + i as u64);
        let b: Vec<f32> = data(db.iter().product(), 200 + i as u64).iter().map(|v| v + 2.0).collect();
        let (ta, tb) = (tensor(&a, da), tensor(&b, db));
        for op in [BinaryOp::Add, BinaryOp::Sub, BinaryOp::Mul, BinaryOp::Div, BinaryOp::Maximum, BinaryOp::Minimum] {
            let (want, dims) =
                reference::broadcast_map(&[(&a, da), (&b, db)], |v| reference::binary_op(op, v[0], v[1]));
            let got = binary(&ta, &tb, op).unwrap();
            assert_eq!(got.dims(), dims.as_slice(), "{op:?} {da:?} {db:?}");
            assert_close(&format!("{op:?} {da:?} {db:?}"), &got.to_vec_f32().unwrap(), &want, 1e-6, 0.0);
        }
        let positive: Vec<f32> = a.iter().map(|v| v.abs() + 0.1).collect();
        let (want, _) = reference::broadcast_map(&[(&positive, da), (&b, db)], |v| v[0].powf(v[1]));
        let got = binary(&tensor(&positive, da), &tb, BinaryOp::Pow).unwrap().to_vec_f32().unwrap();
        assert_close("pow", &got, &want, TRANSCENDENTAL_RTOL, 0.0);
    }
}

#[test]
fn comparisons_and_where_select_exactly() {
    let a: Vec<f32> = (0..60).map(|i| (i % 7) as f32).collect();
    let b: Vec<f32> = (0..5).map(|i| i as f32 + 1.0).collect();
    let (ta, tb) = (tensor(&a, &[12, 5]), tensor(&b, &[5]));
    for op in [CompareOp::Eq, CompareOp::Ne, CompareOp::Lt, CompareOp::Le, CompareOp::Gt, CompareOp::Ge] {
        let (want, _) =
            reference::broadcast_map(&[(&a, &[12, 5]), (&b, &[5])], |v| reference::compare_op(op, v[0], v[1]));
        assert_eq!(compare(&ta, &tb, op).unwrap().to_vec_f32().unwrap(), want, "{op:?}");
    }
    let condition = compare(&ta, &tb, CompareOp::Gt).unwrap();
    let on_false = tensor(&[-1.0], &[1]);
    let got = where_(&condition, &ta, &on_false).unwrap().to_vec_f32().unwrap();
    let want: Vec<f32> = a.iter().enumerate().map(|(i, &v)| if v > b[i % 5] { v } else { -1.0 }).collect();
    assert_eq!(got, want);
}

#[test]
fn grids_past_65535_workgroups_cover_every_element() {
    // 20M elements need 78,125 workgroups of 256: the grid splits into two dimensions.
    let n = 20_000_000;
    let x: Vec<f32> = (0..n).map(|i| (i % 1013) as f32).collect();
    let got = unary(&tensor(&x, &[n]), UnaryOp::Affine { mul: 2.0, add: 1.0 }).unwrap().to_vec_f32().unwrap();
    let wrong = got.iter().enumerate().find(|(i, &v)| v != x[*i] * 2.0 + 1.0);
    assert!(wrong.is_none(), "first wrong element: {wrong:?}");
}

/// The gated activation against its twin: rows of odd halves, one row, a half of 1 and a
/// 70,001-element output (past one grid row of workgroups), for every activation.
#[test]
fn gated_activation_matches_reference() {
    use lfvoid::ops::gated::gated_activation;
    for (rows, half) in [(1, 1), (3, 5), (1, 77), (7, 10_001)] {
        let h = data(rows * 2 * half, (rows + half) as u64);
        let t = tensor(&h, &[rows, 2 * half]);
        for activation in Activation::ALL {
            let got = gated_activation(&t, activation).unwrap();
            assert_eq!(got.dims(), &[rows, half]);
            let want = reference::gated(&h, half, activation);
            let what = format!("gated {activation:?} rows={rows} half={half}");
            assert_close(&what, &got.to_vec_f32().unwrap(), &want, TRANSCENDENTAL_RTOL, ERF_ATOL);
        }
    }
    let odd = tensor(&data(6, 1), &[2, 3]);
    let error = gated_activation(&odd, Activation::GeluErf).unwrap_err().to_string();
    assert!(error.contains("even width"), "{error}");
}
