//! `lfvoid invert`, `edit`, `attn-maps` and `goals` end to end on a tiny folder as downloaded (its scheduler
//! config a PNDMScheduler one, as SD 1.x ships): the files each writes, a rerun that skips what is
//! done, and the errors a user meets first.

mod diffusion_fixture;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use diffusion_fixture::fixture_dir;

fn lfvoid(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lfvoid")).args(args).env_remove("RUST_BACKTRACE").output().unwrap()
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// tiny-a copied with the scheduler config (and model_index entry) of a published SD 1.x folder.
fn downloaded_folder(dir: &Path) -> PathBuf {
    let model = dir.join("tiny-pndm");
    let source = fixture_dir("tiny-a");
    for sub in ["unet", "vae", "text_encoder", "tokenizer", "scheduler"] {
        std::fs::create_dir_all(model.join(sub)).unwrap();
        for file in std::fs::read_dir(source.join(sub)).unwrap() {
            let file = file.unwrap().path();
            std::fs::copy(&file, model.join(sub).join(file.file_name().unwrap())).unwrap();
        }
    }
    let index = std::fs::read_to_string(source.join("model_index.json")).unwrap();
    std::fs::write(model.join("model_index.json"), index.replace("DDIMScheduler", "PNDMScheduler")).unwrap();
    let published = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/configs/sd-v1-5/scheduler");
    std::fs::copy(published.join("scheduler_config.json"), model.join("scheduler/scheduler_config.json")).unwrap();
    model
}

fn sources() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/inversion/tiny-a")
}

fn png_size(path: &Path) -> (u32, u32) {
    image::image_dimensions(path).unwrap()
}

#[test]
fn invert_then_edit_on_a_folder_as_downloaded() {
    let dir = tempfile::tempdir().unwrap();
    let model = downloaded_folder(dir.path());
    let (model, src) = (model.to_str().unwrap(), sources());
    let inversion = dir.path().join("source0.safetensors");
    let output = lfvoid(&[
        "invert",
        "--model",
        model,
        "--image",
        src.join("source0.png").to_str().unwrap(),
        "--prompt",
        "A red cylinder on a white table",
        "--steps",
        "3",
        "--inner-steps",
        "2",
        "--out",
        inversion.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "invert failed: {}", stderr(&output));
    assert!(stderr(&output).contains("PNDMScheduler config run as DDIMScheduler"), "{}", stderr(&output));

    let (goal, source) = (dir.path().join("goal.png"), dir.path().join("source.png"));
    let latents = dir.path().join("latents.safetensors");
    let profile = dir.path().join("profile.json");
    let output = lfvoid(&[
        "edit",
        "--model",
        model,
        "--inversion",
        inversion.to_str().unwrap(),
        "--prompt",
        "A red cylinder on a white table",
        "--target-prompt",
        "A green cylinder on a white table",
        "--steps",
        "3",
        "--reweight",
        "green=2",
        "--self-steps",
        "1",
        "--save-source",
        source.to_str().unwrap(),
        "--save-latents",
        latents.to_str().unwrap(),
        "--profile",
        profile.to_str().unwrap(),
        "--out",
        goal.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "edit failed: {}", stderr(&output));
    let counts: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&profile).unwrap()).unwrap();
    assert_eq!(counts["unet_calls"], 3, "{counts}");
    // A guided U-Net call over both branches dispatches dozens of kernels, and the controller more.
    assert!(counts["dispatches_per_unet_call"].as_f64().unwrap() > 30.0, "{counts}");
    assert_eq!(png_size(&goal), (64, 64));
    assert_eq!(png_size(&source), (64, 64));
    assert!(latents.is_file());

    let output = lfvoid(&[
        "edit",
        "--model",
        model,
        "--inversion",
        inversion.to_str().unwrap(),
        "--prompt",
        "A red cylinder",
        "--steps",
        "4",
        "--out",
        dir.path().join("other.png").to_str().unwrap(),
    ]);
    assert!(!output.status.success());
    assert!(stderr(&output).contains("made for 3 steps, not 4"), "{}", stderr(&output));
    assert!(!dir.path().join("other.png").exists(), "nothing written on error");

    // The same inversion as another implementation writes it: the tensors, no metadata.
    let foreign = dir.path().join("foreign.safetensors");
    let bytes = std::fs::read(&inversion).unwrap();
    let file = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let tensors: Vec<(String, safetensors::tensor::TensorView)> =
        file.tensors().into_iter().filter(|(name, _)| name != "ddim_latents").collect();
    std::fs::write(&foreign, safetensors::tensor::serialize(tensors, None).unwrap()).unwrap();
    let output = lfvoid(&[
        "edit",
        "--model",
        model,
        "--inversion",
        foreign.to_str().unwrap(),
        "--prompt",
        "A red cylinder on a white table",
        "--steps",
        "3",
        "--out",
        dir.path().join("foreign.png").to_str().unwrap(),
    ]);
    assert!(output.status.success(), "edit of a foreign inversion failed: {}", stderr(&output));
    let warnings: Vec<String> =
        stderr(&output).lines().filter(|l| l.starts_with("warning:")).map(String::from).collect();
    assert_eq!(warnings.len(), 1, "one warning line: {}", stderr(&output));
    assert!(warnings[0].contains("model check is skipped"), "{}", warnings[0]);

    let figure = dir.path().join("attn.png");
    let output = lfvoid(&[
        "attn-maps",
        "--model",
        model,
        "--inversion",
        inversion.to_str().unwrap(),
        "--prompt",
        "A red cylinder on a white table",
        "--target-prompt",
        "A green cylinder on a white table",
        "--steps",
        "3",
        "--res",
        "4",
        "--out",
        figure.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "attn-maps failed: {}", stderr(&output));
    let (width, height) = png_size(&figure);
    assert!(width > 8 * 64 && height > 3 * 64, "a row per step, a column per word: {width}x{height}");
    let output = lfvoid(&[
        "attn-maps",
        "--model",
        model,
        "--inversion",
        inversion.to_str().unwrap(),
        "--prompt",
        "A red cylinder on a white table",
        "--steps",
        "3",
        "--out",
        figure.to_str().unwrap(),
    ]);
    assert!(!output.status.success() && stderr(&output).contains("no cross-attention at 16x16"), "{}", stderr(&output));

    for (flags, expected) in [
        (vec!["--box", "0.5,0.7,0.7,1.2", "--tokens", "2"], "outside the image"),
        (vec!["--box", "0.5,0.7,0.7,0.9", "--tokens", "77"], "token index 77"),
        (vec!["--reweight", "purple=2"], "\"purple\" is not in the prompt"),
        (vec!["--dd-steps", "3"], "add --box and --tokens"),
    ] {
        let mut args = vec![
            "edit",
            "--model",
            model,
            "--inversion",
            inversion.to_str().unwrap(),
            "--prompt",
            "A red cylinder on a white table",
            "--steps",
            "3",
            "--out",
            "/dev/null/never.png",
        ];
        args.extend(flags.iter());
        let output = lfvoid(&args);
        assert!(!output.status.success() && stderr(&output).contains(expected), "{flags:?}: {}", stderr(&output));
    }
}

/// `lfvoid goals` with `preset` on `model`, from `images` into `out`: 3 steps, one inner step,
/// batches of 2.
fn goals_args<'a>(preset: &'a str, model: &'a Path, images: &'a Path, out: &'a Path) -> Vec<&'a str> {
    let path = |p: &'a Path| p.to_str().unwrap();
    vec![
        "goals",
        "--preset",
        preset,
        "--model",
        path(model),
        "--images",
        path(images),
        "--out",
        path(out),
        "--steps",
        "3",
        "--inner-steps",
        "1",
        "--batch",
        "2",
    ]
}

#[test]
fn goals_make_a_goal_set_and_a_rerun_skips_it() {
    let dir = tempfile::tempdir().unwrap();
    let model = downloaded_folder(dir.path());
    let images = dir.path().join("sources");
    std::fs::create_dir_all(&images).unwrap();
    for file in ["source0.png", "source1.png"] {
        std::fs::copy(sources().join(file), images.join(file)).unwrap();
    }
    let out = dir.path().join("goals");
    let args = goals_args("push-sim", &model, &images, &out);
    let output = lfvoid(&args);
    assert!(output.status.success(), "goals failed: {}", stderr(&output));
    for stem in ["source0", "source1"] {
        assert_eq!(png_size(&out.join(format!("{stem}.png"))), (64, 64));
        assert_eq!(png_size(&out.join(format!("84/{stem}.png"))), (84, 84));
        assert!(out.join(format!("inversions/{stem}.safetensors")).is_file());
    }
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["preset"], "push-sim");
    assert_eq!(manifest["parameters"]["edit"]["directed"]["tokens"], serde_json::json!([6, 7]));
    let effective = &manifest["parameters"]["effective_edit"];
    assert_eq!((&effective["kind"], &effective["weaken"]), (&serde_json::json!("structure"), &serde_json::json!(1.0)));
    let strengthened: Vec<u64> =
        effective["strengthened"][0].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
    assert_eq!(strengthened[..2], [6, 7], "the chosen tokens, then the trailing ones");
    assert_eq!(strengthened.len(), 2 + 20);
    assert_eq!(manifest["parameters"]["timesteps"].as_array().unwrap().len(), 3);
    assert_eq!(manifest["images"]["source1.png"]["goal"], "source1.png");

    let before = std::fs::metadata(out.join("source0.png")).unwrap().modified().unwrap();
    let output = lfvoid(&args);
    assert!(output.status.success(), "rerun failed: {}", stderr(&output));
    assert!(
        stderr(&output).contains("0 goals made") && stderr(&output).contains("2 already there"),
        "{}",
        stderr(&output)
    );
    assert_eq!(std::fs::metadata(out.join("source0.png")).unwrap().modified().unwrap(), before, "not rewritten");

    let mut other = args.clone();
    other[2] = "led-sim";
    let output = lfvoid(&other);
    assert!(!output.status.success() && stderr(&output).contains("other settings"), "{}", stderr(&output));
}

/// An appearance preset's LocalBlend on a model whose only cross-attention level is too large at
/// this size (tiny-a at 512 px: 64 × 64 queries) fails at once, naming the fix, instead of after
/// the source's inversion.
#[test]
fn a_blend_the_model_cannot_make_fails_before_inverting() {
    let dir = tempfile::tempdir().unwrap();
    let images = dir.path().join("sources");
    std::fs::create_dir_all(&images).unwrap();
    let side = 512;
    let pixels = (0..side * side * 3).map(|i| (i % 251) as u8).collect();
    lfvoid::diffusion::image::RgbImage { width: side, height: side, pixels }
        .write_png(&images.join("big.png"))
        .unwrap();
    let out = dir.path().join("goals");
    let output = lfvoid(&goals_args("wipe-sim", &fixture_dir("tiny-a"), &images, &out));
    let message = stderr(&output);
    assert!(!output.status.success(), "{message}");
    assert!(message.contains("big.png") && message.contains("drop the blend words"), "{message}");
    assert!(message.contains("64x64 latents"), "refused before inverting, with the size: {message}");
    assert!(!out.join("inversions/big.safetensors").exists(), "nothing inverted");
}
