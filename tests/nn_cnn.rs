//! A small CNN learns a synthetic image task on the engine: which quadrant of a noisy 12x12 image
//! holds a bright blob (4 classes). Built with the ordinary layers from a trainable store and
//! trained with Adam; must reach >= 95% held-out accuracy.

use std::time::Instant;

use lfvoid::autograd::no_grad;
use lfvoid::nn::{init, Adam, AdamConfig, Conv2d, Conv2dShape, Linear, Optimizer, ParamStore, Weights};
use lfvoid::ops::conv::Conv2dOptions;
use lfvoid::ops::index::one_hot;
use lfvoid::ops::reduce::argmax;
use lfvoid::ops::softmax::log_softmax;
use lfvoid::ops::Activation;
use lfvoid::reference::random::uniform;
use lfvoid::{Gpu, Result, Tensor};

const SIZE: usize = 12;
const CLASSES: usize = 4;

/// `count` images and labels from stream `stream`: a 3x3 blob of brightness 1 at a jittered
/// position inside the labelled quadrant, on uniform noise in [0, 0.6).
fn dataset(count: usize, stream: u64) -> (Vec<f32>, Vec<u32>) {
    let mut images = Vec::with_capacity(count * SIZE * SIZE);
    let mut labels = Vec::with_capacity(count);
    let mut draw = 0u32;
    let mut next = || {
        draw += 1;
        uniform(draw, 0xc1a55, stream)
    };
    for _ in 0..count {
        let label = (next() * CLASSES as f32) as usize % CLASSES;
        let (top, left) = ((label / 2) * 6, (label % 2) * 6);
        let y = top + (next() * 4.0) as usize % 4;
        let x = left + (next() * 4.0) as usize % 4;
        for r in 0..SIZE {
            for c in 0..SIZE {
                let blob = (y..y + 3).contains(&r) && (x..x + 3).contains(&c);
                images.push(if blob { 1.0 } else { next() * 0.6 });
            }
        }
        labels.push(label as u32);
    }
    (images, labels)
}

struct Net {
    conv1: Conv2d,
    conv2: Conv2d,
    head: Linear,
}

impl Net {
    fn load(store: &mut ParamStore) -> Result<Self> {
        let mut w = Weights::new(store);
        let stride2 = Conv2dOptions { stride: (2, 2), ..Default::default() };
        Ok(Self {
            conv1: Conv2d::load(
                &mut w.at("conv1"),
                Conv2dShape { in_channels: 1, out_channels: 8, kernel: (3, 3) },
                stride2,
                true,
            )?,
            conv2: Conv2d::load(
                &mut w.at("conv2"),
                Conv2dShape { in_channels: 8, out_channels: 8, kernel: (3, 3) },
                Conv2dOptions::default(),
                true,
            )?,
            head: Linear::load(&mut w.at("head"), 8 * 3 * 3, CLASSES, true)?,
        })
    }

    fn logits(&self, images: &Tensor) -> Result<Tensor> {
        let h = self.conv1.forward_with(images, Activation::Relu)?;
        let h = self.conv2.forward_with(&h, Activation::Relu)?;
        self.head.forward(&h.reshape([images.dims()[0], 8 * 3 * 3])?)
    }
}

fn upload(gpu: &Gpu, images: &[f32], labels: &[u32]) -> (Tensor, Tensor) {
    let n = labels.len();
    (Tensor::from_f32(gpu, images, [n, 1, SIZE, SIZE]).unwrap(), Tensor::from_u32(gpu, labels, [n]).unwrap())
}

#[test]
fn small_cnn_learns_quadrants() {
    let gpu = Gpu::from_env().expect("a GPU or the software adapter");
    let start = Instant::now();
    let mut store = ParamStore::new(&gpu, 1, init::torch_default);
    let net = Net::load(&mut store).unwrap();
    let mut optimizer = Adam::new(AdamConfig::adam(1e-2));
    let batch = 32;
    for step in 0..80u64 {
        let (images, labels) = dataset(batch, step);
        let (images, labels) = upload(&gpu, &images, &labels);
        let log_probabilities = log_softmax(&net.logits(&images).unwrap()).unwrap();
        let targets = one_hot(&labels, CLASSES).unwrap();
        let loss = log_probabilities.mul(&targets).unwrap().sum_all().unwrap().scale(-1.0 / batch as f32).unwrap();
        optimizer.step(&store, &loss.backward().unwrap()).unwrap();
    }
    let (images, labels) = dataset(512, 10_000);
    let (images_tensor, _) = upload(&gpu, &images, &labels);
    let predicted = no_grad(|| argmax(&net.logits(&images_tensor).unwrap(), -1, false).unwrap()).to_vec_u32().unwrap();
    let correct = predicted.iter().zip(&labels).filter(|(a, b)| a == b).count();
    let accuracy = correct as f64 / labels.len() as f64;
    println!(
        "held-out accuracy {:.1}% after 80 steps of batch 32 in {:.1} s",
        100.0 * accuracy,
        start.elapsed().as_secs_f64()
    );
    assert!(accuracy >= 0.95, "accuracy {accuracy}");
}
