//! Component configs: the presets against the published SD v1.5 config files, the tiny fixture
//! folders written by diffusers 0.43 / transformers 5, and every rejection naming its key.

use std::path::{Path, PathBuf};

use lfvoid::diffusion::config::{
    BetaSchedule, DdimConfig, ModelIndex, PredictionType, SchedulerOrigin, StableDiffusionConfig, TextEncoderConfig,
    TimestepSpacing, UNetConfig, VaeConfig,
};
use lfvoid::diffusion::DiffusionError;
use serde_json::{json, Value};

fn published(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/configs/sd-v1-5").join(file)
}

fn published_text(file: &str) -> String {
    std::fs::read_to_string(published(file)).unwrap()
}

/// The published file with `key` set to `value`, as text.
fn edited(file: &str, key: &str, value: Value) -> String {
    let mut config: Value = serde_json::from_str(&published_text(file)).unwrap();
    config[key] = value;
    config.to_string()
}

/// The published scheduler config turned into the DDIM config diffusers writes for it.
fn ddim_text() -> String {
    published_text("scheduler/scheduler_config.json").replace("PNDMScheduler", "DDIMScheduler")
}

/// Parses `text` as the config `file` holds.
fn parse(file: &str, text: &str) -> Result<(), DiffusionError> {
    match file {
        "model_index.json" => ModelIndex::from_json(text, file).map(drop),
        "unet/config.json" => UNetConfig::from_json(text, file).map(drop),
        "vae/config.json" => VaeConfig::from_json(text, file).map(drop),
        "text_encoder/config.json" => TextEncoderConfig::from_json(text, file).map(drop),
        "scheduler/scheduler_config.json" => DdimConfig::from_json(text, file).map(drop),
        other => panic!("no parser for {other}"),
    }
}

#[test]
fn presets_match_the_published_v1_5_configs() {
    assert_eq!(UNetConfig::from_file(&published("unet/config.json")).unwrap(), UNetConfig::sd_v1_5());
    assert_eq!(VaeConfig::from_file(&published("vae/config.json")).unwrap(), VaeConfig::sd_v1_5());
    assert_eq!(
        TextEncoderConfig::from_file(&published("text_encoder/config.json")).unwrap(),
        TextEncoderConfig::sd_v1_5()
    );
    assert_eq!(DdimConfig::from_json(&ddim_text(), "ddim").unwrap(), DdimConfig::sd_v1_5());
    let preset = StableDiffusionConfig::sd_v1_5();
    assert_eq!(preset.unet.cross_attention_dim, preset.text_encoder.hidden_size);
}

/// SD v1.x ships a PNDMScheduler config and lists it in model_index.json: both are taken, the
/// schedule run as DDIM the way diffusers' `DDIMScheduler.from_config` builds it, and the
/// conversion is reported with the keys DDIM ignores.
#[test]
fn published_pndm_scheduler_runs_as_ddim() {
    let (config, origin) = DdimConfig::read_file(&published("scheduler/scheduler_config.json")).unwrap();
    assert_eq!(config, DdimConfig::sd_v1_5());
    assert_eq!(origin.class, "PNDMScheduler");
    let note = origin.note().expect("a converted config is reported");
    assert!(note.contains("PNDMScheduler") && note.contains("DDIMScheduler"), "{note}");
    assert!(SchedulerOrigin::native().note().is_none());

    let index = ModelIndex::from_file(&published("model_index.json")).unwrap();
    assert_eq!(index.diffusers_version.as_deref(), Some("0.6.0"));
    assert!(index.has_safety_checker);
}

/// Another class's config keeps DDIM's keys, takes DDIM's defaults for the keys it lacks or lists
/// as defaults taken, and ignores its own keys; an unknown class is refused with the list.
#[test]
fn other_scheduler_configs_convert_as_diffusers_and_unknown_classes_are_refused() {
    let euler = json!({
        "_class_name": "EulerDiscreteScheduler",
        "beta_start": 0.00085, "beta_end": 0.012, "beta_schedule": "scaled_linear",
        "num_train_timesteps": 1000, "steps_offset": 1, "use_karras_sigmas": false,
        "interpolation_type": "linear", "clip_sample": false,
        "_use_default_values": ["steps_offset"],
    });
    let (config, origin) = DdimConfig::read_json(&euler.to_string(), "euler").unwrap();
    assert_eq!(config.betas, BetaSchedule::ScaledLinear { start: 0.00085, end: 0.012 });
    assert_eq!(config.clip_sample, None, "a key DDIM knows keeps the file's value");
    assert!(config.set_alpha_to_one, "a key the file lacks takes DDIM's default, as in diffusers");
    assert_eq!(config.steps_offset, 0, "a key listed as a default taken is treated as absent");
    assert_eq!(origin.ignored_keys, ["interpolation_type", "use_karras_sigmas"]);
    assert_eq!(
        origin.defaulted_keys,
        ["trained_betas", "set_alpha_to_one", "steps_offset", "prediction_type", "timestep_spacing"]
    );

    let error = DdimConfig::from_json(r#"{"_class_name": "FlowMatchEulerDiscreteScheduler"}"#, "flow").unwrap_err();
    match &error {
        DiffusionError::UnsupportedConfig { key, supported, .. } => {
            assert_eq!(key, "_class_name");
            assert!(supported.contains("PNDMScheduler") && supported.contains("DDIMScheduler"), "{supported}");
        }
        other => panic!("unexpected {other}"),
    }
    let index = published_text("model_index.json").replace("PNDMScheduler", "FlowMatchEulerDiscreteScheduler");
    let error = ModelIndex::from_json(&index, "model_index.json").unwrap_err();
    assert!(matches!(&error, DiffusionError::UnsupportedConfig { key, .. } if key == "scheduler"), "{error}");
}

/// The tiny folders hold every key diffusers 0.43 and transformers 5 write.
#[test]
fn tiny_fixture_folders_read_as_their_architectures() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/sd");
    let a = StableDiffusionConfig::from_dir(&dir.join("tiny-a")).unwrap();
    assert_eq!(a.unet.block_out_channels, [24, 48]);
    assert_eq!((a.unet.layers_per_block, a.unet.norm_num_groups), (1, 8));
    assert_eq!(a.unet.attention_heads, [2, 2]);
    assert!(!a.unet.use_linear_projection);
    assert_eq!((a.unet.cross_attention_dim, a.text_encoder.hidden_size), (16, 16));
    assert_eq!(a.vae.block_out_channels, [8, 16, 16, 16]);
    assert_eq!(a.scheduler, DdimConfig::sd_v1_5());

    let b = StableDiffusionConfig::from_dir(&dir.join("tiny-b")).unwrap();
    assert_eq!(b.unet.attention_heads, [2, 4, 4]);
    assert_eq!((b.unet.mid_block_heads(), b.unet.up_block_heads(1), b.unet.up_block_heads(2)), (4, 4, 2));
    assert!(b.unet.use_linear_projection);
    assert_eq!((b.unet.layers_per_block, b.unet.norm_num_groups), (2, 16));
    assert_eq!((b.text_encoder.num_hidden_layers, b.text_encoder.num_attention_heads), (3, 3));
    assert_eq!((b.vae.layers_per_block, b.vae.norm_num_groups), (2, 8));
}

#[test]
fn unknown_keys_are_named_with_their_file() {
    for file in ["model_index.json", "unet/config.json", "vae/config.json", "text_encoder/config.json"] {
        let error = parse(file, &edited(file, "not_a_key", json!(1))).unwrap_err();
        match &error {
            DiffusionError::UnknownConfigKeys { source_name, keys, .. } => {
                assert_eq!((source_name.as_str(), keys.as_slice()), (file, ["not_a_key".to_string()].as_slice()));
            }
            other => panic!("{file}: unexpected {other}"),
        }
    }
    let mut scheduler: Value = serde_json::from_str(&ddim_text()).unwrap();
    scheduler["use_karras_sigmas"] = json!(true);
    let error = DdimConfig::from_json(&scheduler.to_string(), "scheduler").unwrap_err();
    assert!(error.to_string().contains("use_karras_sigmas"), "{error}");
}

/// Each (file, key, value) is valid for diffusers/transformers but not run here.
#[test]
fn unsupported_values_name_key_value_and_what_is_supported() {
    let cases = [
        ("unet/config.json", "resnet_time_scale_shift", json!("scale_shift")),
        ("unet/config.json", "class_embed_type", json!("timestep")),
        ("unet/config.json", "attention_head_dim", json!([8, 8])),
        ("unet/config.json", "attention_head_dim", json!(7)),
        ("unet/config.json", "layers_per_block", json!([2, 2, 2, 2])),
        ("unet/config.json", "cross_attention_dim", json!([768, 768, 768, 768])),
        (
            "unet/config.json",
            "down_block_types",
            json!(["SimpleCrossAttnDownBlock2D", "DownBlock2D", "DownBlock2D", "DownBlock2D"]),
        ),
        ("unet/config.json", "up_block_types", json!(["UpBlock2D"])),
        ("unet/config.json", "mid_block_type", Value::Null),
        ("unet/config.json", "norm_num_groups", json!(30)),
        ("unet/config.json", "time_embedding_type", json!("fourier")),
        ("unet/config.json", "transformer_layers_per_block", json!(2)),
        ("unet/config.json", "num_attention_heads", json!(8)),
        ("unet/config.json", "addition_embed_type", json!("text_time")),
        ("vae/config.json", "shift_factor", json!(0.1159)),
        ("vae/config.json", "use_quant_conv", json!(false)),
        ("vae/config.json", "down_block_types", json!(["DownEncoderBlock2D"])),
        ("vae/config.json", "act_fn", json!("relu")),
        ("text_encoder/config.json", "hidden_act", json!("relu")),
        ("text_encoder/config.json", "model_type", json!("clip_vision_model")),
        ("text_encoder/config.json", "num_attention_heads", json!(7)),
        ("text_encoder/config.json", "max_position_embeddings", json!(64)),
        ("model_index.json", "unet", json!(["diffusers", "UNet2DModel"])),
        ("model_index.json", "_class_name", json!("StableDiffusionXLPipeline")),
    ];
    for (file, key, value) in cases {
        let error = parse(file, &edited(file, key, value.clone())).unwrap_err();
        assert_unsupported(&error, file, key);
    }
    let scheduler_cases = [
        ("beta_schedule", json!("squaredcos_cap_v2")),
        ("prediction_type", json!("flow")),
        ("timestep_spacing", json!("karras")),
        ("thresholding", json!(true)),
        ("rescale_betas_zero_snr", json!(true)),
        ("steps_offset", json!(1000)),
        ("trained_betas", json!([0.1, 0.2])),
        ("beta_end", json!(0.0001)),
    ];
    for (key, value) in scheduler_cases {
        let mut config: Value = serde_json::from_str(&ddim_text()).unwrap();
        config[key] = value;
        let file = "scheduler/scheduler_config.json";
        assert_unsupported(&DdimConfig::from_json(&config.to_string(), file).unwrap_err(), file, key);
    }
}

fn assert_unsupported(error: &DiffusionError, file: &str, expected_key: &str) {
    match error {
        DiffusionError::UnsupportedConfig { source_name, key, supported, .. } => {
            assert_eq!((source_name.as_str(), key.as_str()), (file, expected_key), "{error}");
            assert!(!supported.is_empty());
            assert!(error.to_string().contains("supported:"), "{error}");
        }
        other => panic!("{file} {expected_key}: expected UnsupportedConfig, got {other}"),
    }
}

#[test]
fn absent_keys_take_the_diffusers_defaults() {
    let unet = UNetConfig::from_json(r#"{"_class_name": "UNet2DConditionModel"}"#, "unet").unwrap();
    assert_eq!(unet.cross_attention_dim, 1280);
    assert_eq!(unet.attention_heads, [8; 4]);
    assert_eq!(unet.time_embed_dim(), 1280);
    let vae = VaeConfig::from_json(r#"{"_class_name": "AutoencoderKL"}"#, "vae").unwrap();
    assert_eq!((vae.block_out_channels.as_slice(), vae.layers_per_block), ([64].as_slice(), 1));
    let scheduler = DdimConfig::from_json(r#"{"_class_name": "DDIMScheduler"}"#, "scheduler").unwrap();
    assert_eq!(scheduler.betas, BetaSchedule::Linear { start: 0.0001, end: 0.02 });
    assert_eq!(scheduler.clip_sample, Some(1.0));
    assert!(scheduler.set_alpha_to_one);
    assert_eq!(scheduler.steps_offset, 0);
}

#[test]
fn scheduler_options_are_honoured() {
    let mut config: Value = serde_json::from_str(&ddim_text()).unwrap();
    config["prediction_type"] = json!("v_prediction");
    config["timestep_spacing"] = json!("trailing");
    config["clip_sample"] = json!(true);
    config["clip_sample_range"] = json!(2.5);
    config["trained_betas"] = json!(vec![0.01; 1000]);
    let parsed = DdimConfig::from_json(&config.to_string(), "scheduler").unwrap();
    assert_eq!(parsed.prediction_type, PredictionType::VPrediction);
    assert_eq!(parsed.timestep_spacing, TimestepSpacing::Trailing);
    assert_eq!(parsed.clip_sample, Some(2.5));
    assert_eq!(parsed.betas, BetaSchedule::Trained(vec![0.01; 1000]));
}

#[test]
fn wrong_types_and_missing_files_are_errors() {
    let error =
        UNetConfig::from_json(&edited("unet/config.json", "layers_per_block", json!("two")), "unet/config.json")
            .unwrap_err();
    assert!(matches!(&error, DiffusionError::ConfigSyntax { class: "UNet2DConditionModel", .. }), "{error}");
    let error = UNetConfig::from_file(Path::new("/nonexistent/unet/config.json")).unwrap_err();
    assert!(matches!(error, DiffusionError::Io { .. }), "{error}");
}

#[test]
fn components_must_fit_each_other() {
    let mut config = StableDiffusionConfig::sd_v1_5();
    config.check_components_fit("unet").unwrap();
    config.text_encoder.hidden_size = 1024;
    let error = config.check_components_fit("unet/config.json").unwrap_err();
    assert_unsupported(&error, "unet/config.json", "cross_attention_dim");
    let mut config = StableDiffusionConfig::sd_v1_5();
    config.vae.latent_channels = 16;
    assert_unsupported(&config.check_components_fit("unet").unwrap_err(), "unet", "in_channels");
}
