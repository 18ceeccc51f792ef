//! Goal generation on the tiny-a folder on the adapter in use (LFVOID_ADAPTER=software for the
//! CPU): one null-text outer step's core (a U-Net forward and backward to the null embedding),
//! and one editing step at CFG batch 4 [uncond src, uncond tgt, cond src, cond tgt] with the
//! prompt-to-prompt controller active, next to the same step without a controller (the fused
//! path) as the baseline in the same run. Then the three inversion methods side by side on
//! seconds and reconstruction error, and the peak GPU memory.

use std::path::Path;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use indicatif::ProgressBar;
use lfvoid::diffusion::control::{AttentionHook, EditController, EditSpec};
use lfvoid::diffusion::edit_sampling::EditRequest;
use lfvoid::diffusion::image::RgbImage;
use lfvoid::diffusion::inversion::{InversionMethod, InversionSettings};
use lfvoid::diffusion::pipeline::StableDiffusion;
use lfvoid::ops::layout::{concat, narrow};
use lfvoid::Gpu;

const SOURCE: &str = "A red cylinder on a white table";
const TARGET: &str = "A green cylinder on a white table";

fn fixture(path: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

fn goal_steps(c: &mut Criterion) {
    let gpu = Gpu::from_env().expect("a GPU or the software adapter");
    let sd = StableDiffusion::load(&gpu, &fixture("tests/fixtures/sd/tiny-a"), &ProgressBar::hidden()).unwrap();
    let image = RgbImage::read_png(&fixture("tests/fixtures/inversion/tiny-a/source0.png")).unwrap();
    let z0 = sd.encode_images(std::slice::from_ref(&image)).unwrap();
    let prompts = sd.encode_prompts(&[SOURCE.to_string(), TARGET.to_string()]).unwrap().hidden_states;
    let cond = narrow(&prompts, 0, 0, 1).unwrap();
    let t = sd.scheduler().timesteps(50).unwrap()[25];

    let mut group = c.benchmark_group(format!("goals tiny-a ({})", gpu.adapter_info().name));
    // A step takes ~0.1-0.5 s on the software adapter: 10 samples keep the bench short.
    group.sample_size(10);
    group.bench_function("null-text outer step core: U-Net forward + backward to the null embedding", |b| {
        b.iter(|| {
            let null = cond.scale(1.0).unwrap().requires_grad();
            let eps = sd.unet().forward(&z0, &[t as f32], &null, &mut AttentionHook::none()).unwrap();
            let grads = eps.square().unwrap().sum_all().unwrap().backward().unwrap();
            grads.get(&null).unwrap().to_vec_f32().unwrap()
        })
    });
    let latents = concat(&[&z0, &z0], 0).unwrap();
    let uncond = sd.encode_prompts(&[String::new(), String::new()]).unwrap().hidden_states;
    let spec = EditSpec { self_steps: 1.0, ..EditSpec::new(SOURCE, TARGET, 50) };
    group.bench_function("edit step, batch 4, no controller (fused attention; baseline)", |b| {
        b.iter(|| {
            let mut hook = AttentionHook::none();
            sd.predict_noise(&latents, t, Some(&uncond), &prompts, 7.5, &mut hook).unwrap().to_vec_f32().unwrap()
        })
    });
    group.bench_function("edit step, batch 4, P2P controller (cross replace + self injection)", |b| {
        let mut controller = EditController::new(&spec, sd.tokenizer(), &gpu).unwrap();
        b.iter(|| {
            let mut hook = AttentionHook::new(Some(&mut controller), 0, 50, 2);
            sd.predict_noise(&latents, t, Some(&uncond), &prompts, 7.5, &mut hook).unwrap().to_vec_f32().unwrap()
        })
    });
    group.finish();

    println!("\ninversion methods, 10 steps, null-text 5 inner steps (tiny-a, one 64×64 image):");
    println!("{:<16} {:>10} {:>28}", "method", "seconds", "reconstruction rel. error");
    let z0_values = z0.to_vec_f32().unwrap();
    let scale = z0_values.iter().fold(0f32, |m, v| m.max(v.abs()));
    for method in InversionMethod::ALL {
        let settings =
            InversionSettings { prompt: SOURCE.into(), steps: 10, inner_steps: 5, method, ..Default::default() };
        let started = Instant::now();
        let inversion = sd.invert(std::slice::from_ref(&image), &settings, &ProgressBar::hidden()).unwrap().remove(0);
        let request = EditRequest { prompts: vec![SOURCE.into()], steps: 10, guidance: settings.guidance };
        let rebuilt = sd.edit(&inversion, &request, None, &ProgressBar::hidden()).unwrap().to_vec_f32().unwrap();
        let seconds = started.elapsed().as_secs_f64();
        let error = rebuilt.iter().zip(&z0_values).fold(0f32, |m, (a, b)| m.max((a - b).abs())) / scale;
        println!("{:<16} {seconds:>10.2} {error:>28.3e}", method.name());
    }
    println!("peak GPU memory: {:.1} MiB", gpu.memory().peak_bytes as f64 / (1024.0 * 1024.0));
}

criterion_group!(benches, goal_steps);
criterion_main!(benches);
