//! `lfvoid generate` and `lfvoid tokenize` end to end: the built binary on tiny-a reproduces
//! diffusers' final latents from the golden initial latents, at f32 and at f16 (where the adapter
//! has SHADER_F16), and writes a PNG of the image size.

mod diffusion_fixture;

use std::process::Command;

use diffusion_fixture::{fixture_dir, relative_max_error, Golden};
use safetensors::tensor::{Dtype, TensorView};
use safetensors::SafeTensors;

/// The pipeline run's tolerance, as in diffusion_parity.rs: ten guided steps, 1e-3 relative.
const PIPELINE_TOLERANCE: f32 = 1e-3;

/// The same run at f16, as in diffusion_half.rs: 2e-2 relative.
const HALF_TOLERANCE: f32 = 2e-2;

fn lfvoid() -> Command {
    Command::new(env!("CARGO_BIN_EXE_lfvoid"))
}

#[test]
fn generate_reproduces_the_golden_final_latents_and_writes_a_png() {
    generate_matches_the_golden("f32", PIPELINE_TOLERANCE);
}

#[test]
fn generate_at_half_precision_stays_near_the_golden_final_latents() {
    if !diffusion_fixture::gpu().features().contains(wgpu::Features::SHADER_F16) {
        eprintln!("skipped: the adapter has no SHADER_F16");
        return;
    }
    generate_matches_the_golden("f16", HALF_TOLERANCE);
}

fn generate_matches_the_golden(dtype: &str, tolerance: f32) {
    let golden = Golden::read("tiny-a");
    let dir = tempfile::tempdir().unwrap();
    let (shape, init) = golden.values("pipe.init_latents");
    let init_path = dir.path().join("init.safetensors");
    let view = TensorView::new(Dtype::F32, shape.clone(), bytemuck::cast_slice(init)).unwrap();
    std::fs::write(&init_path, safetensors::tensor::serialize([("latents", view)], None).unwrap()).unwrap();
    let (out, latents) = (dir.path().join("out.png"), dir.path().join("final.safetensors"));
    let profile = dir.path().join("profile.json");
    let size = golden.get(&["image_size"]);
    let output = lfvoid()
        .arg("generate")
        .args(["--dtype", dtype])
        .arg("--profile")
        .arg(&profile)
        .arg("--model")
        .arg(fixture_dir("tiny-a"))
        .args(["--prompt", golden.get(&["pipe", "prompt"]).as_str().unwrap()])
        .args(["--negative-prompt", golden.get(&["pipe", "negative_prompt"]).as_str().unwrap()])
        .args(["--steps", &golden.get(&["pipe", "num_inference_steps"]).to_string()])
        .args(["--guidance", &golden.get(&["pipe", "guidance_scale"]).to_string()])
        .args(["--width", &size["width"].to_string(), "--height", &size["height"].to_string()])
        .arg("--init-latents")
        .arg(&init_path)
        .arg("--save-latents")
        .arg(&latents)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "generate failed: {stderr}");
    assert!(stderr.contains("peak GPU memory"), "{stderr}");
    let profile: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&profile).unwrap()).unwrap();
    assert_eq!(&profile["unet_calls"], golden.get(&["pipe", "num_inference_steps"]), "{profile}");
    // A U-Net call dispatches at least one kernel per layer (convs, norms, attention: dozens).
    assert!(profile["dispatches_per_unet_call"].as_f64().unwrap() > 30.0, "{profile}");
    let (peak, allocated) =
        (profile["peak_device_bytes"].as_u64().unwrap(), profile["bytes_allocated"].as_u64().unwrap());
    assert!(0 < peak && peak <= allocated, "the peak is made of allocated buffers: {profile}");

    let bytes = std::fs::read(&latents).unwrap();
    let file = SafeTensors::deserialize(&bytes).unwrap();
    let saved = file.tensor("latents").unwrap();
    let (golden_shape, golden_final) = golden.values("pipe.final_latents");
    assert_eq!(saved.shape(), golden_shape.as_slice());
    let values: Vec<f32> = saved.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    let error = relative_max_error(&values, golden_final);
    println!("CLI final latents at {dtype}: relative max error {error:.3e} (tolerance {tolerance:.0e})");
    assert!(error <= tolerance, "relative max error {error:e}");

    let written = image::ImageReader::open(&out).unwrap().decode().unwrap();
    assert_eq!(
        (u64::from(written.width()), u64::from(written.height())),
        (size["width"].as_u64().unwrap(), size["height"].as_u64().unwrap())
    );
    assert_eq!(written.color(), image::ColorType::Rgb8);
}

#[test]
fn generate_with_a_bad_model_folder_fails_with_a_message_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.png");
    let output = lfvoid()
        .arg("generate")
        .arg("--model")
        .arg(dir.path())
        .args(["--prompt", "a cube"])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains(&dir.path().display().to_string()), "{stderr}");
    assert!(!out.exists());
}

#[test]
fn tokenize_prints_the_golden_ids_and_warns_on_truncation() {
    let golden = Golden::read("tiny-a");
    let prompts = golden.get(&["text", "prompts"]).as_array().unwrap();
    let ids = golden.ids_values("text.input_ids");
    for (i, prompt) in prompts.iter().enumerate() {
        let output = lfvoid()
            .arg("tokenize")
            .arg("--model")
            .arg(fixture_dir("tiny-a"))
            .args(["--prompt", prompt.as_str().unwrap()])
            .output()
            .unwrap();
        assert!(output.status.success());
        let printed: Vec<u32> = serde_json::from_slice(&output.stdout).unwrap();
        assert_eq!(printed, ids[i * 77..(i + 1) * 77], "prompt {i}");
        let warned = String::from_utf8_lossy(&output.stderr).contains("tokens were dropped");
        let cut = lfvoid::jobs::generate::tokenize(&fixture_dir("tiny-a"), prompt.as_str().unwrap())
            .unwrap()
            .truncation
            .is_some();
        assert_eq!(warned, cut, "prompt {i}: a warning exactly when the prompt was cut");
    }
}
