//! Per-stage and end-to-end parity with diffusers on the tiny SD folders: every input comes from
//! golden.json / golden.safetensors (written by tools/reference in float32 on the CPU), every
//! result is compared as relative max error, max |ours − diffusers| / max |diffusers|.
//!
//! Tolerances: single stages run a few dozen float32 kernels whose summation order differs from
//! torch's, so they agree to ~1e-6; 1e-4 leaves room for other adapters' rounding (fused
//! multiply-add, other reduction trees) while still failing on any wrong layer, which moves
//! these outputs by 1e-2 or more (the weights are scaled up so every stage matters). The DDIM
//! step is a few multiply-adds: 1e-5. Full pipeline runs compound ten guided steps, with
//! guidance 7.5 amplifying the difference of two U-Net outputs: 1e-3, the bar.

mod diffusion_fixture;

use diffusion_fixture::{assert_parity, golden_unet_out, model, Golden};
use indicatif::ProgressBar;
use lfvoid::diffusion::ddim_step::ddim_step;
use lfvoid::diffusion::pipeline::SampleRequest;
use lfvoid::ops::random::RandomKey;

const STAGE_TOLERANCE: f32 = 1e-4;
const STEP_TOLERANCE: f32 = 1e-5;
const PIPELINE_TOLERANCE: f32 = 1e-3;

fn text_encoder(config: &str) {
    let golden = Golden::read(config);
    let hidden = model(config).text_encoder().forward(&golden.ids("text.input_ids")).unwrap();
    assert_parity(config, &golden, "text.last_hidden_state", &hidden, STAGE_TOLERANCE);
}

fn unet(config: &str) {
    let golden = Golden::read(config);
    let out = golden_unet_out(model(config), &golden);
    assert_parity(config, &golden, "unet.out", &out, STAGE_TOLERANCE);
}

fn vae(config: &str) {
    let golden = Golden::read(config);
    let vae = model(config).vae();
    let posterior = vae.encode(&golden.tensor("vae.image")).unwrap();
    assert_parity(config, &golden, "vae.latent_mean", &posterior.mean, STAGE_TOLERANCE);
    assert_parity(config, &golden, "vae.latent_std", &posterior.std, STAGE_TOLERANCE);
    let image = vae.decode(&golden.tensor("vae.decode_in")).unwrap();
    assert_parity(config, &golden, "vae.decode_out", &image, STAGE_TOLERANCE);

    // A posterior draw, standardised, is standard normal: with n values its mean is within
    // 4/sqrt(n) of 0 and its variance within 0.35 of 1 (four standard errors each: the sample
    // variance has standard error sqrt(2/n) = 0.088 at n = 256).
    let draw = posterior.sample(RandomKey { seed: 5, stream: 0 }).unwrap().to_vec_f32().unwrap();
    let (mean, std) = (posterior.mean.to_vec_f32().unwrap(), posterior.std.to_vec_f32().unwrap());
    let z: Vec<f32> = draw.iter().zip(&mean).zip(&std).map(|((x, m), s)| (x - m) / s).collect();
    let n = z.len() as f32;
    let (z_mean, z_var) = (z.iter().sum::<f32>() / n, z.iter().map(|v| v * v).sum::<f32>() / n);
    assert!(
        n >= 256.0 && z_mean.abs() < 4.0 / n.sqrt() && (z_var - 1.0).abs() < 0.35,
        "{config}: standardised draw mean {z_mean}, variance {z_var}"
    );
}

fn ddim(config: &str) {
    let golden = Golden::read(config);
    let sd = model(config);
    let steps = golden.get(&["ddim", "num_inference_steps"]).as_u64().unwrap() as usize;
    let timesteps: Vec<usize> = sd.scheduler().timesteps(steps).unwrap();
    let expected: Vec<usize> = golden.values("ddim.timesteps").1.iter().map(|&t| t as usize).collect();
    assert_eq!(timesteps, expected, "{config}: inference timesteps");
    let t = golden.get(&["ddim", "step_timestep"]).as_u64().unwrap() as usize;
    let (sample, eps, noise) =
        (golden.tensor("ddim.step_sample"), golden.tensor("ddim.step_eps"), golden.tensor("ddim.step_noise"));
    for (eta_key, key, noise) in [("eta", "ddim.step_prev", None), ("eta_noisy", "ddim.step_prev_eta", Some(&noise))] {
        let eta = golden.get(&["ddim", eta_key]).as_f64().unwrap() as f32;
        let coefficients = sd.scheduler().coefficients(t, steps, eta).unwrap();
        let prev = ddim_step(&coefficients, &eps, &sample, noise).unwrap();
        assert_parity(config, &golden, key, &prev, STEP_TOLERANCE);
    }
}

fn pipeline(config: &str, run: &str) {
    let golden = Golden::read(config);
    let prompts: Vec<String> = match golden.get(&[run]).get("prompts") {
        Some(list) => list.as_array().unwrap().iter().map(|p| p.as_str().unwrap().to_string()).collect(),
        None => vec![golden.get(&[run, "prompt"]).as_str().unwrap().to_string()],
    };
    let size = golden.get(&["image_size"]);
    let request = SampleRequest {
        prompts,
        negative_prompt: golden.get(&[run, "negative_prompt"]).as_str().map(str::to_string),
        steps: golden.get(&[run, "num_inference_steps"]).as_u64().unwrap() as usize,
        guidance: golden.get(&[run, "guidance_scale"]).as_f64().unwrap() as f32,
        eta: golden.get(&[run, "eta"]).as_f64().unwrap() as f32,
        seed: 0,
        size: (size["height"].as_u64().unwrap() as usize, size["width"].as_u64().unwrap() as usize),
        init_latents: Some(golden.tensor(&format!("{run}.init_latents"))),
    };
    let sample = model(config).sample(&request, None, &ProgressBar::hidden()).unwrap();
    assert_parity(config, &golden, &format!("{run}.final_latents"), &sample.latents, PIPELINE_TOLERANCE);
}

macro_rules! parity_tests {
    ($name:ident, $config:literal) => {
        mod $name {
            #[test]
            fn text_encoder_hidden_states() {
                super::text_encoder($config);
            }
            #[test]
            fn unet_epsilon() {
                super::unet($config);
            }
            #[test]
            fn vae_encode_and_decode() {
                super::vae($config);
            }
            #[test]
            fn ddim_step_eta_zero_and_noisy() {
                super::ddim($config);
            }
            #[test]
            fn pipeline_with_negative_prompt() {
                super::pipeline($config, "pipe");
            }
            #[test]
            fn pipeline_batch_of_two() {
                super::pipeline($config, "pipe2");
            }
        }
    };
}

parity_tests!(tiny_a, "tiny-a");

/// tiny-a as an original CompVis single-file checkpoint gives the folder's U-Net and VAE outputs.
#[test]
fn single_file_checkpoint_matches_the_folder() {
    use lfvoid::diffusion::pipeline::StableDiffusion;
    let config = "tiny-a";
    let golden = Golden::read(config);
    let checkpoint = diffusion_fixture::fixture_dir("tiny-a-single.safetensors");
    let sd = StableDiffusion::load_single_file(
        diffusion_fixture::gpu(),
        &checkpoint,
        &diffusion_fixture::fixture_dir(config),
        &ProgressBar::hidden(),
    )
    .unwrap();
    let hidden = sd.text_encoder().forward(&golden.ids("text.input_ids")).unwrap();
    assert_parity(config, &golden, "text.last_hidden_state", &hidden, STAGE_TOLERANCE);
    let out = golden_unet_out(&sd, &golden);
    assert_parity(config, &golden, "unet.out", &out, STAGE_TOLERANCE);
    let image = sd.vae().decode(&golden.tensor("vae.decode_in")).unwrap();
    assert_parity(config, &golden, "vae.decode_out", &image, STAGE_TOLERANCE);
}
parity_tests!(tiny_b, "tiny-b");
