//! One U-Net evaluation at batch 2 (a classifier-free-guided step) of the tiny-a folder on the
//! adapter in use (LFVOID_ADAPTER=software for the CPU): the fused attention path, and as the
//! baseline in the same run the materialised path an AttentionStore forces at every site. It
//! also prints each call's kernel dispatches and device memory, for tiny-a and, when
//! `LFVOID_SD15` names a folder written by `tools/reference/make_sd15_shaped.py`, for SD-1.5's
//! shapes at 256 px, whose guided call it then times too, at f32 and, where the adapter has
//! SHADER_F16, at f16 (fused attention; diffusers' own is timed by that script's `--time 256`).

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode};
use indicatif::ProgressBar;
use lfvoid::diffusion::control::{AttentionHook, AttentionStore, StoreFilter};
use lfvoid::diffusion::pipeline::StableDiffusion;
use lfvoid::diffusion::tokenizer::CONTEXT_LENGTH;
use lfvoid::gpu::Precision;
use lfvoid::ops::random::{random, Distribution, RandomKey};
use lfvoid::{DType, Gpu, Tensor};

/// A guided call's inputs at `pixels`: latents and context of batch 2, random.
fn call_inputs(gpu: &Gpu, sd: &StableDiffusion, pixels: usize) -> (Tensor, Tensor) {
    let unet = sd.unet();
    let (h, w) = sd.latent_size((pixels, pixels)).expect("the size fits the model");
    let key = |stream| RandomKey { seed: 7, stream };
    let sample = random(gpu, [2, unet.config().in_channels, h, w], Distribution::Normal, key(0)).unwrap();
    let context =
        random(gpu, [2, CONTEXT_LENGTH, unet.config().cross_attention_dim], Distribution::Normal, key(1)).unwrap();
    (sample, context)
}

/// Prints one guided call's dispatches and the device's peak and allocated bytes so far.
fn print_counts(gpu: &Gpu, sd: &StableDiffusion, pixels: usize, label: &str) {
    let (sample, context) = call_inputs(gpu, sd, pixels);
    let before = gpu.dispatch_count();
    sd.unet().forward(&sample, &[501.0], &context, &mut AttentionHook::none()).unwrap().to_vec_f32().unwrap();
    let memory = gpu.memory();
    println!(
        "{label}, CFG call at {pixels} px: {} dispatches, peak device bytes {}, bytes allocated {}",
        gpu.dispatch_count() - before,
        memory.peak_bytes,
        memory.allocated_bytes
    );
}

fn unet_step(c: &mut Criterion) {
    let gpu = Gpu::from_env().expect("a GPU or the software adapter");
    // Relative to the working directory: cargo runs benches in the package root, and
    // tools/gpu/check.sh runs this executable, built elsewhere, in the repository root.
    let dir = Path::new("tests/fixtures/sd/tiny-a");
    let sd = StableDiffusion::load(&gpu, dir, &ProgressBar::hidden()).expect("tiny-a loads");
    print_counts(&gpu, &sd, 64, "tiny-a");
    let unet = sd.unet();
    let (sample, context) = call_inputs(&gpu, &sd, 64);
    let (h, w) = (sample.dims()[2], sample.dims()[3]);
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
    let Some(dir) = std::env::var_os("LFVOID_SD15") else {
        println!("LFVOID_SD15 unset: make an SD-1.5-shaped folder with tools/reference/make_sd15_shaped.py");
        return;
    };
    let mut dtypes = vec![DType::F32];
    if gpu.features().contains(wgpu::Features::SHADER_F16) {
        dtypes.push(DType::F16);
    }
    // One precision at a time, the other's weights freed: each peak is then its own, give or
    // take tiny-a's few MB.
    for dtype in dtypes {
        let sd15 = StableDiffusion::load_as(&gpu, Path::new(&dir), dtype, &ProgressBar::hidden())
            .expect("the SD-1.5 folder loads");
        gpu.reset_peak_memory();
        print_counts(&gpu, &sd15, 256, &format!("SD-1.5 shapes at {dtype:?}"));
        sd15_call(c, &gpu, &sd15, 256);
        drop(sd15);
        gpu.trim_memory();
    }
}

/// Times SD-1.5's guided call at `pixels` with fused attention. One call takes seconds on the
/// software adapter: 10 flat samples (one call each there) keep the bench to a few minutes.
fn sd15_call(c: &mut Criterion, gpu: &Gpu, sd: &StableDiffusion, pixels: usize) {
    let (sample, context) = call_inputs(gpu, sd, pixels);
    let (h, w) = (sample.dims()[2], sample.dims()[3]);
    let mut group =
        c.benchmark_group(format!("unet SD-1.5 shapes batch 2 {h}x{w} latents ({})", gpu.adapter_info().name));
    group.sample_size(10).sampling_mode(SamplingMode::Flat);
    group.bench_function(format!("fused attention {}", Precision::of(sd.unet().dtype()).name()), |b| {
        b.iter(|| {
            sd.unet().forward(&sample, &[501.0], &context, &mut AttentionHook::none()).unwrap().to_vec_f32().unwrap()
        })
    });
    group.finish();
}

criterion_group!(benches, unet_step);
criterion_main!(benches);
