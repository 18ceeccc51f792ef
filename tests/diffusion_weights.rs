//! Weight loading: diffusers folders (float32 and float16), the CompVis single-file name map, the
//! shape-checked store, and every refusal with its typed error.

use std::path::{Path, PathBuf};

use half::{bf16, f16};
use indicatif::ProgressBar;
use lfvoid::diffusion::config::{StableDiffusionConfig, UNetConfig, VaeConfig};
use lfvoid::diffusion::weights::{load_component, weight_file, Component, StableDiffusionWeights};
use lfvoid::diffusion::DiffusionError;
use lfvoid::nn::{HostTensor, WeightStore};
use lfvoid::Error;
use safetensors::tensor::TensorView;
use safetensors::Dtype;

/// Progress that is counted but never drawn.
fn quiet() -> ProgressBar {
    ProgressBar::hidden()
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/sd").join(name)
}

/// A tensor to write: name, stored dtype, shape, values.
struct Entry(&'static str, Dtype, Vec<usize>, Vec<f32>);

fn encode(dtype: Dtype, values: &[f32]) -> Vec<u8> {
    match dtype {
        Dtype::F32 => values.iter().flat_map(|v| v.to_le_bytes()).collect(),
        Dtype::F16 => values.iter().flat_map(|v| f16::from_f32(*v).to_le_bytes()).collect(),
        Dtype::BF16 => values.iter().flat_map(|v| bf16::from_f32(*v).to_le_bytes()).collect(),
        Dtype::I64 => values.iter().flat_map(|v| (*v as i64).to_le_bytes()).collect(),
        Dtype::I32 => values.iter().flat_map(|v| (*v as i32).to_le_bytes()).collect(),
        other => panic!("no encoder for {other:?}"),
    }
}

fn write_safetensors(path: &Path, entries: &[Entry]) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    let bytes: Vec<Vec<u8>> = entries.iter().map(|Entry(_, dtype, _, values)| encode(*dtype, values)).collect();
    let views: Vec<(&str, TensorView)> = entries
        .iter()
        .zip(&bytes)
        .map(|(Entry(name, dtype, shape, _), data)| (*name, TensorView::new(*dtype, shape.clone(), data).unwrap()))
        .collect();
    safetensors::serialize_to_file(views, None, path).unwrap();
}

fn component_file(root: &Path, component: Component) -> PathBuf {
    let name =
        if component == Component::TextEncoder { "model.safetensors" } else { "diffusion_pytorch_model.safetensors" };
    root.join(component.dir_name()).join(name)
}

/// Every tensor of `a` equals the one of `b` under the same name, and neither has extra names.
fn assert_same_tensors(a: &WeightStore, b: &WeightStore) {
    let (keys_a, keys_b): (Vec<&str>, Vec<&str>) = (a.keys().collect(), b.keys().collect());
    assert_eq!(keys_a, keys_b, "{} key sets differ", a.what());
    let (mut a, mut b) = (a.clone(), b.clone());
    for key in keys_a {
        let shape = b.shape(key).unwrap().to_vec();
        assert_eq!(a.take(key, &shape).unwrap(), b.take(key, &shape).unwrap(), "{key}");
    }
}

#[test]
fn tiny_folders_load_every_component() {
    for name in ["tiny-a", "tiny-b"] {
        let config = StableDiffusionConfig::from_dir(&fixture(name)).unwrap();
        let progress = quiet();
        let mut weights = StableDiffusionWeights::from_dir(&fixture(name), &progress).unwrap();
        assert!(progress.position() > 0);
        assert_eq!(progress.position(), progress.length().unwrap(), "{name}: every byte counted");
        let c0 = config.unet.block_out_channels[0];
        let conv1 = weights.unet.take("down_blocks.0.resnets.0.conv1.weight", &[c0, c0, 3, 3]).unwrap();
        assert!(conv1.data.iter().any(|v| *v != 0.0), "{name}: weights are read");
        let hidden = config.text_encoder.hidden_size;
        weights.text_encoder.take("embeddings.token_embedding.weight", &[49408, hidden]).unwrap();
        weights.text_encoder.take("final_layer_norm.weight", &[hidden]).unwrap();
        let top = *config.vae.block_out_channels.last().unwrap();
        weights.vae.take("encoder.mid_block.attentions.0.to_q.weight", &[top, top]).unwrap();
        assert!(!weights.unet.is_empty() && !weights.vae.is_empty());
    }
}

/// diffusers' own from_single_file maps tiny-a-single back to tiny-a's weights exactly; so must we.
#[test]
fn compvis_single_file_maps_to_the_folder_weights() {
    let config = StableDiffusionConfig::from_dir(&fixture("tiny-a")).unwrap();
    let single = StableDiffusionWeights::from_single_file(
        &fixture("tiny-a-single.safetensors"),
        &config.unet,
        &config.vae,
        &quiet(),
    )
    .unwrap();
    let folder = StableDiffusionWeights::from_dir(&fixture("tiny-a"), &quiet()).unwrap();
    assert_same_tensors(&single.unet, &folder.unet);
    assert_same_tensors(&single.vae, &folder.vae);
    assert_same_tensors(&single.text_encoder, &folder.text_encoder);
}

/// A CompVis file as real checkpoints hold it: schedule buffers, EMA entries and the position-id
/// buffer are skipped; VAE attention 1×1 convolutions become [C, C]; deeper numbering follows
/// layers_per_block.
#[test]
fn compvis_map_skips_buffers_and_reshapes_vae_attention() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("v1-5-pruned-emaonly.safetensors");
    write_safetensors(
        &path,
        &[
            Entry("alphas_cumprod", Dtype::F32, vec![2], vec![0.9, 0.8]),
            Entry("model_ema.decay", Dtype::F32, vec![], vec![0.9999]),
            Entry(
                "cond_stage_model.transformer.text_model.embeddings.position_ids",
                Dtype::I64,
                vec![1, 3],
                vec![0.0, 1.0, 2.0],
            ),
            Entry(
                "cond_stage_model.transformer.text_model.final_layer_norm.weight",
                Dtype::F16,
                vec![2],
                vec![1.0, 2.0],
            ),
            Entry(
                "first_stage_model.decoder.mid.attn_1.q.weight",
                Dtype::F32,
                vec![2, 2, 1, 1],
                vec![1.0, 2.0, 3.0, 4.0],
            ),
            Entry("first_stage_model.decoder.mid.attn_1.norm.weight", Dtype::F32, vec![2], vec![1.0, 1.0]),
            Entry("first_stage_model.decoder.up.0.block.2.nin_shortcut.weight", Dtype::F32, vec![1], vec![5.0]),
            Entry("first_stage_model.decoder.up.3.upsample.conv.bias", Dtype::F32, vec![1], vec![6.0]),
            Entry("model.diffusion_model.input_blocks.4.0.emb_layers.1.bias", Dtype::F32, vec![1], vec![7.0]),
            Entry("model.diffusion_model.input_blocks.6.0.op.weight", Dtype::F32, vec![1], vec![8.0]),
            Entry("model.diffusion_model.input_blocks.8.1.proj_in.weight", Dtype::F32, vec![1], vec![9.0]),
            Entry("model.diffusion_model.middle_block.2.out_layers.3.weight", Dtype::F32, vec![1], vec![10.0]),
            Entry("model.diffusion_model.output_blocks.2.1.conv.weight", Dtype::F32, vec![1], vec![11.0]),
            Entry("model.diffusion_model.output_blocks.5.2.conv.weight", Dtype::F32, vec![1], vec![12.0]),
            Entry(
                "model.diffusion_model.output_blocks.5.1.transformer_blocks.0.attn2.to_k.weight",
                Dtype::F32,
                vec![1],
                vec![13.0],
            ),
            Entry("model.diffusion_model.output_blocks.7.0.skip_connection.weight", Dtype::F32, vec![1], vec![14.0]),
        ],
    );
    let mut weights =
        StableDiffusionWeights::from_single_file(&path, &UNetConfig::sd_v1_5(), &VaeConfig::sd_v1_5(), &quiet())
            .unwrap();
    let expect = |store: &mut WeightStore, key: &str, shape: &[usize], data: &[f32]| {
        assert_eq!(store.take(key, shape).unwrap(), HostTensor { shape: shape.to_vec(), data: data.to_vec() });
    };
    expect(&mut weights.text_encoder, "final_layer_norm.weight", &[2], &[1.0, 2.0]);
    expect(&mut weights.vae, "decoder.mid_block.attentions.0.to_q.weight", &[2, 2], &[1.0, 2.0, 3.0, 4.0]);
    expect(&mut weights.vae, "decoder.mid_block.attentions.0.group_norm.weight", &[2], &[1.0, 1.0]);
    expect(&mut weights.vae, "decoder.up_blocks.3.resnets.2.conv_shortcut.weight", &[1], &[5.0]);
    expect(&mut weights.vae, "decoder.up_blocks.0.upsamplers.0.conv.bias", &[1], &[6.0]);
    expect(&mut weights.unet, "down_blocks.1.resnets.0.time_emb_proj.bias", &[1], &[7.0]);
    expect(&mut weights.unet, "down_blocks.1.downsamplers.0.conv.weight", &[1], &[8.0]);
    expect(&mut weights.unet, "down_blocks.2.attentions.1.proj_in.weight", &[1], &[9.0]);
    expect(&mut weights.unet, "mid_block.resnets.1.conv2.weight", &[1], &[10.0]);
    expect(&mut weights.unet, "up_blocks.0.upsamplers.0.conv.weight", &[1], &[11.0]);
    expect(&mut weights.unet, "up_blocks.1.upsamplers.0.conv.weight", &[1], &[12.0]);
    expect(&mut weights.unet, "up_blocks.1.attentions.2.transformer_blocks.0.attn2.to_k.weight", &[1], &[13.0]);
    expect(&mut weights.unet, "up_blocks.2.resnets.1.conv_shortcut.weight", &[1], &[14.0]);
    for store in [weights.unet, weights.vae, weights.text_encoder] {
        store.finish().unwrap();
    }
}

#[test]
fn compvis_keys_without_meaning_are_listed() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sd2.safetensors");
    write_safetensors(
        &path,
        &[
            Entry("model.diffusion_model.time_embed.0.weight", Dtype::F32, vec![1], vec![1.0]),
            Entry("cond_stage_model.model.token_embedding.weight", Dtype::F32, vec![1], vec![1.0]),
            Entry("model.diffusion_model.input_blocks.1.0.in_layers.9.weight", Dtype::F32, vec![1], vec![1.0]),
        ],
    );
    match StableDiffusionWeights::from_single_file(&path, &UNetConfig::sd_v1_5(), &VaeConfig::sd_v1_5(), &quiet()) {
        Err(DiffusionError::UnknownCheckpointKeys { count, keys, .. }) => {
            assert_eq!(count, 2);
            assert_eq!(
                keys,
                [
                    "cond_stage_model.model.token_embedding.weight",
                    "model.diffusion_model.input_blocks.1.0.in_layers.9.weight"
                ]
            );
        }
        other => panic!("expected unknown keys, got {:?}", other.map(|_| ())),
    }
}

/// float16 and bfloat16 widen exactly; the values are representable in both.
#[test]
fn half_precision_is_widened_and_text_model_prefix_is_optional() {
    let dir = tempfile::tempdir().unwrap();
    let values = vec![1.5, -2.25, 0.0, 1024.0];
    write_safetensors(
        &component_file(dir.path(), Component::TextEncoder),
        &[
            Entry("text_model.a.weight", Dtype::F16, vec![2, 2], values.clone()),
            Entry("b.weight", Dtype::BF16, vec![4], values.clone()),
            Entry("text_model.c.weight", Dtype::F32, vec![4], values.clone()),
            Entry("text_model.embeddings.position_ids", Dtype::I64, vec![1, 2], vec![0.0, 1.0]),
        ],
    );
    let mut store = load_component(dir.path(), Component::TextEncoder, &quiet()).unwrap();
    assert_eq!(store.keys().collect::<Vec<_>>(), ["a.weight", "b.weight", "c.weight"]);
    assert_eq!(store.take("a.weight", &[2, 2]).unwrap().data, values);
    assert_eq!(store.take("b.weight", &[4]).unwrap().data, values);
    assert_eq!(store.take("c.weight", &[4]).unwrap().data, values);
    store.finish().unwrap();
}

#[test]
fn prefixed_and_plain_copies_of_one_key_are_an_error() {
    let dir = tempfile::tempdir().unwrap();
    write_safetensors(
        &component_file(dir.path(), Component::TextEncoder),
        &[
            Entry("text_model.a.weight", Dtype::F32, vec![1], vec![1.0]),
            Entry("a.weight", Dtype::F32, vec![1], vec![2.0]),
        ],
    );
    let error = load_component(dir.path(), Component::TextEncoder, &quiet()).unwrap_err();
    assert!(
        matches!(&error, DiffusionError::Engine(Error::DuplicateWeight { key, .. }) if key == "a.weight"),
        "{error}"
    );
}

/// Folders written by diffusers < 0.14 name the VAE attention query/key/value/proj_attn.
#[test]
fn legacy_vae_attention_names_are_modernised() {
    let dir = tempfile::tempdir().unwrap();
    write_safetensors(
        &component_file(dir.path(), Component::Vae),
        &[
            Entry("encoder.mid_block.attentions.0.query.weight", Dtype::F32, vec![1], vec![1.0]),
            Entry("encoder.mid_block.attentions.0.proj_attn.bias", Dtype::F32, vec![1], vec![2.0]),
            Entry("decoder.mid_block.attentions.0.group_norm.weight", Dtype::F32, vec![1], vec![3.0]),
        ],
    );
    let store = load_component(dir.path(), Component::Vae, &quiet()).unwrap();
    assert_eq!(
        store.keys().collect::<Vec<_>>(),
        [
            "decoder.mid_block.attentions.0.group_norm.weight",
            "encoder.mid_block.attentions.0.to_out.0.bias",
            "encoder.mid_block.attentions.0.to_q.weight",
        ]
    );
}

#[test]
fn pickled_weights_are_refused_with_the_conversion() {
    let dir = tempfile::tempdir().unwrap();
    let unet_dir = dir.path().join("unet");
    std::fs::create_dir_all(&unet_dir).unwrap();
    std::fs::write(unet_dir.join("diffusion_pytorch_model.bin"), b"pickle").unwrap();
    let error = weight_file(&unet_dir, Component::Unet).unwrap_err();
    match &error {
        DiffusionError::PickledWeights { path, suggested } => {
            assert!(path.ends_with("unet/diffusion_pytorch_model.bin"));
            assert!(suggested.ends_with("unet/diffusion_pytorch_model.safetensors"));
        }
        other => panic!("unexpected {other}"),
    }
    let message = error.to_string();
    assert!(message.contains("torch.load") && message.contains("st.save_file"), "{message}");

    let ckpt = dir.path().join("v1-5-pruned-emaonly.ckpt");
    std::fs::write(&ckpt, b"pickle").unwrap();
    let error =
        StableDiffusionWeights::from_single_file(&ckpt, &UNetConfig::sd_v1_5(), &VaeConfig::sd_v1_5(), &quiet());
    assert!(matches!(error, Err(DiffusionError::PickledWeights { .. })));
}

#[test]
fn missing_and_corrupt_files_are_typed_errors() {
    let dir = tempfile::tempdir().unwrap();
    let error = load_component(dir.path(), Component::Unet, &quiet()).unwrap_err();
    match &error {
        DiffusionError::MissingWeightFile { component: Component::Unet, expected, .. } => {
            assert!(expected.contains("diffusion_pytorch_model.safetensors"), "{expected}");
        }
        other => panic!("unexpected {other}"),
    }

    let file = component_file(dir.path(), Component::Vae);
    write_safetensors(&file, &[Entry("w", Dtype::F32, vec![64], vec![0.5; 64])]);
    let bytes = std::fs::read(&file).unwrap();
    std::fs::write(&file, &bytes[..bytes.len() - 10]).unwrap();
    let error = load_component(dir.path(), Component::Vae, &quiet()).unwrap_err();
    assert!(matches!(error, DiffusionError::Engine(Error::CorruptWeights { .. })), "truncated: {error}");
    std::fs::write(&file, b"not a safetensors file").unwrap();
    let error = load_component(dir.path(), Component::Vae, &quiet()).unwrap_err();
    assert!(matches!(error, DiffusionError::Engine(Error::CorruptWeights { .. })), "garbage: {error}");

    write_safetensors(&component_file(dir.path(), Component::Unet), &[Entry("steps", Dtype::I32, vec![1], vec![3.0])]);
    let error = load_component(dir.path(), Component::Unet, &quiet()).unwrap_err();
    assert!(matches!(&error, DiffusionError::Engine(Error::UnsupportedDtype { key, .. }) if key == "steps"), "{error}");
}

#[test]
fn the_store_checks_shapes_and_reports_leftovers() {
    let mut store = WeightStore::new(Component::Unet.to_string(), "unet.safetensors");
    let tensor = |n: usize| HostTensor { shape: vec![n], data: vec![0.0; n] };
    store.insert("down_blocks.0.resnets.0.conv1.bias", tensor(320)).unwrap();
    store.insert("down_blocks.0.resnets.0.norm1.bias", tensor(320)).unwrap();
    store.insert("conv_in.bias", tensor(320)).unwrap();
    assert!(matches!(store.insert("conv_in.bias", tensor(1)), Err(Error::DuplicateWeight { .. })));

    let error = store.take("down_blocks.0.resnets.0.conv1.bias", &[640]).unwrap_err();
    match &error {
        Error::WeightShape { name, expected, found } => {
            assert_eq!(
                (name.as_str(), expected.dims(), found.dims()),
                ("down_blocks.0.resnets.0.conv1.bias in unet.safetensors", [640].as_slice(), [320].as_slice())
            );
        }
        other => panic!("unexpected {other}"),
    }
    assert!(store.contains("down_blocks.0.resnets.0.conv1.bias") && !store.contains("conv_shortcut.weight"));
    assert_eq!(store.take("down_blocks.0.resnets.0.conv1.bias", &[320]).unwrap().shape, [320]);
    let error = store.take("down_blocks.0.resnets.0.conv2.bias", &[320]).unwrap_err();
    match &error {
        Error::MissingWeight { name, hint } => {
            assert_eq!(name, "down_blocks.0.resnets.0.conv2.bias");
            assert!(hint.contains("unet.safetensors") && hint.contains("down_blocks.0.resnets.0.norm1.bias"), "{hint}");
        }
        other => panic!("unexpected {other}"),
    }

    match store.finish() {
        Err(Error::UnusedWeights { count, keys, .. }) => {
            assert_eq!(count, 2);
            assert_eq!(keys, ["conv_in.bias", "down_blocks.0.resnets.0.norm1.bias"]);
        }
        other => panic!("expected leftovers, got {other:?}"),
    }
}

#[test]
fn a_checkpoint_without_a_component_is_incomplete() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("unet-only.safetensors");
    write_safetensors(&path, &[Entry("model.diffusion_model.time_embed.0.weight", Dtype::F32, vec![1], vec![1.0])]);
    let error =
        StableDiffusionWeights::from_single_file(&path, &UNetConfig::sd_v1_5(), &VaeConfig::sd_v1_5(), &quiet())
            .map(|_| ())
            .unwrap_err();
    assert!(
        matches!(
            error,
            DiffusionError::IncompleteCheckpoint { component: Component::Vae, prefix: "first_stage_model.", .. }
        ),
        "{error}"
    );
}
