//! The reference inversion and edit cases of tests/fixtures/inversion, shared by the edit tests
//! at f32 and at f16.

use std::path::PathBuf;

use lfvoid::diffusion::control::{BoundingBox, DirectedSpec, EditSpec, StructureMode};
use lfvoid::diffusion::inversion::Inversion;
use lfvoid::Tensor;
use serde_json::Value;

use super::Golden;

/// tests/fixtures/inversion/`config`: the reference inversion and edits.
pub fn edit_fixture_dir(config: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/inversion").join(config)
}

/// The reference inversion of the first source image, as the reference edits start from it.
pub fn reference_inversion(config: &str) -> Inversion {
    let golden = Golden::read_files(&edit_fixture_dir(config), "inversion");
    let gpu = super::gpu();
    let (shape, latents) = golden.values("source0.png.ddim_latents");
    let per = shape[1..].iter().product::<usize>();
    let last = &latents[latents.len() - per..];
    let (null_shape, nulls) = golden.values("source0.png.null_embeddings");
    let row = null_shape[1] * null_shape[2];
    Inversion {
        latent_t: Tensor::from_f32(gpu, last, shape[1..].to_vec()).unwrap(),
        null_embeddings: nulls
            .chunks(row)
            .map(|n| Tensor::from_f32(gpu, n, [1, null_shape[1], null_shape[2]]).unwrap())
            .collect(),
        ddim_latents: None,
        losses: Vec::new(),
    }
}

/// The edit a golden case describes.
pub fn spec_of(json: &Value) -> EditSpec {
    let f = |v: &Value| v.as_f64().unwrap() as f32;
    let words = |v: &Value| v.as_array().unwrap().iter().map(|w| w.as_str().unwrap().to_string()).collect();
    EditSpec {
        source_prompt: json["source_prompt"].as_str().unwrap().to_string(),
        target_prompts: words(&json["target_prompts"]),
        num_steps: json["num_steps"].as_u64().unwrap() as usize,
        cross_steps: f(&json["cross_steps"]),
        self_steps: f(&json["self_steps"]),
        reweight: json["reweight"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| (p[0].as_str().unwrap().to_string(), f(&p[1])))
            .collect(),
        blend_words: words(&json["blend_words"]),
        directed: json["directed"].as_object().map(|d| {
            let b: Vec<f32> = d["bbox"].as_array().unwrap().iter().map(f).collect();
            DirectedSpec {
                bbox: BoundingBox { x0: b[0], x1: b[1], y0: b[2], y1: b[3] },
                tokens: d["tokens"].as_array().unwrap().iter().map(|t| t.as_u64().unwrap() as usize).collect(),
                trailing: d["trailing"].as_u64().unwrap() as usize,
                steps: d["steps"].as_u64().unwrap() as usize,
                weaken: f(&d["weaken"]),
                mode: if d["mode"] == "dd" { StructureMode::Dd } else { StructureMode::P2pDd },
            }
        }),
    }
}
