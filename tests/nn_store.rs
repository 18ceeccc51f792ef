//! Parameter store, init schemes and safetensors checkpoints: determinism, orthogonality,
//! round trips in f32 and f16, strict keys, and training that resumes exactly.

use std::sync::OnceLock;

use lfvoid::nn::init::{self, Init};
use lfvoid::nn::{
    load_checkpoint, save_checkpoint, Adam, AdamConfig, FileDType, Linear, Optimizer, ParamStore, Weights,
};
use lfvoid::ops::Activation;
use lfvoid::{Error, Gpu, Tensor};

fn gpu() -> &'static Gpu {
    static GPU: OnceLock<Gpu> = OnceLock::new();
    GPU.get_or_init(|| Gpu::from_env().expect("a GPU or the software adapter"))
}

/// A two-layer model built by the ordinary layer `load` code from a trainable store.
fn model(store: &mut ParamStore) -> (Linear, Linear) {
    let mut w = Weights::new(store);
    (Linear::load(&mut w.at("fc1"), 3, 4, true).unwrap(), Linear::load(&mut w.at("fc2"), 4, 2, true).unwrap())
}

fn train_step(layers: &(Linear, Linear), store: &ParamStore, optimizer: &mut Adam, step: usize) {
    let x: Vec<f32> = (0..15).map(|i| ((i * 7 + step * 3) % 11) as f32 / 5.0 - 1.0).collect();
    let x = Tensor::from_f32(gpu(), &x, [5, 3]).unwrap();
    let y = layers.1.forward(&layers.0.forward_with(&x, Activation::Tanh).unwrap()).unwrap();
    let loss = y.square().unwrap().sum_all().unwrap();
    optimizer.step(store, &loss.backward().unwrap()).unwrap();
}

fn values(store: &ParamStore) -> Vec<Vec<f32>> {
    store.iter().map(|(_, t)| t.to_vec_f32().unwrap()).collect()
}

#[test]
fn init_is_seeded_and_orthogonal() {
    let a = Init::Orthogonal { gain: 2.0 }.values(&[4, 9], 3, 7);
    assert_eq!(a, Init::Orthogonal { gain: 2.0 }.values(&[4, 9], 3, 7), "same seed, same values");
    assert_ne!(a, Init::Orthogonal { gain: 2.0 }.values(&[4, 9], 4, 7));
    let gram = |w: &[f32], cols: usize, i: usize, j: usize| {
        (0..cols).map(|c| w[i * cols + c] as f64 * w[j * cols + c] as f64).sum::<f64>()
    };
    for i in 0..4 {
        for j in 0..4 {
            let want = if i == j { 4.0 } else { 0.0 };
            assert!((gram(&a, 9, i, j) - want).abs() < 1e-5, "rows orthogonal with norm 2");
        }
    }
    // A tall weight [6, 2, 1, 1] has orthonormal columns.
    let tall = Init::Orthogonal { gain: 1.0 }.values(&[6, 2, 1, 1], 1, 1);
    let column_dot = |i: usize, j: usize| (0..6).map(|r| tall[r * 2 + i] as f64 * tall[r * 2 + j] as f64).sum::<f64>();
    assert!((column_dot(0, 0) - 1.0).abs() < 1e-5 && column_dot(0, 1).abs() < 1e-5);
    let bound = (3.0f32 / 27.0).sqrt() * 2.0f32.sqrt();
    assert!(Init::KaimingUniform { gain: 2.0f32.sqrt() }.values(&[5, 3, 3, 3], 1, 2).iter().all(|v| v.abs() <= bound));
    assert_eq!(init::drq_v2("encoder.0.bias", &[32]), Init::Constant(0.0));
    assert_eq!(init::fans(&[8, 3, 3, 3]), (27, 72));
}

#[test]
fn checkpoints_round_trip_and_check_keys() {
    let folder = tempfile::tempdir().unwrap();
    let mut store = ParamStore::new(gpu(), 11, init::drq_v2);
    model(&mut store);
    let original = values(&store);
    let f32_path = folder.path().join("model.safetensors");
    save_checkpoint(&f32_path, &store, None, FileDType::F32, &Default::default()).unwrap();
    let mut other = ParamStore::new(gpu(), 12, init::drq_v2);
    model(&mut other);
    assert_ne!(values(&other), original);
    load_checkpoint(&f32_path, &other, None).unwrap();
    assert_eq!(values(&other), original, "f32 is exact");

    let f16_path = folder.path().join("model-f16.safetensors");
    save_checkpoint(&f16_path, &store, None, FileDType::F16, &Default::default()).unwrap();
    load_checkpoint(&f16_path, &other, None).unwrap();
    for (got, want) in values(&other).iter().flatten().zip(original.iter().flatten()) {
        // f16 keeps 11 significant bits: relative error at most 2^-11.
        assert!((got - want).abs() <= want.abs() * 4.9e-4 + 1e-7, "{got} vs {want}");
    }
    assert!(!folder.path().join(".model.safetensors.partial").exists(), "no temporary file is left");

    let mut smaller = ParamStore::new(gpu(), 0, init::drq_v2);
    Linear::load(&mut Weights::new(&mut smaller).at("fc1"), 3, 4, true).unwrap();
    Linear::load(&mut Weights::new(&mut smaller).at("head"), 4, 1, false).unwrap();
    match load_checkpoint(&f32_path, &smaller, None) {
        Err(Error::CheckpointKeys { missing, unknown, .. }) => {
            assert_eq!(missing, vec!["head.weight"]);
            assert_eq!(unknown, vec!["fc2.bias", "fc2.weight"]);
        }
        other => panic!("expected a key mismatch, got {other:?}"),
    }
    let text = load_checkpoint(&folder.path().join("absent.safetensors"), &store, None).unwrap_err().to_string();
    assert!(text.contains("absent.safetensors"), "{text}");
}

#[test]
fn training_resumes_exactly() {
    let folder = tempfile::tempdir().unwrap();
    let config = AdamConfig::adamw(1e-2, 0.01);
    let mut straight = ParamStore::new(gpu(), 5, init::drq_v2);
    let layers = model(&mut straight);
    let mut optimizer = Adam::new(config);
    for step in 0..3 {
        train_step(&layers, &straight, &mut optimizer, step);
    }

    let mut first = ParamStore::new(gpu(), 5, init::drq_v2);
    let layers = model(&mut first);
    let mut optimizer = Adam::new(config);
    for step in 0..2 {
        train_step(&layers, &first, &mut optimizer, step);
    }
    let path = folder.path().join("run.safetensors");
    save_checkpoint(&path, &first, Some(&optimizer), FileDType::F32, &Default::default()).unwrap();

    let mut resumed = ParamStore::new(gpu(), 99, init::drq_v2);
    let layers = model(&mut resumed);
    let mut optimizer = Adam::new(config);
    load_checkpoint(&path, &resumed, Some(&mut optimizer)).unwrap();
    assert_eq!(optimizer.steps(), 2);
    train_step(&layers, &resumed, &mut optimizer, 2);
    assert_eq!(values(&resumed), values(&straight), "bit-identical after resuming");
    assert!(
        matches!(load_checkpoint(&path, &resumed, None), Err(Error::CheckpointKeys { .. })),
        "optimizer keys without an optimizer are unknown"
    );
}

#[test]
fn a_table_above_the_binding_limit_loads_in_row_blocks() {
    use lfvoid::nn::{Embedding, GpuWeights, HostTensor, WeightStore, Weights};
    // SD-1.5's token embedding: 49408 x 768 f32 is 151.8 MB.
    let (rows, width) = (49408, 768);
    let data: Vec<f32> = (0..rows * width).map(|i| (i % 9973) as f32).collect();
    let mut store = WeightStore::new("text encoder", "sd-1.5-shaped");
    store.insert("weight", HostTensor { shape: vec![rows, width], data: data.clone() }).unwrap();
    let mut weights = GpuWeights::new(gpu(), store);
    let table = Embedding::load(&mut Weights::new(&mut weights), rows, width).unwrap();
    let limit = gpu().limits().max_storage_buffer_binding_size as usize;
    let bytes = rows * width * 4;
    assert_eq!(table.blocks().len(), bytes.div_ceil(limit / (width * 4) * width * 4), "blocks that each bind");
    let picks = [0u32, 49407, 43690, 1, 43690];
    let ids = Tensor::from_u32(gpu(), &picks, [picks.len()]).unwrap();
    let looked_up = table.forward(&ids).unwrap().to_vec_f32().unwrap();
    let expected: Vec<f32> =
        picks.iter().flat_map(|&id| data[id as usize * width..(id as usize + 1) * width].to_vec()).collect();
    assert_eq!(looked_up, expected);
}

/// Parts load through prefixed views of one source: keys join with dots, a missing key is
/// reported by its full name with the file and the nearest keys, and what no part asked for is
/// listed at the end.
#[test]
fn nested_prefixes_reach_the_full_keys_of_an_uploaded_store() {
    use lfvoid::nn::{GpuWeights, HostTensor, WeightStore, Weights};
    let mut store = WeightStore::new("U-Net", "unet.safetensors");
    let tensor = |values: &[f32]| HostTensor { shape: vec![values.len()], data: values.to_vec() };
    store.insert("down_blocks.0.resnets.0.conv1.bias", tensor(&[1.0, 2.0])).unwrap();
    store.insert("down_blocks.0.resnets.0.norm1.bias", tensor(&[3.0])).unwrap();
    store.insert("conv_in.bias", tensor(&[4.0])).unwrap();
    let mut source = GpuWeights::new(gpu(), store);
    let mut root = Weights::new(&mut source);
    let mut block = root.at("down_blocks.0");
    let mut resnet = block.at(format_args!("resnets.{}", 0));
    assert_eq!(resnet.key("conv1.bias"), "down_blocks.0.resnets.0.conv1.bias");
    assert_eq!(resnet.get("conv1.bias", &[2]).unwrap().to_vec_f32().unwrap(), [1.0, 2.0]);
    match resnet.get("conv2.bias", &[2]) {
        Err(Error::MissingWeight { name, hint }) => {
            assert_eq!(name, "down_blocks.0.resnets.0.conv2.bias");
            assert!(hint.contains("unet.safetensors") && hint.contains("down_blocks.0.resnets.0.norm1.bias"), "{hint}");
        }
        other => panic!("expected a missing weight, got {:?}", other.map(|_| ())),
    }
    assert!(matches!(resnet.get("norm1.bias", &[2]), Err(Error::WeightShape { .. })));
    assert_eq!(source.store().keys().collect::<Vec<_>>(), ["conv_in.bias", "down_blocks.0.resnets.0.norm1.bias"]);
    match source.finish() {
        Err(Error::UnusedWeights { count: 2, keys, .. }) => {
            assert_eq!(keys, ["conv_in.bias", "down_blocks.0.resnets.0.norm1.bias"])
        }
        other => panic!("expected leftovers, got {other:?}"),
    }
}
