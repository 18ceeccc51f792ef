//! `lfvoid ip2p` end to end on a tiny random InstructPix2Pix folder (tests/fixtures/ip2p, written
//! by tools/reference/make_ip2p_golden.py with diffusers' `StableDiffusionInstructPix2PixPipeline`):
//! the source's latents and the final latents of a ten-step run with text and image guidance
//! from the golden initial latents, and the errors of a model of the other kind.
//!
//! Tolerances: the source's latents are one VAE encode, a stage as in diffusion_parity.rs: 1e-4.
//! The run compounds ten guided steps with guidance 7.5 and 1.5 amplifying differences of U-Net
//! outputs: 1e-3, the text-to-image pipeline's bar. The fixture script checks that image guidance
//! 1 instead of 1.5, text guidance 1 instead of 7.5, or a mirrored source each move the final
//! latents by more than 1e-2, so a wrong branch or a wrong image cannot pass.

mod diffusion_fixture;

use std::path::{Path, PathBuf};
use std::process::Command;

use diffusion_fixture::{fixture_dir, gpu, relative_max_error, Golden};
use indicatif::ProgressBar;
use lfvoid::diffusion::image::RgbImage;
use lfvoid::diffusion::pipeline::StableDiffusion;
use safetensors::tensor::{Dtype, TensorView};
use safetensors::SafeTensors;

const STAGE_TOLERANCE: f32 = 1e-4;
const PIPELINE_TOLERANCE: f32 = 1e-3;

/// tests/fixtures/ip2p: the folder's own parts, source.png and golden.*.
fn ip2p_fixture() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/ip2p")
}

/// The whole InstructPix2Pix folder in `dir`: the fixture's U-Net, scheduler and model index with
/// the text encoder, tokenizer and VAE of tiny-a (golden.json's `shared_parts`).
fn assemble(dir: &Path, golden: &Golden) -> PathBuf {
    let model = dir.join("model");
    let copy_dir = |from: &Path, to: &Path| {
        std::fs::create_dir_all(to).unwrap();
        for entry in std::fs::read_dir(from).unwrap() {
            let entry = entry.unwrap();
            std::fs::copy(entry.path(), to.join(entry.file_name())).unwrap();
        }
    };
    for part in ["unet", "scheduler"] {
        copy_dir(&ip2p_fixture().join(part), &model.join(part));
    }
    std::fs::copy(ip2p_fixture().join("model_index.json"), model.join("model_index.json")).unwrap();
    for part in golden.get(&["shared_parts"]).as_array().unwrap() {
        let part = part.as_str().unwrap();
        copy_dir(&fixture_dir("tiny-a").join(part), &model.join(part));
    }
    model
}

fn lfvoid() -> Command {
    Command::new(env!("CARGO_BIN_EXE_lfvoid"))
}

fn write_latents(path: &Path, (shape, values): &(Vec<usize>, Vec<f32>)) {
    let view = TensorView::new(Dtype::F32, shape.clone(), bytemuck::cast_slice(values)).unwrap();
    std::fs::write(path, safetensors::tensor::serialize([("latents", view)], None).unwrap()).unwrap();
}

fn read_latents(path: &Path) -> (Vec<usize>, Vec<f32>) {
    let bytes = std::fs::read(path).unwrap();
    let file = SafeTensors::deserialize(&bytes).unwrap();
    let saved = file.tensor("latents").unwrap();
    let values = saved.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    (saved.shape().to_vec(), values)
}

#[test]
fn ip2p_reproduces_diffusers_final_latents_and_writes_a_png() {
    ip2p_matches_the_golden("f32", PIPELINE_TOLERANCE);
}

/// The f16 run against the same golden: 2e-2 relative, as diffusion_half.rs holds sampling.
#[test]
fn ip2p_at_half_precision_stays_near_diffusers_final_latents() {
    if !gpu().features().contains(wgpu::Features::SHADER_F16) {
        eprintln!("skipped: the adapter has no SHADER_F16");
        return;
    }
    ip2p_matches_the_golden("f16", 2e-2);
}

fn ip2p_matches_the_golden(dtype: &str, tolerance: f32) {
    let golden = Golden::read_files(&ip2p_fixture(), "golden");
    let dir = tempfile::tempdir().unwrap();
    let model = assemble(dir.path(), &golden);
    let init = dir.path().join("init.safetensors");
    write_latents(&init, golden.values("init_latents"));
    let (out, latents) = (dir.path().join("out.png"), dir.path().join("final.safetensors"));
    let output = lfvoid()
        .arg("ip2p")
        .args(["--dtype", dtype])
        .arg("--model")
        .arg(&model)
        .arg("--image")
        .arg(ip2p_fixture().join(golden.get(&["source"]).as_str().unwrap()))
        .args(["--instruction", golden.get(&["instruction"]).as_str().unwrap()])
        .args(["--steps", &golden.get(&["num_inference_steps"]).to_string()])
        .args(["--guidance", &golden.get(&["guidance_scale"]).to_string()])
        .args(["--image-guidance", &golden.get(&["image_guidance_scale"]).to_string()])
        .arg("--init-latents")
        .arg(&init)
        .arg("--save-latents")
        .arg(&latents)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "ip2p failed: {stderr}");

    let (shape, values) = read_latents(&latents);
    let (golden_shape, golden_final) = golden.values("final_latents");
    assert_eq!(&shape, golden_shape);
    let error = relative_max_error(&values, golden_final);
    println!("ip2p final latents at {dtype}: relative max error {error:.3e} (tolerance {tolerance:.0e})");
    assert!(error <= tolerance, "relative max error {error:e}");

    let written = RgbImage::read_png(&out).unwrap();
    let size = golden.get(&["image_size"]);
    assert_eq!(
        (written.width as u64, written.height as u64),
        (size["width"].as_u64().unwrap(), size["height"].as_u64().unwrap())
    );
}

#[test]
fn the_source_latents_are_the_unscaled_posterior_mode() {
    let golden = Golden::read_files(&ip2p_fixture(), "golden");
    let dir = tempfile::tempdir().unwrap();
    let sd = StableDiffusion::load(gpu(), &assemble(dir.path(), &golden), &ProgressBar::hidden()).unwrap();
    let source = RgbImage::read_png(&ip2p_fixture().join("source.png")).unwrap();
    let latents = sd.image_latents(&source).unwrap();
    let (shape, reference) = golden.values("image_latents");
    assert_eq!(latents.dims(), shape.as_slice());
    let error = relative_max_error(&latents.to_vec_f32().unwrap(), reference);
    println!("ip2p image latents: relative max error {error:.3e} (tolerance {STAGE_TOLERANCE:.0e})");
    assert!(error <= STAGE_TOLERANCE, "relative max error {error:e}");
}

#[test]
fn each_command_refuses_the_other_kind_of_model() {
    let golden = Golden::read_files(&ip2p_fixture(), "golden");
    let dir = tempfile::tempdir().unwrap();
    let model = assemble(dir.path(), &golden);
    let out = dir.path().join("out.png");
    let source = ip2p_fixture().join("source.png");
    let text_to_image = fixture_dir("tiny-a");
    let ip2p = lfvoid()
        .args(["ip2p", "--steps", "1", "--instruction", "x", "--image"])
        .arg(&source)
        .arg("--model")
        .arg(&text_to_image)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&ip2p.stderr);
    assert!(!ip2p.status.success() && stderr.contains("reads no source image"), "{stderr}");
    let generate = lfvoid()
        .args(["generate", "--steps", "1", "--prompt", "x", "--width", "64", "--height", "64", "--model"])
        .arg(&model)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&generate.stderr);
    assert!(!generate.status.success() && stderr.contains("lfvoid ip2p"), "{stderr}");
    assert!(!out.exists(), "a refused run wrote {}", out.display());
}

#[test]
fn goals_by_instruction_write_the_goal_set_layout_as_ip2p_edits() {
    let golden = Golden::read_files(&ip2p_fixture(), "golden");
    let dir = tempfile::tempdir().unwrap();
    let model = assemble(dir.path(), &golden);
    let sources = dir.path().join("sources");
    std::fs::create_dir_all(&sources).unwrap();
    for name in ["a.png", "b.png"] {
        std::fs::copy(ip2p_fixture().join("source.png"), sources.join(name)).unwrap();
    }
    let out = dir.path().join("goals");
    let path = |p: &Path| p.to_str().unwrap().to_string();
    let goals = |model: &Path, extra: &[&str]| {
        let (model, sources, out) = (path(model), path(&sources), path(&out));
        let mut args = vec!["goals", "--preset", "led-sim", "--model", &model, "--images", &sources, "--out", &out];
        args.extend_from_slice(&["--steps", "3", "--seed", "5"]);
        args.extend_from_slice(extra);
        lfvoid().args(&args).output().unwrap()
    };
    let instruction = ["--method", "ip2p", "--instruction", "turn the light green"];
    let output = goals(&model, &instruction);
    assert!(output.status.success(), "goals failed: {}", String::from_utf8_lossy(&output.stderr));
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    let parameters = &manifest["parameters"];
    assert_eq!(parameters["method"], "ip2p", "{manifest}");
    assert_eq!(parameters["instruct"]["instruction"], "turn the light green");
    assert_eq!(parameters["instruct"]["image_guidance"], 1.5);
    assert_eq!(parameters["timesteps"].as_array().map(Vec::len), Some(3));
    for name in ["a.png", "b.png"] {
        let entry = &manifest["images"][name];
        assert_eq!(entry["goal"], name, "{manifest}");
        assert!(entry["inversion"].is_null() && entry["error"].is_null(), "{entry}");
        assert_eq!(RgbImage::read_png(&out.join("84").join(name)).unwrap().width, 84);
    }
    assert!(!out.join("inversions").exists(), "nothing is inverted");

    // Each goal is exactly what `lfvoid ip2p` makes of its source with the same settings.
    let single = dir.path().join("single.png");
    let output = lfvoid()
        .args(["ip2p", "--model", &path(&model), "--image", &path(&sources.join("a.png"))])
        .args(["--instruction", "turn the light green", "--steps", "3", "--seed", "5", "--out", &path(&single)])
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    assert_eq!(std::fs::read(&single).unwrap(), std::fs::read(out.join("a.png")).unwrap());

    let refused = |model: &Path, extra: &[&str], says: &str| {
        let output = goals(model, extra);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success() && stderr.contains(says), "{extra:?}: {stderr}");
    };
    refused(&model, &["--method", "ip2p"], "needs --instruction");
    refused(&model, &["--instruction", "x"], "--instruction is for --method ip2p");
    refused(&fixture_dir("tiny-a"), &instruction, "needs an InstructPix2Pix folder");
    refused(&model, &[], "--method ip2p --instruction");
}
