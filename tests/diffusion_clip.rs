//! The CLIP model against transformers on two tiny random `CLIPModel` folders
//! (tools/reference/make_tiny_clip.py): clip-a saved by transformers 5 (tokenizer.json alone,
//! quick_gelu, 30 px images in 6 px patches), clip-b as the hub ships folders (vocab.json +
//! merges.txt, gelu, 32 px in 8 px patches, cropped from a 36 px shortest edge). Pixel values from
//! the PNGs, token ids, embeddings from the reference's pixel values and ids, logits from the PNGs,
//! `lfvoid clip-score`'s JSON, and the GPU scorer of frames.
//!
//! Tolerances: the preprocessing is PIL's integer resampling done the same way, then two f32
//! operations, so pixel values agree to f32 rounding (1e-6 of their range ~2). Embeddings pass a
//! few transformer layers of f32 matmuls whose summation order differs from torch's: 1e-4
//! relative max error. Logits are cosines times exp(logit_scale) ≈ 14, from our own pixel values:
//! 1e-3.

mod diffusion_fixture;

use std::path::PathBuf;
use std::process::Command;

use diffusion_fixture::{gpu, relative_max_error, Golden};
use lfvoid::diffusion::clip::ClipModel;
use lfvoid::diffusion::clip_score::ClipScorer;
use lfvoid::diffusion::image::RgbImage;
use lfvoid::diffusion::tokenizer::ClipTokenizer;
use lfvoid::rl::clip_reward::ClipReward;
use lfvoid::rl::reward::ObservationReward;
use lfvoid::Tensor;

const PIXEL_TOLERANCE: f32 = 1e-6;
const EMBEDDING_TOLERANCE: f32 = 1e-4;
const LOGIT_TOLERANCE: f32 = 1e-3;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/clip").join(name)
}

fn strings(golden: &Golden, key: &str) -> Vec<String> {
    golden.get(&[key]).as_array().unwrap().iter().map(|v| v.as_str().unwrap().to_string()).collect()
}

fn images(name: &str, golden: &Golden) -> Vec<RgbImage> {
    strings(golden, "images").iter().map(|f| RgbImage::read_png(&fixture(name).join(f)).unwrap()).collect()
}

fn check(name: &str) {
    let golden = Golden::read_files(&fixture(name), "reference");
    let model = ClipModel::load(gpu(), &fixture(name).join("model")).unwrap();
    let (images, prompts) = (images(name, &golden), strings(&golden, "prompts"));

    let pixels = model.pixel_values(&images).unwrap();
    let (shape, reference) = golden.values("pixel_values");
    assert_eq!(pixels.dims(), shape.as_slice());
    let error = relative_max_error(&pixels.to_vec_f32().unwrap(), reference);
    println!("{name} pixel values: relative max error {error:.2e}");
    assert!(error <= PIXEL_TOLERANCE, "{name}: pixel values off by {error:.2e}");

    let ids = model.token_ids(&prompts).unwrap();
    assert_eq!(ids.concat(), golden.ids_values("input_ids"), "{name}: token ids");

    let image_embeds = model.image_embeds(&golden.tensor("pixel_values")).unwrap().to_vec_f32().unwrap();
    let error = relative_max_error(&image_embeds, &golden.values("image_embeds").1);
    println!("{name} image embeddings: relative max error {error:.2e}");
    assert!(error <= EMBEDDING_TOLERANCE, "{name}: image embeddings off by {error:.2e}");
    let text_embeds = model.text_embeds(&ids).unwrap().to_vec_f32().unwrap();
    let error = relative_max_error(&text_embeds, &golden.values("text_embeds").1);
    println!("{name} text embeddings: relative max error {error:.2e}");
    assert!(error <= EMBEDDING_TOLERANCE, "{name}: text embeddings off by {error:.2e}");

    let scores = model.score(&images, &prompts).unwrap();
    let logits: Vec<f32> = scores.logits_per_image.concat();
    let error = relative_max_error(&logits, &golden.values("logits_per_image").1);
    println!("{name} logits_per_image from the PNGs: relative max error {error:.2e}");
    assert!(error <= LOGIT_TOLERANCE, "{name}: logits off by {error:.2e}");
    let factor = golden.get(&["logit_scale"]).as_f64().unwrap().exp() as f32;
    let cosine: Vec<f32> = scores.cosine.concat();
    assert!(
        logits.iter().zip(&cosine).all(|(l, c)| (l - c * factor).abs() <= 1e-5 * factor),
        "logits = cosine · scale"
    );
}

#[test]
fn clip_a_a_transformers_5_folder_matches_transformers() {
    check("clip-a");
}

#[test]
fn clip_b_a_hub_folder_matches_transformers() {
    check("clip-b");
}

#[test]
fn a_tokenizer_json_alone_tokenizes_as_vocab_and_merges_do() {
    let json_only = ClipTokenizer::from_dir(&fixture("clip-a").join("model")).unwrap();
    let files = ClipTokenizer::from_dir(&fixture("clip-b").join("model")).unwrap();
    assert!(!fixture("clip-a").join("model/vocab.json").exists(), "clip-a holds tokenizer.json alone");
    for prompt in ["a photo of a green light next to a duck", "A robot's arm, wiping 3 stains!", ""] {
        assert_eq!(json_only.encode(prompt).unwrap(), files.encode(prompt).unwrap(), "{prompt:?}");
    }
}

#[test]
fn the_gpu_scorer_gives_each_frame_its_cosine_with_the_prompt() {
    let name = "clip-b";
    let golden = Golden::read_files(&fixture(name), "reference");
    let model = std::sync::Arc::new(ClipModel::load(gpu(), &fixture(name).join("model")).unwrap());
    let prompts = strings(&golden, "prompts");
    let images = images(name, &golden);
    let reference = model.score(&images, &prompts).unwrap().cosine;
    // The first image twice, as a batch of frames.
    let frame = |image: &RgbImage| -> Vec<f32> {
        (0..3).flat_map(|c| image.pixels.iter().skip(c).step_by(3).map(|&v| f32::from(v))).collect()
    };
    let first = &images[0];
    let frames =
        Tensor::from_f32(gpu(), &[frame(first), frame(first)].concat(), [2, 3, first.height, first.width]).unwrap();
    for (p, prompt) in prompts.iter().enumerate() {
        let scorer = ClipScorer::new(model.clone(), prompt).unwrap();
        let cosines = scorer.cosines(&frames).unwrap().to_vec_f32().unwrap();
        let error = (cosines[0] - reference[0][p]).abs();
        println!("{prompt:?}: GPU cosine {:.4}, from the PNG {:.4}", cosines[0], reference[0][p]);
        // PIL rounds to u8 after each resampling pass, the scorer does not: under one grey level
        // per pixel, which moves these cosines by about 2e-4; 2e-3 leaves room for that.
        assert!(error <= 2e-3, "{prompt:?}: cosine {} vs {}", cosines[0], reference[0][p]);
        assert_eq!(cosines[0], cosines[1], "the same frame scores the same in a batch");
    }
}

#[test]
fn clip_score_prints_one_json_object() {
    let name = "clip-b";
    let golden = Golden::read_files(&fixture(name), "reference");
    let files = strings(&golden, "images");
    let mut args = vec!["clip-score".to_string(), "--model".into(), fixture(name).join("model").display().to_string()];
    for file in &files {
        args.extend(["--image".to_string(), fixture(name).join(file).display().to_string()]);
    }
    for prompt in strings(&golden, "prompts") {
        args.extend(["--prompt".to_string(), prompt]);
    }
    let output = Command::new(env!("CARGO_BIN_EXE_lfvoid")).args(&args).output().unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let json: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let logits: Vec<f32> = json["logits_per_image"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|row| row.as_array().unwrap().iter().map(|v| v.as_f64().unwrap() as f32))
        .collect();
    assert_eq!((json["images"].as_array().unwrap().len(), json["prompts"].as_array().unwrap().len()), (2, 3));
    assert_eq!(json["cosine"].as_array().unwrap().len(), 2);
    let error = relative_max_error(&logits, &golden.values("logits_per_image").1);
    assert!(error <= LOGIT_TOLERANCE, "clip-score logits off by {error:.2e}");

    let output = Command::new(env!("CARGO_BIN_EXE_lfvoid"))
        .args(["clip-score", "--model", "/nonexistent", "--image", &args[4], "--prompt", "a"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success() && stderr.contains("preprocessor_config.json"), "{stderr}");
}

#[test]
fn the_clip_reward_of_a_stack_is_its_newest_frames_score() {
    let (side, depth) = (24, 3);
    let flat = |rgb: [u8; 3]| -> Vec<u8> { rgb.iter().flat_map(|&v| vec![v; side * side]).collect() };
    let (red, green) = (flat([220, 30, 30]), flat([30, 220, 30]));
    let reward = ClipReward::load(gpu(), &fixture("clip-b").join("model"), "a green light", depth).unwrap();
    let scores = reward.frame_scores(&[red.clone(), green.clone()].concat(), [3, side, side]).unwrap();
    assert_ne!(scores[0], scores[1], "the two colours score apart, so the test can tell frames apart");
    let stacks = [red.clone(), red.clone(), green.clone(), green.clone(), green, red].concat();
    let rewards = reward.rewards(&stacks, [2, 3 * depth, side, side]).unwrap();
    assert_eq!(rewards, vec![scores[1], scores[0]], "each stack scores as its last frame");
    let empty = ClipReward::load(gpu(), &fixture("clip-b").join("model"), " ", depth);
    assert!(empty.is_err_and(|e| e.to_string().contains("--prompt")), "an empty prompt names the flag");
}
