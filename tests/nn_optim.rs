//! Optimisers: Adam and AdamW against PyTorch (fixtures from tools/reference/make_optim_golden.py),
//! SGD with momentum against its formula, learning-rate schedules and global-norm clipping.

use std::sync::OnceLock;

use lfvoid::autograd::Gradients;
use lfvoid::nn::{
    clip_grad_norm, init, Adam, AdamConfig, LrSchedule, Optimizer, ParamStore, Sgd, SgdConfig, WeightSource,
};
use lfvoid::{Gpu, Tensor};

fn gpu() -> &'static Gpu {
    static GPU: OnceLock<Gpu> = OnceLock::new();
    GPU.get_or_init(|| Gpu::from_env().expect("a GPU or the software adapter"))
}

fn floats(value: &serde_json::Value) -> Vec<f32> {
    value.as_array().expect("array").iter().map(|v| v.as_f64().expect("number") as f32).collect()
}

/// A store holding one parameter `w` with `values`.
fn store_with(values: &[f32], dims: &[usize]) -> (ParamStore, Tensor) {
    let mut store = ParamStore::new(gpu(), 0, init::drq_v2);
    let param = store.tensor("w", dims).unwrap();
    store.write("w", values).unwrap();
    (store, param)
}

fn grads_for(param: &Tensor, values: &[f32]) -> Gradients {
    let mut grads = Gradients::default();
    grads.insert(param, Tensor::from_f32(gpu(), values, param.dims()).unwrap());
    grads
}

#[test]
fn adam_and_adamw_match_pytorch() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/optim/adam.json")).unwrap();
    let fixture: serde_json::Value = serde_json::from_str(&text).unwrap();
    let dims: Vec<usize> = fixture["shape"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as usize).collect();
    for (name, config) in
        [("adam", AdamConfig { weight_decay: 0.1, ..AdamConfig::adam(1e-2) }), ("adamw", AdamConfig::adamw(1e-2, 0.1))]
    {
        let case = &fixture[name];
        let (store, param) = store_with(&floats(&fixture["initial"]), &dims);
        let mut optimizer = Adam::new(config);
        for (step, (grad, want)) in
            case["grads"].as_array().unwrap().iter().zip(case["after_steps"].as_array().unwrap()).enumerate()
        {
            optimizer.step(&store, &grads_for(&param, &floats(grad))).unwrap();
            let got = param.to_vec_f32().unwrap();
            // Same f32 formula as PyTorch's single-tensor step; only sqrt and division may round
            // differently, a few ulps of parameters of order one: 1e-6 is about 8 ulps at 1.
            let worst = got.iter().zip(floats(want)).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
            println!("{name} step {}: max |ours - torch| = {worst:e}", step + 1);
            assert!(worst <= 1e-6, "{name} step {}: max difference {worst} from PyTorch", step + 1);
        }
    }
}

#[test]
fn sgd_with_momentum_follows_its_formula() {
    let (store, param) = store_with(&[1.0, -2.0], &[2]);
    let config = SgdConfig { lr: LrSchedule::Constant(0.5), momentum: 0.9, dampening: 0.0, weight_decay: 0.0 };
    let mut optimizer = Sgd::new(config);
    optimizer.step(&store, &grads_for(&param, &[1.0, 2.0])).unwrap();
    assert_eq!(param.to_vec_f32().unwrap(), vec![0.5, -3.0], "first step: p - lr g");
    optimizer.step(&store, &grads_for(&param, &[1.0, 2.0])).unwrap();
    // buffer = 0.9 * g + g = 1.9 g; p -= 0.5 * 1.9 g.
    let got = param.to_vec_f32().unwrap();
    assert!((got[0] - (0.5 - 0.95)).abs() < 1e-6 && (got[1] - (-3.0 - 1.9)).abs() < 1e-6, "{got:?}");
}

#[test]
fn schedules() {
    assert_eq!(LrSchedule::Constant(0.1).at(1000), 0.1);
    let linear = LrSchedule::Linear { start: 1.0, end: 0.0, steps: 4 };
    assert_eq!([0, 2, 4, 9].map(|s| linear.at(s)), [1.0, 0.5, 0.0, 0.0]);
    let cosine = LrSchedule::WarmupCosine { peak: 1.0, floor: 0.1, warmup: 2, total: 12 };
    assert_eq!([cosine.at(0), cosine.at(1)], [0.5, 1.0], "linear warm-up");
    assert!(
        (cosine.at(2) - 1.0).abs() < 1e-6 && (cosine.at(7) - 0.55).abs() < 1e-6 && (cosine.at(12) - 0.1).abs() < 1e-6
    );
    assert!((cosine.at(100) - 0.1).abs() < 1e-6, "floor after the end");
}

#[test]
fn clipping_scales_to_the_global_norm() {
    let mut store = ParamStore::new(gpu(), 0, init::drq_v2);
    let a = store.tensor("a", &[2]).unwrap();
    let b = store.tensor("b", &[1]).unwrap();
    let mut grads = Gradients::default();
    grads.insert(&a, Tensor::from_f32(gpu(), &[3.0, 0.0], [2]).unwrap());
    grads.insert(&b, Tensor::from_f32(gpu(), &[4.0], [1]).unwrap());
    let norm = clip_grad_norm(&mut grads, &store, 1.0).unwrap().to_scalar().unwrap();
    assert!((norm - 5.0).abs() < 1e-6, "norm {norm}");
    let clipped = [grads.get(&a).unwrap().to_vec_f32().unwrap(), grads.get(&b).unwrap().to_vec_f32().unwrap()].concat();
    for (got, want) in clipped.iter().zip([0.6, 0.0, 0.8]) {
        assert!((got - want).abs() < 1e-6, "{clipped:?}");
    }
    let norm = clip_grad_norm(&mut grads, &store, 10.0).unwrap().to_scalar().unwrap();
    assert!((norm - 1.0).abs() < 1e-5, "a norm under the limit is left alone: {norm}");
    assert!((grads.get(&b).unwrap().to_vec_f32().unwrap()[0] - 0.8).abs() < 1e-6);
}
