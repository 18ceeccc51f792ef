//! The half-precision pipeline against diffusers' f32 goldens on the tiny SD folders, where the
//! adapter has `SHADER_F16`.
//!
//! Errors are relative max errors, max |ours − diffusers| / max |diffusers|. An f16 model rounds
//! every weight and every stored activation to 11 significant bits (2^-11 ≈ 4.9e-4 relative);
//! through a few dozen layers those roundings add up to about 1e-2 of the output's scale at
//! worst, and ten guided steps mostly average them out. The bars: 2e-2 for each model alone and
//! for ten-step sampling. A wrong layer moves these outputs by far more (the fixtures' weights
//! are scaled up so every stage matters), so the bars still fail on any real defect.

mod diffusion_fixture;

use diffusion_fixture::{assert_parity, model_as, Golden};
use indicatif::ProgressBar;
use lfvoid::diffusion::control::AttentionHook;
use lfvoid::diffusion::pipeline::SampleRequest;
use lfvoid::DType;

const HALF_TOLERANCE: f32 = 2e-2;

/// Whether this adapter runs f16 kernels; prints why a test skips where it does not.
fn has_f16(test: &str) -> bool {
    let has = diffusion_fixture::gpu().features().contains(wgpu::Features::SHADER_F16);
    if !has {
        eprintln!("{test}: skipped, the adapter has no SHADER_F16");
    }
    has
}

fn models(config: &str) {
    if !has_f16(config) {
        return;
    }
    let golden = Golden::read(config);
    let sd = model_as(config, DType::F16);
    assert_eq!(sd.unet().dtype(), DType::F16);
    let hidden = sd.text_encoder().forward(&golden.ids("text.input_ids")).unwrap();
    assert_eq!(hidden.dtype(), DType::F32, "models speak f32 at their edges");
    assert_parity(config, &golden, "text.last_hidden_state", &hidden, HALF_TOLERANCE);
    let timesteps: Vec<f32> = golden.values("unet.timestep").1.clone();
    let out = sd
        .unet()
        .forward(
            &golden.tensor("unet.sample"),
            &timesteps,
            &golden.tensor("unet.encoder_hidden_states"),
            &mut AttentionHook::none(),
        )
        .unwrap();
    assert_parity(config, &golden, "unet.out", &out, HALF_TOLERANCE);
    let vae = sd.vae();
    let posterior = vae.encode(&golden.tensor("vae.image")).unwrap();
    assert_parity(config, &golden, "vae.latent_mean", &posterior.mean, HALF_TOLERANCE);
    let image = vae.decode(&golden.tensor("vae.decode_in")).unwrap();
    assert_parity(config, &golden, "vae.decode_out", &image, HALF_TOLERANCE);
}

fn pipeline(config: &str) {
    if !has_f16(config) {
        return;
    }
    let golden = Golden::read(config);
    let size = golden.get(&["image_size"]);
    let request = SampleRequest {
        prompts: vec![golden.get(&["pipe", "prompt"]).as_str().unwrap().to_string()],
        negative_prompt: golden.get(&["pipe", "negative_prompt"]).as_str().map(str::to_string),
        steps: golden.get(&["pipe", "num_inference_steps"]).as_u64().unwrap() as usize,
        guidance: golden.get(&["pipe", "guidance_scale"]).as_f64().unwrap() as f32,
        eta: golden.get(&["pipe", "eta"]).as_f64().unwrap() as f32,
        seed: 0,
        size: (size["height"].as_u64().unwrap() as usize, size["width"].as_u64().unwrap() as usize),
        init_latents: Some(golden.tensor("pipe.init_latents")),
    };
    assert_eq!(request.steps, 10, "the bar is stated for ten steps");
    let sample = model_as(config, DType::F16).sample(&request, None, &ProgressBar::hidden()).unwrap();
    assert_parity(config, &golden, "pipe.final_latents", &sample.latents, HALF_TOLERANCE);
}

#[test]
fn tiny_a_models_at_f16() {
    models("tiny-a");
}

#[test]
fn tiny_b_models_at_f16() {
    models("tiny-b");
}

#[test]
fn tiny_a_ten_steps_at_f16() {
    pipeline("tiny-a");
}

#[test]
fn tiny_b_ten_steps_at_f16() {
    pipeline("tiny-b");
}
