//! One U-Net evaluation at batch 2 (a classifier-free-guided step) of the tiny-a folder on the
//! adapter in use (LFVOID_ADAPTER=software for the CPU): the fused attention path, and as the
//! baseline in the same run the materialised path an AttentionStore forces at every site.

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use indicatif::ProgressBar;
use lfvoid::diffusion::control::{AttentionHook, AttentionStore, StoreFilter};
use lfvoid::diffusion::pipeline::StableDiffusion;
use lfvoid::diffusion::tokenizer::CONTEXT_LENGTH;
use lfvoid::ops::random::{random, Distribution, RandomKey};
use lfvoid::Gpu;

fn unet_step(c: &mut Criterion) {
    let gpu = Gpu::from_env().expect("a GPU or the software adapter");
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/sd/tiny-a");
    let sd = StableDiffusion::load(&gpu, &dir, &ProgressBar::hidden()).expect("tiny-a loads");
    let unet = sd.unet();
    let (h, w) = sd.latent_size((64, 64)).expect("64 × 64 fits tiny-a");
    let key = |stream| RandomKey { seed: 7, stream };
    let sample = random(&gpu, [2, unet.config().in_channels, h, w], Distribution::Normal, key(0)).unwrap();
    let context =
        random(&gpu, [2, CONTEXT_LENGTH, unet.config().cross_attention_dim], Distribution::Normal, key(1)).unwrap();
    let timesteps = [501.0];
    let mut group = c.benchmark_group(format!("unet tiny-a batch 2 {h}x{w} latents ({})", gpu.adapter_info().name));
    // A step takes ~0.1 s on the software adapter: 20 samples keep the bench under a minute.
    group.sample_size(20);
    group.bench_function("fused attention", |b| {
        b.iter(|| {
            unet.forward(&sample, &timesteps, &context, &mut AttentionHook::none()).unwrap().to_vec_f32().unwrap()
        })
    });
    group.bench_function("materialised attention (AttentionStore at every site)", |b| {
        let mut store = AttentionStore::new(StoreFilter { max_pixels: usize::MAX, ..StoreFilter::default() });
        b.iter(|| {
            let mut hook = AttentionHook::new(Some(&mut store), 0, 1, 1);
            unet.forward(&sample, &timesteps, &context, &mut hook).unwrap().to_vec_f32().unwrap()
        })
    });
    group.finish();
}

criterion_group!(benches, unet_step);
criterion_main!(benches);
