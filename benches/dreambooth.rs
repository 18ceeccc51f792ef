//! One DreamBooth training step (batch 1 instance + 1 class: forward, backward, clipping, AdamW)
//! of tiny-a at 64 × 64 pixels on the adapter in use (LFVOID_ADAPTER=software for the CPU), with
//! the text encoder frozen and trained.

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use indicatif::ProgressBar;
use lfvoid::diffusion::pipeline::StableDiffusion;
use lfvoid::diffusion::weights::{load_component, Component};
use lfvoid::jobs::dreambooth::{DreamBoothTrainer, PromptInput, StepBatch, TrainableModels, TrainerConfig};
use lfvoid::ops::random::{random, Distribution, RandomKey};
use lfvoid::Gpu;

fn training_step(c: &mut Criterion) {
    let gpu = Gpu::from_env().expect("a GPU or the software adapter");
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/sd/tiny-a");
    let sd = StableDiffusion::load(&gpu, &dir, &ProgressBar::hidden()).expect("tiny-a loads");
    let shape = sd.latents_shape(2, (64, 64)).expect("64 × 64 fits tiny-a");
    let key = |stream| RandomKey { seed: 7, stream };
    let prompts = ["a photo of sks cube".to_string(), "a photo of a cube".to_string()];
    let latents = random(&gpu, shape, Distribution::Normal, key(0)).unwrap();
    let noise = random(&gpu, shape, Distribution::Normal, key(1)).unwrap();
    let mut group = c.benchmark_group(format!("dreambooth step tiny-a batch 1+1 64x64 ({})", gpu.adapter_info().name));
    // A step takes about 2 s on the software adapter (two cores): 10 samples keep it under a minute.
    group.sample_size(10);
    for train_text_encoder in [false, true] {
        let load = |component| load_component(&dir, component, &ProgressBar::hidden()).expect("tiny-a's weights");
        let mut models = TrainableModels::new(&gpu, load(Component::Unet), &sd.config().unet).unwrap();
        let prompts = if train_text_encoder {
            models = models.with_text_encoder(load(Component::TextEncoder), &sd.config().text_encoder).unwrap();
            PromptInput::TokenIds(sd.prompt_ids(&prompts).unwrap())
        } else {
            PromptInput::Embeddings(sd.encode_prompts(&prompts).unwrap().hidden_states)
        };
        let batch = StepBatch { latents: latents.clone(), noise: noise.clone(), timesteps: vec![250, 750], prompts };
        let mut trainer = DreamBoothTrainer::new(models, TrainerConfig::default());
        let name = if train_text_encoder { "training step, text encoder trained" } else { "training step" };
        group.bench_function(name, |b| b.iter(|| trainer.step(sd.scheduler(), &batch).unwrap().loss));
    }
    group.finish();
}

criterion_group!(benches, training_step);
criterion_main!(benches);
