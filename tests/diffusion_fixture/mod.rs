//! What the diffusion tests share: the tiny SD folders and their golden outputs (written by
//! tools/reference with diffusers), one GPU context, and the relative max error the parity
//! tolerances are stated in.

#![allow(dead_code)]

pub mod edits;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use indicatif::ProgressBar;
use lfvoid::diffusion::control::AttentionHook;
use lfvoid::diffusion::pipeline::StableDiffusion;
use lfvoid::{DType, Gpu, Tensor};
use safetensors::{Dtype, SafeTensors};
use serde_json::Value;

/// The tiny configs with golden outputs.
pub const CONFIGS: [&str; 2] = ["tiny-a", "tiny-b"];

/// The context every test in a binary shares.
pub fn gpu() -> &'static Gpu {
    static GPU: OnceLock<Gpu> = OnceLock::new();
    GPU.get_or_init(|| Gpu::from_env().expect("a GPU or the software adapter"))
}

/// tests/fixtures/sd/`name`.
pub fn fixture_dir(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/sd").join(name)
}

/// One config's golden.json and golden.safetensors.
pub struct Golden {
    /// golden.json: every non-tensor input.
    pub json: Value,
    tensors: HashMap<String, (Vec<usize>, Vec<f32>)>,
    ids: HashMap<String, (Vec<usize>, Vec<u32>)>,
}

impl Golden {
    /// Reads the golden files of `name`.
    pub fn read(name: &str) -> Self {
        Self::read_files(&fixture_dir(name), "golden")
    }

    /// Reads `dir/stem.json` and `dir/stem.safetensors`.
    pub fn read_files(dir: &Path, stem: &str) -> Self {
        let json = std::fs::read_to_string(dir.join(format!("{stem}.json"))).unwrap();
        let json = serde_json::from_str(&json).unwrap();
        let bytes = std::fs::read(dir.join(format!("{stem}.safetensors"))).unwrap();
        let file = SafeTensors::deserialize(&bytes).unwrap();
        let (mut tensors, mut ids) = (HashMap::new(), HashMap::new());
        for (key, view) in file.tensors() {
            let shape = view.shape().to_vec();
            let words = view.data().chunks_exact(4).map(|c| [c[0], c[1], c[2], c[3]]);
            match view.dtype() {
                Dtype::F32 => {
                    tensors.insert(key, (shape, words.map(f32::from_le_bytes).collect()));
                }
                Dtype::I32 => {
                    ids.insert(key, (shape, words.map(|w| i32::from_le_bytes(w) as u32).collect()));
                }
                other => panic!("golden tensor {key} has dtype {other:?}"),
            }
        }
        Self { json, tensors, ids }
    }

    /// The float tensor `key` as (shape, values), if the file holds it.
    pub fn try_values(&self, key: &str) -> Option<&(Vec<usize>, Vec<f32>)> {
        self.tensors.get(key)
    }

    /// The float tensor `key` as (shape, values).
    pub fn values(&self, key: &str) -> &(Vec<usize>, Vec<f32>) {
        self.tensors.get(key).unwrap_or_else(|| panic!("golden tensor {key}"))
    }

    /// The float tensor `key` uploaded.
    pub fn tensor(&self, key: &str) -> Tensor {
        let (shape, data) = self.values(key);
        Tensor::from_f32(gpu(), data, shape.clone()).unwrap()
    }

    /// The int32 tensor `key` as u32 values, row-major.
    pub fn ids_values(&self, key: &str) -> &[u32] {
        &self.ids.get(key).unwrap_or_else(|| panic!("golden ids {key}")).1
    }

    /// The int32 tensor `key` as u32, uploaded.
    pub fn ids(&self, key: &str) -> Tensor {
        let (shape, data) = self.ids.get(key).unwrap_or_else(|| panic!("golden ids {key}"));
        Tensor::from_u32(gpu(), data, shape.clone()).unwrap()
    }

    /// A value of golden.json by its path, e.g. `["pipe", "guidance_scale"]`.
    pub fn get(&self, path: &[&str]) -> &Value {
        path.iter().fold(&self.json, |v, k| v.get(k).unwrap_or_else(|| panic!("golden.json has no {path:?}")))
    }
}

/// The pipeline of `name` at f32, loaded once per test binary.
pub fn model(name: &str) -> &'static StableDiffusion {
    model_as(name, DType::F32)
}

/// The pipeline of `name` with its weights and activations as `dtype`, loaded once per test binary.
pub fn model_as(name: &str, dtype: DType) -> &'static StableDiffusion {
    static SINGLE: OnceLock<Vec<StableDiffusion>> = OnceLock::new();
    static HALF: OnceLock<Vec<StableDiffusion>> = OnceLock::new();
    let cell = if dtype == DType::F16 { &HALF } else { &SINGLE };
    let models = cell.get_or_init(|| {
        let load = |c: &&str| StableDiffusion::load_as(gpu(), &fixture_dir(c), dtype, &ProgressBar::hidden());
        CONFIGS.iter().map(|c| load(c).unwrap()).collect()
    });
    &models[CONFIGS.iter().position(|c| *c == name).expect("a known config")]
}

/// The U-Net output of `sd` on the golden's U-Net inputs (sample, timesteps, text context).
pub fn golden_unet_out(sd: &StableDiffusion, golden: &Golden) -> Tensor {
    let timesteps = golden.values("unet.timestep").1.clone();
    let (sample, context) = (golden.tensor("unet.sample"), golden.tensor("unet.encoder_hidden_states"));
    sd.unet().forward(&sample, &timesteps, &context, &mut AttentionHook::none()).unwrap()
}

/// max |ours − reference| / max |reference|, the measure every parity tolerance is stated in.
pub fn relative_max_error(ours: &[f32], reference: &[f32]) -> f32 {
    assert_eq!(ours.len(), reference.len(), "lengths differ");
    let scale = reference.iter().fold(0f32, |m, v| m.max(v.abs()));
    let diff = ours.iter().zip(reference).fold(0f32, |m, (a, b)| m.max((a - b).abs()));
    assert!(scale > 0.0 && diff.is_finite(), "reference all zero or result not finite");
    diff / scale
}

/// Asserts that `ours` matches golden `key` within `tolerance` relative max error, printing it.
pub fn assert_parity(config: &str, golden: &Golden, key: &str, ours: &Tensor, tolerance: f32) {
    let (shape, reference) = golden.values(key);
    assert_eq!(ours.dims(), shape.as_slice(), "{config} {key}: shape");
    let error = relative_max_error(&ours.to_vec_f32().unwrap(), reference);
    println!("{config} {key}: relative max error {error:.3e} (tolerance {tolerance:.0e})");
    assert!(error <= tolerance, "{config} {key}: relative max error {error:.3e} exceeds {tolerance:.0e}");
}
