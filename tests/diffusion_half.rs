//! The half-precision pipeline against diffusers' f32 goldens on the tiny SD folders, where the
//! adapter has `SHADER_F16`.
//!
//! Errors are relative max errors, max |ours − diffusers| / max |diffusers|. An f16 model rounds
//! every weight and every stored activation to 11 significant bits (2^-11 ≈ 4.9e-4 relative);
//! through a few dozen layers those roundings add up to about 1e-2 of the output's scale at
//! worst, and ten guided steps mostly average them out. The bars: 2e-2 for each model alone and
//! for ten-step sampling. A wrong layer moves these outputs by far more (the fixtures' weights
//! are scaled up so every stage matters), so the bars still fail on any real defect. Null-text
//! inversion's latents and every reference edit at f16 are held to the same 2e-2 against the
//! goldens' f32 inversion and edits (which lfvoid's f32 matches to 1e-6 and 1.1e-5); the
//! null-text round trip, reconstructed at f16 and at f32 from each precision's own inversion, to
//! [`ROUND_TRIP_TOLERANCE`].

mod diffusion_fixture;

use diffusion_fixture::edits::{edit_fixture_dir, reference_inversion, spec_of};
use diffusion_fixture::{assert_parity, golden_unet_out, model_as, relative_max_error, Golden};
use indicatif::ProgressBar;
use lfvoid::diffusion::control::EditController;
use lfvoid::diffusion::edit_sampling::EditRequest;
use lfvoid::diffusion::image::RgbImage;
use lfvoid::diffusion::inversion::{Inversion, InversionMethod, InversionSettings};
use lfvoid::diffusion::pipeline::{SampleRequest, StableDiffusion};
use lfvoid::DType;

const HALF_TOLERANCE: f32 = 2e-2;

/// A null-text round trip (inversion, then the guided reconstruction from it) at f16 against the
/// same at f32 from the goldens' inversion. The null embeddings are an Adam fit whose first updates move each entry by about
/// ±lr whatever its gradient's size, so entries whose gradient is within f16's noise of zero
/// settle on other, equally good values (the fitted losses agree to 2e-3); the tiny models'
/// guided steps then amplify the difference (their f32 stages agree with diffusers to 1e-6, their
/// ten-step runs to 1e-3). Measured: 3.1e-2 (tiny-a) and 3.9e-2 (tiny-b). PyTorch's own round
/// trip under float16 autocast is 4.2e-2 from its float32 on both models
/// (`tools/reference/half_round_trip.py`), so this is float16's cost, not lfvoid's; 6e-2 holds
/// both with a margin.
const ROUND_TRIP_TOLERANCE: f32 = 6e-2;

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
    let out = golden_unet_out(sd, &golden);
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

/// The first inversion source of `config`, null-text inverted with the fixture's settings.
fn null_text(sd: &StableDiffusion, config: &str) -> (InversionSettings, Inversion) {
    let dir = edit_fixture_dir(config);
    let golden = Golden::read_files(&dir, "inversion");
    let settings = InversionSettings {
        prompt: golden.get(&["prompt"]).as_str().unwrap().to_string(),
        steps: golden.get(&["steps"]).as_u64().unwrap() as usize,
        guidance: golden.get(&["guidance"]).as_f64().unwrap() as f32,
        inner_steps: golden.get(&["inner_steps"]).as_u64().unwrap() as usize,
        method: InversionMethod::NullText,
    };
    let file = golden.get(&["images"])[0]["file"].as_str().unwrap().to_string();
    let image = RgbImage::read_png(&dir.join(file)).unwrap();
    let inversion = sd.invert(&[image], &settings, &ProgressBar::hidden()).unwrap().remove(0);
    (settings, inversion)
}

/// Asserts that `half` is within [`HALF_TOLERANCE`] of `full`, printing the error.
fn assert_near(what: &str, half: &lfvoid::Tensor, full: &lfvoid::Tensor) {
    let error = relative_max_error(&half.to_vec_f32().unwrap(), &full.to_vec_f32().unwrap());
    println!("{what}: f16 against f32, relative max error {error:.3e} (tolerance {HALF_TOLERANCE:.0e})");
    assert!(error <= HALF_TOLERANCE, "{what}: relative max error {error:.3e}");
}

fn inversion(config: &str) {
    if !has_f16(config) {
        return;
    }
    let (half, full) = (model_as(config, DType::F16), model_as(config, DType::F32));
    let (settings, half_inversion) = null_text(half, config);
    let full_inversion = reference_inversion(config);
    assert_near(&format!("{config} inverted latents"), &half_inversion.latent_t, &full_inversion.latent_t);
    let request =
        EditRequest { prompts: vec![settings.prompt.clone()], steps: settings.steps, guidance: settings.guidance };
    let reconstruct = |sd: &StableDiffusion, inversion: &Inversion| {
        sd.edit(inversion, &request, None, &ProgressBar::hidden()).unwrap()
    };
    let error = relative_max_error(
        &reconstruct(half, &half_inversion).to_vec_f32().unwrap(),
        &reconstruct(full, &full_inversion).to_vec_f32().unwrap(),
    );
    println!("{config} null-text round trip: f16 against f32, relative max error {error:.3e} (tolerance {ROUND_TRIP_TOLERANCE:.0e})");
    assert!(error <= ROUND_TRIP_TOLERANCE, "{config} round trip: relative max error {error:.3e}");
}

fn edits(config: &str) {
    if !has_f16(config) {
        return;
    }
    let golden = Golden::read_files(&edit_fixture_dir(config), "edits");
    let inversion = reference_inversion(config);
    for (name, case) in golden.get(&["cases"]).as_object().unwrap() {
        let spec = spec_of(&case["spec"]);
        let run = |sd: &StableDiffusion| {
            let mut controller = EditController::new(&spec, sd.tokenizer(), sd.gpu()).unwrap();
            let prompts = std::iter::once(&spec.source_prompt).chain(&spec.target_prompts).cloned().collect();
            let request = EditRequest { prompts, steps: spec.num_steps, guidance: 7.5 };
            sd.edit(&inversion, &request, Some(&mut controller), &ProgressBar::hidden()).unwrap()
        };
        let reference = &golden.values(&format!("{name}.latents")).1;
        let error = relative_max_error(&run(model_as(config, DType::F16)).to_vec_f32().unwrap(), reference);
        println!("{config} {name}: f16 against the f32 golden, relative max error {error:.3e} (tolerance {HALF_TOLERANCE:.0e})");
        assert!(error <= HALF_TOLERANCE, "{config} {name}: relative max error {error:.3e}");
    }
}

#[test]
fn tiny_a_null_text_inversion_at_f16() {
    inversion("tiny-a");
}

#[test]
fn tiny_b_null_text_inversion_at_f16() {
    inversion("tiny-b");
}

#[test]
fn tiny_a_edits_at_f16() {
    edits("tiny-a");
}

#[test]
fn tiny_b_edits_at_f16() {
    edits("tiny-b");
}
