//! DDIM scheduler: schedule, timesteps and steps against diffusers' golden values, and the step
//! formulas' consistency across prediction types.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use lfvoid::diffusion::config::{BetaSchedule, DdimConfig, PredictionType, StableDiffusionConfig, TimestepSpacing};
use lfvoid::diffusion::ddim::DdimScheduler;
use lfvoid::diffusion::DiffusionError;
use lfvoid::nn::{read_tensors, HostTensor};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/sd").join(name)
}

fn golden(name: &str) -> (BTreeMap<String, HostTensor>, serde_json::Value) {
    let tensors = read_tensors(&fixture(name).join("golden.safetensors"), |k| k.starts_with("ddim.")).unwrap().tensors;
    let json = std::fs::read_to_string(fixture(name).join("golden.json")).unwrap();
    (tensors, serde_json::from_str(&json).unwrap())
}

/// max |a − b| / max |b|.
fn relative_max_error(ours: &[f32], theirs: &[f32]) -> f32 {
    assert_eq!(ours.len(), theirs.len());
    let scale = theirs.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    let error = ours.iter().zip(theirs).fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
    error / scale
}

fn scheduler_of(name: &str) -> DdimScheduler {
    DdimScheduler::new(&StableDiffusionConfig::from_dir(&fixture(name)).unwrap().scheduler).unwrap()
}

/// Both folders: ᾱ, the 10 timesteps and one step at eta 0 and 0.5 as diffusers computes them.
/// ᾱ is a float32 cumulative product whose inputs may differ from torch's vectorised linspace by
/// an ulp: a few ulps of 1, 5e-7 relative (measured 6e-8). A step is a few float32 multiply-adds
/// of O(1) values: 2e-6 relative, about 16 ulps (measured 1.5e-7).
#[test]
fn matches_diffusers_golden_values() {
    for name in ["tiny-a", "tiny-b"] {
        let (tensors, json) = golden(name);
        let scheduler = scheduler_of(name);
        let alphas = &tensors["ddim.alphas_cumprod"].data;
        let error = relative_max_error(scheduler.alphas_cumprod(), alphas);
        assert!(error <= 5e-7, "{name}: alphas_cumprod error {error}");

        let steps = json["ddim"]["num_inference_steps"].as_u64().unwrap() as usize;
        let timesteps = scheduler.timesteps(steps).unwrap();
        let expected: Vec<usize> = tensors["ddim.timesteps"].data.iter().map(|&t| t as usize).collect();
        assert_eq!(timesteps, expected, "{name}");

        let t = json["ddim"]["step_timestep"].as_u64().unwrap() as usize;
        let sample = &tensors["ddim.step_sample"].data;
        let eps = &tensors["ddim.step_eps"].data;
        let coefficients = scheduler.coefficients(t, steps, 0.0).unwrap();
        assert_eq!(coefficients.prev_timestep, json["ddim"]["step_prev_timestep"].as_i64().unwrap());
        let prev = DdimScheduler::step(&coefficients, eps, sample, None).unwrap();
        let error = relative_max_error(&prev, &tensors["ddim.step_prev"].data);
        assert!(error <= 2e-6, "{name}: eta 0 step error {error}");

        let eta = json["ddim"]["eta_noisy"].as_f64().unwrap() as f32;
        let noisy = scheduler.coefficients(t, steps, eta).unwrap();
        let noise = &tensors["ddim.step_noise"].data;
        let prev = DdimScheduler::step(&noisy, eps, sample, Some(noise)).unwrap();
        let error = relative_max_error(&prev, &tensors["ddim.step_prev_eta"].data);
        assert!(error <= 2e-6, "{name}: eta {eta} step error {error}");
    }
}

fn config_with(spacing: TimestepSpacing, steps_offset: usize) -> DdimConfig {
    DdimConfig { timestep_spacing: spacing, steps_offset, ..DdimConfig::sd_v1_5() }
}

/// Expected values are numpy's, as diffusers' set_timesteps computes them.
#[test]
fn timestep_spacings_follow_diffusers() {
    let timesteps =
        |spacing, offset, n| DdimScheduler::new(&config_with(spacing, offset)).unwrap().timesteps(n).unwrap();
    assert_eq!(timesteps(TimestepSpacing::Leading, 1, 10), [901, 801, 701, 601, 501, 401, 301, 201, 101, 1]);
    assert_eq!(timesteps(TimestepSpacing::Leading, 0, 3), [666, 333, 0]);
    assert_eq!(timesteps(TimestepSpacing::Trailing, 1, 10), [999, 899, 799, 699, 599, 499, 399, 299, 199, 99]);
    assert_eq!(timesteps(TimestepSpacing::Trailing, 0, 3), [999, 666, 332]);
    assert_eq!(timesteps(TimestepSpacing::Linspace, 0, 10), [999, 888, 777, 666, 555, 444, 333, 222, 111, 0]);
    assert_eq!(timesteps(TimestepSpacing::Linspace, 0, 4), [999, 666, 333, 0]);
}

/// With x_t = √ᾱ·x0 + √(1−ᾱ)·ε, every prediction type names the same (x0, ε), so an eta-0 step
/// must land on √ᾱ_prev·x0 + √(1−ᾱ_prev)·ε for each; float32 rounding of O(1) values: 1e-5.
#[test]
fn prediction_types_agree_on_the_same_signal() {
    let x0: Vec<f32> = (0..64).map(|i| ((i as f32) * 0.37).sin()).collect();
    let eps: Vec<f32> = (0..64).map(|i| ((i as f32) * 0.91).cos()).collect();
    let base = DdimScheduler::new(&DdimConfig::sd_v1_5()).unwrap();
    let (t, prev_t) = (501usize, 401usize);
    let (a, a_prev) = (base.alphas_cumprod()[t], base.alphas_cumprod()[prev_t]);
    let x_t: Vec<f32> = x0.iter().zip(&eps).map(|(x, e)| a.sqrt() * x + (1.0 - a).sqrt() * e).collect();
    let expected: Vec<f32> = x0.iter().zip(&eps).map(|(x, e)| a_prev.sqrt() * x + (1.0 - a_prev).sqrt() * e).collect();
    let outputs = [
        (PredictionType::Epsilon, eps.clone()),
        (PredictionType::VPrediction, x0.iter().zip(&eps).map(|(x, e)| a.sqrt() * e - (1.0 - a).sqrt() * x).collect()),
        (PredictionType::Sample, x0.clone()),
    ];
    for (prediction_type, output) in outputs {
        let scheduler = DdimScheduler::new(&DdimConfig { prediction_type, ..DdimConfig::sd_v1_5() }).unwrap();
        let c = scheduler.coefficients(t, 10, 0.0).unwrap();
        assert_eq!(c.prev_timestep, prev_t as i64);
        let prev = DdimScheduler::step(&c, &output, &x_t, None).unwrap();
        let error = relative_max_error(&prev, &expected);
        assert!(error <= 1e-5, "{prediction_type:?}: error {error}");
    }
}

#[test]
fn last_step_uses_the_final_alpha() {
    let sample = [0.5f32, -1.0, 2.0];
    let eps = [0.1f32, 0.2, -0.3];
    // set_alpha_to_one: ᾱ_prev = 1 past the end, so the step returns x0 itself.
    let to_one = DdimScheduler::new(&DdimConfig { set_alpha_to_one: true, ..DdimConfig::sd_v1_5() }).unwrap();
    let c = to_one.coefficients(1, 10, 0.0).unwrap();
    assert_eq!(c.prev_timestep, -99);
    assert_eq!((c.sqrt_alpha_prev, c.direction), (1.0, 0.0));
    // SD 1.x: ᾱ_prev = ᾱ₀ instead.
    let sd = DdimScheduler::new(&DdimConfig::sd_v1_5()).unwrap();
    let c = sd.coefficients(1, 10, 0.0).unwrap();
    assert_eq!(c.sqrt_alpha_prev, sd.alphas_cumprod()[0].sqrt());
    let prev = DdimScheduler::step(&c, &eps, &sample, None).unwrap();
    assert!(prev.iter().zip(&sample).all(|(p, s)| (p - s).abs() > 1e-6), "the step moves the sample");
}

#[test]
fn clip_sample_clamps_the_predicted_x0() {
    let config = DdimConfig { clip_sample: Some(1.0), ..DdimConfig::sd_v1_5() };
    let c = DdimScheduler::new(&config).unwrap().coefficients(1, 10, 0.0).unwrap();
    // eps = 0: x0 = x / √ᾱ ≈ 10 → clamped to 1, so x_prev = √ᾱ_prev · 1.
    let prev = DdimScheduler::step(&c, &[0.0], &[10.0], None).unwrap();
    assert!((prev[0] - c.sqrt_alpha_prev).abs() < 1e-6, "{prev:?}");
}

#[test]
fn bad_step_arguments_are_errors() {
    let too_short = DdimConfig { betas: BetaSchedule::Trained(vec![0.01; 10]), ..DdimConfig::sd_v1_5() };
    assert!(matches!(DdimScheduler::new(&too_short), Err(DiffusionError::Schedule { .. })));
    let scheduler = DdimScheduler::new(&DdimConfig::sd_v1_5()).unwrap();
    assert!(matches!(scheduler.timesteps(0), Err(DiffusionError::Schedule { .. })));
    assert!(matches!(scheduler.timesteps(1001), Err(DiffusionError::Schedule { .. })));
    // steps_offset 1 with 1000 steps would ask for timestep 1000.
    assert!(matches!(scheduler.timesteps(1000), Err(DiffusionError::Schedule { .. })));
    assert!(matches!(scheduler.coefficients(1000, 10, 0.0), Err(DiffusionError::Schedule { .. })));
    assert!(matches!(scheduler.coefficients(901, 10, 1.5), Err(DiffusionError::Schedule { .. })));
    let noisy = scheduler.coefficients(901, 10, 0.5).unwrap();
    assert!(matches!(DdimScheduler::step(&noisy, &[0.0], &[0.0], None), Err(DiffusionError::Schedule { .. })));
    let plain = scheduler.coefficients(901, 10, 0.0).unwrap();
    assert!(matches!(
        DdimScheduler::step(&plain, &[0.0, 1.0], &[0.0], None),
        Err(DiffusionError::StepLength { name: "model_output", expected: 1, found: 2 })
    ));
}
