//! Bad input gives a typed error that names the file or setting: missing and corrupt weight
//! files, unsupported config values, a config that does not match its weights, over-long
//! prompts (a warning, not an error), initial latents of the wrong shape, and f16 asked of a
//! device without it.

mod diffusion_fixture;

use std::path::{Path, PathBuf};

use diffusion_fixture::{fixture_dir, gpu, Golden};
use indicatif::ProgressBar;
use lfvoid::diffusion::pipeline::StableDiffusion;
use lfvoid::diffusion::DiffusionError;
use lfvoid::jobs::generate::{generate, tokenize, write_latents, GenerateOptions};
use lfvoid::Tensor;

/// A writable copy of the tiny-a folder.
fn copy_of_tiny_a() -> tempfile::TempDir {
    fn copy(from: &Path, to: &Path) {
        std::fs::create_dir_all(to).unwrap();
        for entry in std::fs::read_dir(from).unwrap() {
            let entry = entry.unwrap();
            let target = to.join(entry.file_name());
            if entry.file_type().unwrap().is_dir() {
                copy(&entry.path(), &target);
            } else {
                std::fs::copy(entry.path(), target).unwrap();
            }
        }
    }
    let dir = tempfile::tempdir().unwrap();
    copy(&fixture_dir("tiny-a"), dir.path());
    dir
}

fn load(dir: &Path) -> Result<StableDiffusion, DiffusionError> {
    StableDiffusion::load(gpu(), dir, &ProgressBar::hidden())
}

fn load_error(dir: &Path) -> DiffusionError {
    match load(dir) {
        Ok(_) => panic!("loading {} should fail", dir.display()),
        Err(e) => e,
    }
}

fn edit_json(path: &Path, key: &str, value: serde_json::Value) {
    let mut json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    json[key] = value;
    std::fs::write(path, serde_json::to_string_pretty(&json).unwrap()).unwrap();
}

#[test]
fn missing_weight_file_names_the_folder() {
    let dir = copy_of_tiny_a();
    std::fs::remove_file(dir.path().join("unet/diffusion_pytorch_model.safetensors")).unwrap();
    let error = load_error(dir.path());
    assert!(matches!(error, DiffusionError::MissingWeightFile { .. }), "{error:?}");
    assert!(error.to_string().contains(&dir.path().join("unet").display().to_string()), "{error}");
}

#[test]
fn corrupt_weight_file_names_the_file() {
    let dir = copy_of_tiny_a();
    let file = dir.path().join("vae/diffusion_pytorch_model.safetensors");
    let bytes = std::fs::read(&file).unwrap();
    std::fs::write(&file, &bytes[..bytes.len() / 2]).unwrap();
    let error = load_error(dir.path());
    assert!(matches!(error, DiffusionError::Engine(lfvoid::Error::CorruptWeights { .. })), "{error:?}");
    assert!(error.to_string().contains(&file.display().to_string()), "{error}");
}

#[test]
fn unsupported_config_value_names_the_key() {
    let dir = copy_of_tiny_a();
    edit_json(&dir.path().join("unet/config.json"), "act_fn", "gelu".into());
    let error = load_error(dir.path());
    assert!(matches!(&error, DiffusionError::UnsupportedConfig { key, .. } if key == "act_fn"), "{error:?}");
}

#[test]
fn config_that_does_not_match_the_weights_names_the_missing_key_and_file() {
    let dir = copy_of_tiny_a();
    edit_json(&dir.path().join("unet/config.json"), "layers_per_block", 2.into());
    let error = load_error(dir.path());
    assert!(matches!(error, DiffusionError::Engine(lfvoid::Error::MissingWeight { .. })), "{error:?}");
    let message = error.to_string();
    assert!(
        message.contains("down_blocks.0.resnets.1") && message.contains("diffusion_pytorch_model.safetensors"),
        "{message}"
    );
}

#[test]
fn prompt_over_77_tokens_is_reported_by_tokenize_and_refused_by_the_pipeline() {
    let golden = Golden::read("tiny-a");
    let prompts = golden.get(&["text", "prompts"]).as_array().unwrap();
    let long = prompts.iter().map(|p| p.as_str().unwrap()).max_by_key(|p| p.len()).unwrap();
    let tokens = tokenize(&fixture_dir("tiny-a"), long).unwrap();
    let truncation = tokens.truncation.expect("the longest golden prompt does not fit in 77 tokens");
    assert!(truncation.dropped_tokens > 0);
    assert!(
        truncation.to_string().contains(&format!("last {} tokens were dropped", truncation.dropped_tokens)),
        "{truncation}"
    );
    let sd = diffusion_fixture::model("tiny-a");
    assert!(sd.encode_prompts(&["a cube".to_string()]).is_ok());
    let error = sd.encode_prompts(&["a cube".to_string(), long.to_string()]).unwrap_err();
    let DiffusionError::PromptTooLong { prompt, truncation: refused } = &error else { panic!("{error:?}") };
    assert_eq!((prompt.as_str(), *refused), (long, truncation));
    let message = error.to_string();
    assert!(
        message.contains(&format!("{} tokens long", truncation.prompt_tokens))
            && message.contains("at most 75")
            && message.contains("lfvoid tokenize"),
        "{message}"
    );
}

fn options(dir: &Path, out: PathBuf, init: Option<PathBuf>) -> GenerateOptions {
    GenerateOptions {
        model: fixture_dir("tiny-a"),
        dtype: None,
        prompt: "a cube".into(),
        negative_prompt: None,
        steps: 2,
        guidance: 7.5,
        seed: 0,
        width: 64,
        height: 64,
        batch: 1,
        eta: 0.0,
        init_latents: init,
        save_latents: Some(dir.join("latents.safetensors")),
        out,
    }
}

#[test]
fn init_latents_of_the_wrong_shape_are_refused_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let init = dir.path().join("init.safetensors");
    write_latents(&init, &Tensor::zeros(gpu(), [1, 4, 7, 7], lfvoid::DType::F32).unwrap()).unwrap();
    let out = dir.path().join("out.png");
    let hidden = ProgressBar::hidden();
    let error = generate(gpu(), &options(dir.path(), out.clone(), Some(init.clone())), &hidden, &hidden).unwrap_err();
    assert!(matches!(error, DiffusionError::InitLatents { .. }), "{error:?}");
    let message = error.to_string();
    assert!(message.contains(&init.display().to_string()) && message.contains("[1 or 1, 4, 8, 8]"), "{message}");
    assert!(!out.exists() && !dir.path().join("latents.safetensors").exists(), "no output on error");
}

#[test]
fn init_latents_without_a_latents_tensor_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let init = dir.path().join("init.safetensors");
    std::fs::write(&init, b"not a safetensors file").unwrap();
    let hidden = ProgressBar::hidden();
    let error =
        generate(gpu(), &options(dir.path(), dir.path().join("out.png"), Some(init)), &hidden, &hidden).unwrap_err();
    assert!(matches!(error, DiffusionError::InitLatents { .. }), "{error:?}");
}

#[test]
fn weights_the_config_does_not_use_are_reported_with_their_keys() {
    use lfvoid::diffusion::clip_text::ClipTextModel;
    use lfvoid::diffusion::config::TextEncoderConfig;
    use lfvoid::diffusion::weights::{load_component, Component};
    use lfvoid::nn::{GpuWeights, HostTensor, Weights};

    let dir = fixture_dir("tiny-a");
    let config = TextEncoderConfig::from_file(&dir.join("text_encoder/config.json")).unwrap();
    let mut store = load_component(&dir, Component::TextEncoder, &ProgressBar::hidden()).unwrap();
    let extra = format!("encoder.layers.{}.mlp.fc1.bias", config.num_hidden_layers);
    store
        .insert(
            extra.clone(),
            HostTensor { shape: vec![config.intermediate_size], data: vec![0.0; config.intermediate_size] },
        )
        .unwrap();
    let mut source = GpuWeights::new(gpu(), store);
    ClipTextModel::new(&mut Weights::new(&mut source), &config).unwrap();
    let error = source.finish().unwrap_err();
    assert!(
        matches!(&error, lfvoid::Error::UnusedWeights { keys, .. } if keys == std::slice::from_ref(&extra)),
        "{error:?}"
    );
}

/// On a device without SHADER_F16 (the feature left out on purpose here) models default to f32,
/// asking for f16 is refused with the fix, and so is converting a tensor to f16.
#[test]
fn without_shader_f16_models_run_at_f32_and_f16_is_refused_with_the_fix() {
    use lfvoid::gpu::{GpuOptions, WANTED_FEATURES};
    use lfvoid::jobs::precision::{model_dtype, ModelDType};
    use lfvoid::{DType, Gpu};
    let device = GpuOptions { features: WANTED_FEATURES - wgpu::Features::SHADER_F16, ..GpuOptions::default() };
    let gpu = Gpu::new(&device).unwrap();
    assert!(!gpu.features().contains(wgpu::Features::SHADER_F16));
    assert_eq!(model_dtype(&gpu, None).unwrap(), DType::F32, "the default follows the device");
    assert_eq!(model_dtype(&gpu, Some(ModelDType::F32)).unwrap(), DType::F32);
    let message = model_dtype(&gpu, Some(ModelDType::F16)).unwrap_err().to_string();
    assert!(message.contains("--dtype") && message.contains("SHADER_F16") && message.contains("f32"), "{message}");
    let message = Tensor::from_f32(&gpu, &[1.0], [1]).unwrap().to_dtype(DType::F16).unwrap_err().to_string();
    assert!(message.contains("SHADER_F16") && message.contains("--dtype f32"), "{message}");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.png");
    let options = GenerateOptions { save_latents: None, ..options(dir.path(), out.clone(), None) };
    generate(&gpu, &options, &ProgressBar::hidden(), &ProgressBar::hidden()).unwrap();
    assert!(out.is_file(), "the default run works at f32");
    let refused = GenerateOptions { dtype: Some(ModelDType::F16), ..options };
    assert!(generate(&gpu, &refused, &ProgressBar::hidden(), &ProgressBar::hidden()).is_err());
}
