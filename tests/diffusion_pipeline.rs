//! The pipeline's own choices, beyond what the diffusers fixtures pin down: seeded initial
//! latents and η noise are reproducible and depend on the seed, guidance at most 1 runs the
//! conditional branch alone, and image sizes the models cannot halve are refused.

mod diffusion_fixture;

use diffusion_fixture::{model, relative_max_error};
use indicatif::ProgressBar;
use lfvoid::diffusion::pipeline::SampleRequest;
use lfvoid::diffusion::DiffusionError;

const CONFIG: &str = "tiny-a";

/// Two steps at tiny-a's image size: enough to exercise the loop, quick on the CPU.
fn request(seed: u64, eta: f32, guidance: f32) -> SampleRequest {
    SampleRequest {
        prompts: vec!["a red cube".into()],
        steps: 2,
        seed,
        eta,
        guidance,
        size: (64, 64),
        ..SampleRequest::default()
    }
}

fn latents(request: &SampleRequest) -> Vec<f32> {
    model(CONFIG).sample(request, None, &ProgressBar::hidden()).unwrap().latents.to_vec_f32().unwrap()
}

/// Results that differ by less than this are taken as the same run (they are bit-identical when
/// reproducible); different noise moves these latents by order 1.
const DIFFERENT: f32 = 1e-2;

#[test]
fn seeded_runs_are_reproducible_and_depend_on_the_seed() {
    for eta in [0.0, 0.5] {
        let first = latents(&request(1, eta, 7.5));
        assert_eq!(first, latents(&request(1, eta, 7.5)), "eta {eta}: same seed, same latents");
        assert!(relative_max_error(&first, &latents(&request(2, eta, 7.5))) > DIFFERENT, "eta {eta}: the seed matters");
    }
}

#[test]
fn eta_adds_noise_to_the_steps() {
    let error = relative_max_error(&latents(&request(1, 0.5, 7.5)), &latents(&request(1, 0.0, 7.5)));
    assert!(error > DIFFERENT, "eta 0.5 changed the latents by only {error:e}");
}

#[test]
fn guidance_of_one_skips_the_unconditional_branch() {
    let unguided = latents(&request(1, 0.0, 1.0));
    let guided = latents(&request(1, 0.0, 7.5));
    assert!(relative_max_error(&unguided, &guided) > DIFFERENT);
}

#[test]
fn image_sizes_the_models_cannot_halve_are_refused() {
    let sd = model(CONFIG);
    let multiple = sd.vae_scale_factor() * sd.unet().size_multiple();
    let bad = SampleRequest { size: (64, 64 + multiple / 2), ..request(1, 0.0, 7.5) };
    let error = sd.sample(&bad, None, &ProgressBar::hidden()).unwrap_err();
    assert!(matches!(error, DiffusionError::Request { what: "image size", .. }), "{error:?}");
    assert!(error.to_string().contains(&format!("multiples of {multiple} on each side")), "{error}");
}
