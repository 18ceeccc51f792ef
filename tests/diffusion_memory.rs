//! Device memory of SD-1.5-shaped work at the paper's 512 px, by kind, at f32 and at f16: guided
//! sampling of 4 prompts (as an edit guides its source and target prompts, 8 U-Net rows per call),
//! their VAE decode, and one null-text inversion step (the DDIM inversion's step, then one Adam
//! update of the null embedding through the U-Net's backward). Then the null embedding's gradient
//! alone, through the fused attention backward and through attention whose probabilities are
//! materialised in every layer and kept for the backward (as autograd keeps them for an attention
//! without a fused backward).
//!
//! The work runs on a dry-run context (`GpuOptions::dry_run`): every tensor is allocated exactly
//! as a real run allocates it and every dispatch is counted, but no kernel runs, so the figures
//! take seconds where the compute would take hours on the software adapter. The allocations do
//! not depend on the values, so the peaks are those of a real run on a GPU whose bindings hold
//! whole buffers (the dry run's bindings do; the software adapter's hold 128 MiB, too few for
//! SD-1.5's VAE at 512 px).
//!
//! `LFVOID_SD15=DIR cargo test --release --test diffusion_memory -- --ignored --nocapture`, DIR
//! an SD-1.5-shaped folder (`tools/reference/make_sd15_shaped.py DIR --tokenizer
//! tests/fixtures/sd/tiny-a/tokenizer`).

use std::path::PathBuf;

use indicatif::ProgressBar;
use lfvoid::autograd::no_grad;
use lfvoid::diffusion::control::{AttentionControl, AttentionHook, Site};
use lfvoid::diffusion::error::DiffusionError;
use lfvoid::diffusion::image::RgbImage;
use lfvoid::diffusion::inversion::{InversionMethod, InversionSettings};
use lfvoid::diffusion::pipeline::{SampleRequest, StableDiffusion};
use lfvoid::gpu::GpuOptions;
use lfvoid::nn::{Init, ParamStore, WeightSource};
use lfvoid::{DType, Gpu, Tensor};

const GIB: f64 = (1u64 << 30) as f64;

/// Peak bytes above what was live before `work`, and its dispatches; or why it cannot run here
/// (a tensor larger than one binding of the adapter).
fn peak_of<T>(gpu: &Gpu, work: impl FnOnce() -> Result<T, DiffusionError>) -> Result<(u64, u64, T), String> {
    gpu.trim_memory();
    gpu.reset_peak_memory();
    let (before, dispatches) = (gpu.memory().live_bytes, gpu.dispatch_count());
    match work() {
        Ok(value) => Ok((gpu.memory().peak_bytes - before, gpu.dispatch_count() - dispatches, value)),
        Err(error) if error.to_string().contains("allows at most") => Err(error.to_string()),
        Err(error) => panic!("{error}"),
    }
}

fn cell(measured: &Result<(u64, u64, impl Sized), String>) -> String {
    match measured {
        Ok((bytes, _, _)) => format!("+{:.2} GiB", *bytes as f64 / GIB),
        Err(why) => format!("does not fit: {why}"),
    }
}

/// Wants every attention call's probabilities and leaves them as they are: the unfused path
/// everywhere, the same values.
struct MaterialiseEverywhere;

impl AttentionControl for MaterialiseEverywhere {
    fn wants(&self, _: &Site) -> bool {
        true
    }

    fn edit(&mut self, _: &Site, _: &mut Tensor) -> lfvoid::Result<()> {
        Ok(())
    }

    fn end_step(&mut self, _: usize, _: &mut Tensor) -> lfvoid::Result<()> {
        Ok(())
    }
}

/// The gradient of a guided DDIM step's squared error with respect to one image's null
/// embedding (the core of a null-text update), with `control` on the unconditional branch.
fn null_embedding_gradient(
    sd: &StableDiffusion,
    prompt: &str,
    size: usize,
    control: Option<&mut dyn AttentionControl>,
) -> Result<(), DiffusionError> {
    let gpu = sd.gpu();
    let latents = Tensor::zeros(gpu, [1, 4, size / 8, size / 8], DType::F32)?;
    let cond = sd.encode_prompts(&[prompt.to_string()])?.hidden_states;
    let empty = sd.encode_prompts(&[String::new()])?.hidden_states;
    let t = sd.scheduler().timesteps(1)?[0];
    let cond_eps = no_grad(|| sd.unet().forward(&latents, &[t as f32], &cond, &mut AttentionHook::none()))?;
    let mut params = ParamStore::new(gpu, 0, |_, _| Init::Constant(0.0));
    params.tensor("null", empty.dims())?;
    params.write("null", &empty.to_vec_f32()?)?;
    let null = params.get("null").expect("created above");
    let uncond_eps = sd.unet().forward(&latents, &[t as f32], null, &mut AttentionHook::new(control, 0, 1, 0))?;
    let eps = uncond_eps.add(&cond_eps.sub(&uncond_eps)?.scale(7.5)?)?;
    eps.square()?.sum_all()?.backward()?;
    Ok(())
}

#[test]
#[ignore = "needs an SD-1.5-shaped folder in LFVOID_SD15; run with --ignored --nocapture"]
fn sd_v1_5_memory_at_512_px() {
    let dir = PathBuf::from(std::env::var("LFVOID_SD15").expect("LFVOID_SD15: an SD-1.5-shaped folder"));
    let gpu = Gpu::new(&GpuOptions { dry_run: true, ..GpuOptions::default() }).unwrap();
    let size = 512;
    let image = RgbImage { width: size, height: size, pixels: vec![128; size * size * 3] };
    let prompt = "a photo of a red cube on a table".to_string();
    println!("| precision | weights | sampling, 4 prompts guided | VAE decode of 4 | VAE encode of 1 | null-text step, 1 image |");
    println!("| --- | --- | --- | --- | --- | --- |");
    let (mut totals, mut gradients) = (Vec::new(), Vec::new());
    for dtype in [DType::F32, DType::F16] {
        let live = gpu.memory().live_bytes;
        let sd = StableDiffusion::load_as(&gpu, &dir, dtype, &ProgressBar::hidden()).unwrap();
        let weights = gpu.memory().live_bytes - live;
        let request = SampleRequest {
            prompts: vec![prompt.clone(); 4],
            steps: 1,
            size: (size, size),
            ..SampleRequest::default()
        };
        let sampling = peak_of(&gpu, || sd.sample(&request, None, &ProgressBar::hidden())).unwrap();
        let latents = &sampling.2.latents;
        let decode = peak_of(&gpu, || Ok(sd.vae().decode(latents)?));
        let settings = InversionSettings {
            prompt: prompt.clone(),
            steps: 1,
            guidance: 7.5,
            inner_steps: 1,
            method: InversionMethod::NullText,
        };
        let encode = peak_of(&gpu, || sd.encode_images(std::slice::from_ref(&image)));
        // The U-Net's part alone: from latents, with the prompt encoded first.
        let null_text = peak_of(&gpu, || {
            let z0 = Tensor::zeros(&gpu, [1, 4, size / 8, size / 8], DType::F32)?;
            let cond = sd.encode_prompts(std::slice::from_ref(&prompt))?.hidden_states;
            let empty = sd.encode_prompts(&[String::new()])?.hidden_states;
            let trajectory = sd.ddim_inversion(&z0, &cond, settings.steps, &ProgressBar::hidden())?;
            sd.null_text_inversion(&trajectory, &cond, &empty, &settings, &ProgressBar::hidden())
        });
        println!(
            "| {dtype:?} | {:.2} GiB | +{:.2} GiB ({} dispatches) | {} | {} | {} |",
            weights as f64 / GIB,
            sampling.0 as f64 / GIB,
            sampling.1,
            cell(&decode),
            cell(&encode),
            cell(&null_text)
        );
        let fused = peak_of(&gpu, || null_embedding_gradient(&sd, &prompt, size, None));
        let materialised =
            peak_of(&gpu, || null_embedding_gradient(&sd, &prompt, size, Some(&mut MaterialiseEverywhere)));
        if let (Ok(fused), Ok(materialised)) = (&fused, &materialised) {
            assert!(
                fused.0 < materialised.0,
                "the fused backward keeps no maps: {} against {}",
                fused.0,
                materialised.0
            );
        }
        gradients.push(format!(
            "| {dtype:?} | {} ({} dispatches) | {} |",
            cell(&fused),
            fused.as_ref().map_or(0, |m| m.1),
            cell(&materialised)
        ));
        totals.push((weights, sampling.0, null_text.map(|m| m.0).ok()));
        drop(sd);
        gpu.trim_memory();
    }
    println!();
    println!("| precision | null-embedding gradient, fused attention backward | every map kept for the backward |");
    println!("| --- | --- | --- |");
    for row in &gradients {
        println!("{row}");
    }
    let (full, half) = (totals[0], totals[1]);
    assert!(half.0 * 3 < full.0 * 2, "f16 weights take about half the bytes: {} against {}", half.0, full.0);
    assert!(half.1 < full.1, "f16 sampling takes fewer bytes: {half:?} against {full:?}");
    if let (Some(h), Some(f)) = (half.2, full.2) {
        assert!(h < f, "an f16 null-text step takes fewer bytes: {h} against {f}");
    }
}
