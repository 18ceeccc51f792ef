//! DreamBooth: one training step of tiny-a against PyTorch (tools/reference/
//! make_dreambooth_golden.py: given latents, noise and timesteps, prior preservation, clipping
//! at norm 1, AdamW), with the text encoder frozen and trained, compared on the loss, the norm
//! before clipping, whole updated tensors and the size of every tensor's update. Then the
//! `dreambooth` job on tiny-a: its output folder, resuming from a checkpoint, and the errors a
//! user meets first.

mod diffusion_fixture;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use diffusion_fixture::{fixture_dir, gpu, relative_max_error, Golden};
use indicatif::ProgressBar;
use lfvoid::diffusion::clip_text::ClipTextModel;
use lfvoid::diffusion::config::StableDiffusionConfig;
use lfvoid::diffusion::control::AttentionHook;
use lfvoid::diffusion::pipeline::{SampleRequest, StableDiffusion};
use lfvoid::diffusion::unet::UNet2DConditionModel;
use lfvoid::diffusion::vae::AutoencoderKL;
use lfvoid::diffusion::weights::{load_component, Component};
use lfvoid::diffusion::DiffusionError;
use lfvoid::jobs::dreambooth::class_images::class_images;
use lfvoid::jobs::dreambooth::MemoryBreakdown;
use lfvoid::jobs::dreambooth::{
    train, DreamBoothOptions, DreamBoothTrainer, JobProgress, PromptInput, StepBatch, TrainableModels, TrainerConfig,
    TEXT_ENCODER_PREFIX,
};
use lfvoid::jobs::precision::ModelDType;
use lfvoid::nn::WeightStore;
use lfvoid::nn::{Init, ParamStore, Weights};
use lfvoid::{DType, Tensor};

/// The bound for float32 through a U-Net forward, backward and one AdamW step. Measured:
/// the loss and gradient norm agree to float32 rounding, whole tensors to about 1e-5, update norms
/// to about 5e-5 (AdamW's first step lr·g/(|g|+ε) amplifies differences where g is near zero).
const TOLERANCE: f32 = 1e-4;

/// A mixed-precision step against PyTorch's autocast step (see
/// `one_mixed_precision_step_matches_pytorch_autocast`).
const MIXED_TOLERANCE: f32 = 1e-2;

/// AdamW's first step moves each entry by lr·g/(|g|+ε) (plus the decay): ±lr wherever |g| ≫ ε,
/// but where |g| is within a few ε (1e-8, far below the gradients' float32 resolution) the step
/// follows the gradient's rounding noise, so one entry moved by 0.02–0.03 lr on either side
/// of a change in summation order. Entries whose reference step is at least this share of lr
/// (|g| ≥ 9ε, where the step's sensitivity to g is under 1/(100ε)) are compared to
/// [`TOLERANCE`]; the rest are held to the step's range, 2 lr.
const CONDITIONED_STEP: f32 = 0.9;

/// The relative max error of an updated tensor against PyTorch's over the entries whose
/// AdamW step is well conditioned (see [`CONDITIONED_STEP`]), and how many entries were not;
/// panics where one of those moved outside the step's range.
fn updated_tensor_error(
    name: &str,
    ours: &[f32],
    reference: &[f32],
    before: &[f32],
    config: &TrainerConfig,
) -> (f32, usize) {
    let decayed = |b: f32| b * (1.0 - config.lr * config.weight_decay);
    let scale = reference.iter().fold(0f32, |m, v| m.max(v.abs()));
    let (mut worst, mut ill_conditioned) = (0f32, 0);
    for ((&o, &r), &b) in ours.iter().zip(reference).zip(before) {
        let step = (r - decayed(b)).abs() / config.lr;
        if step >= CONDITIONED_STEP {
            worst = worst.max((o - r).abs() / scale);
        } else {
            ill_conditioned += 1;
            assert!(
                (o - r).abs() <= 2.0 * config.lr,
                "updated {name}: an entry moved {} from PyTorch's, beyond 2 lr",
                (o - r).abs()
            );
        }
    }
    (worst, ill_conditioned)
}

/// Parameters whose gradient is zero in exact arithmetic: a bias added to every key shifts each
/// query's logits by one constant, which the softmax removes. Their AdamW step divides float32
/// rounding noise by ε, so it is the decay and noise of either side, comparable to nothing but a
/// bound: the update's norm is at most lr (√n + weight decay · |p|).
const ZERO_GRADIENT: &str = "self_attn.k_proj.bias";

fn relative(ours: f32, reference: f64) -> f64 {
    ((f64::from(ours) - reference) / reference).abs()
}

/// The base weights of the trained parameter `name` of the shared store.
fn base_tensor(unet: &mut WeightStore, encoder: &mut WeightStore, name: &str, dims: &[usize]) -> Vec<f32> {
    match name.strip_prefix(TEXT_ENCODER_PREFIX).and_then(|n| n.strip_prefix('.')) {
        Some(key) => encoder.take(key, dims).unwrap().data,
        None => unet.take(name, dims).unwrap().data,
    }
}

/// Runs the fixture `stem`'s step with the text encoder frozen or trained, the U-Net's gradient
/// checkpointing on or off, and the forward and backward at `compute` precision (f16: mixed
/// precision over f32 master weights), and compares it to [`TOLERANCE`] or, mixed,
/// [`MIXED_TOLERANCE`].
fn one_step_matches(stem: &str, train_text_encoder: bool, checkpointing: bool, compute: DType) {
    let tolerance = if compute == DType::F16 { MIXED_TOLERANCE } else { TOLERANCE };
    let dir = fixture_dir("tiny-a");
    let golden = Golden::read_files(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/dreambooth"), stem);
    let sd = StableDiffusion::load(gpu(), &dir, &ProgressBar::hidden()).unwrap();
    let load = |component| load_component(&dir, component, &ProgressBar::hidden()).unwrap();
    let mut models = TrainableModels::new(gpu(), load(Component::Unet), &sd.config().unet).unwrap();
    models.set_gradient_checkpointing(checkpointing);
    let json = |key: &str| golden.get(&[key]).as_f64().unwrap();
    let config = TrainerConfig {
        lr: json("lr") as f32,
        weight_decay: json("weight_decay") as f32,
        max_grad_norm: json("max_grad_norm") as f32,
        prior_weight: Some(json("prior_weight") as f32),
    };
    let prompts = ["instance_prompt", "class_prompt"].map(|k| golden.get(&[k]).as_str().unwrap().to_string());
    let prompts = if train_text_encoder {
        models = models.with_text_encoder(load(Component::TextEncoder), &sd.config().text_encoder).unwrap();
        PromptInput::TokenIds(sd.prompt_ids(&prompts).unwrap())
    } else {
        PromptInput::Embeddings(sd.encode_prompts(&prompts).unwrap().hidden_states)
    };
    let batch = StepBatch {
        latents: golden.tensor("latents"),
        noise: golden.tensor("noise"),
        timesteps: golden
            .get(&["timesteps"])
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t.as_u64().unwrap() as usize)
            .collect(),
        prompts,
    };
    models.set_compute_dtype(compute);
    let mut trainer = DreamBoothTrainer::new(models, config);
    let report = trainer.step(sd.scheduler(), &batch).unwrap();
    assert!(!report.skipped, "the step was skipped: its gradients overflowed");
    let mixed = golden.get(&["mixed_precision"]).as_bool().unwrap();
    assert_eq!(mixed, compute == DType::F16, "{stem} is the reference of this precision");
    if mixed {
        assert_eq!(report.loss_scale.map(f64::from), Some(json("loss_scale")), "the first step's loss scale");
    }
    for (name, ours) in [
        ("loss", report.loss),
        ("instance_loss", report.instance_loss),
        ("prior_loss", report.prior_loss),
        ("grad_norm", report.grad_norm),
    ] {
        let error = relative(ours, json(name));
        println!("{name}: ours {ours}, PyTorch {}, relative error {error:.3e}", json(name));
        assert!(error <= f64::from(tolerance), "{name}: relative error {error:.3e}");
    }
    let params = trainer.models().params();
    let (mut unet, mut encoder) = (load(Component::Unet), load(Component::TextEncoder));
    let mut kept = 0;
    for (name, param) in params.iter() {
        if let Some((_, reference)) = golden.try_values(&format!("updated.{name}")) {
            let before = base_tensor(&mut unet, &mut encoder, name, param.dims());
            let ours = param.to_vec_f32().unwrap();
            let (error, ill_conditioned) = updated_tensor_error(name, &ours, reference, &before, &config);
            let whole = relative_max_error(&ours, reference);
            println!(
                "updated {name}: relative max error {error:.3e} over well-conditioned entries \
                 ({ill_conditioned} of {} not; {whole:.3e} over all)",
                ours.len()
            );
            assert!(error <= tolerance, "updated {name}: relative max error {error:.3e}");
            assert!(ill_conditioned * 100 <= ours.len(), "updated {name}: {ill_conditioned} ill-conditioned entries");
            kept += 1;
        }
    }
    let trained_encoder = params.iter().filter(|(n, _)| n.starts_with(TEXT_ENCODER_PREFIX)).count();
    assert_eq!(trained_encoder > 0, train_text_encoder, "the text encoder trains only when asked");
    assert!(kept >= if train_text_encoder { 12 } else { 9 }, "{kept} whole tensors compared");
    let (mut unet, mut encoder) = (load(Component::Unet), load(Component::TextEncoder));
    let norms = golden.get(&["update_norms"]).as_object().unwrap();
    assert_eq!(norms.len(), params.len(), "every parameter's update is in the fixture");
    let mut worst = (0f64, String::new());
    for (name, param) in params.iter() {
        let before = base_tensor(&mut unet, &mut encoder, name, param.dims());
        let after = param.to_vec_f32().unwrap();
        let norm = before.iter().zip(&after).map(|(b, a)| f64::from(a - b).powi(2)).sum::<f64>().sqrt();
        if name.ends_with(ZERO_GRADIENT) {
            let decay =
                before.iter().map(|b| f64::from(*b).powi(2)).sum::<f64>().sqrt() * f64::from(config.weight_decay);
            let bound = f64::from(config.lr) * ((after.len() as f64).sqrt() + decay);
            assert!(norm <= bound, "update of {name} (gradient zero in exact arithmetic): norm {norm:e} > {bound:e}");
            continue;
        }
        let mut reference = norms[name].as_f64().unwrap();
        if compute == DType::F16 {
            // The first AdamW step moves each entry with a gradient by ±lr (plus its decay). An
            // entry whose gradient cancels to below f16's rounding of its neighbours (a channel
            // bias ahead of a GroupNorm) takes no step where PyTorch's takes one, taking lr²
            // from the squared norm. Whole such entries, at most 1% of those that moved (one in
            // a small tensor), are taken out of the reference; the rest must match.
            let lr = f64::from(config.lr);
            let moved = before.iter().zip(&after).filter(|(b, a)| f64::from((*a - *b).abs()) >= 0.5 * lr).count();
            let dropped = ((reference.powi(2) - norm.powi(2)) / lr.powi(2)).round().max(0.0);
            assert!(
                dropped <= (moved / 100).max(1) as f64,
                "update of {name}: {dropped} entries took no step where PyTorch's did ({moved} moved)"
            );
            reference = (reference.powi(2) - dropped * lr.powi(2)).sqrt();
        }
        let error = relative(norm as f32, reference);
        if error > worst.0 {
            worst = (error, name.to_string());
        }
    }
    println!("update norms: worst relative error {:.3e} ({})", worst.0, worst.1);
    assert!(worst.0 <= f64::from(tolerance), "update norm of {}: relative error {:.3e}", worst.1, worst.0);
}

#[test]
fn one_step_matches_pytorch() {
    one_step_matches("step", false, false, DType::F32);
}

/// Mixed precision against PyTorch's step under float16 autocast with GradScaler (diffusers'
/// fp16 recipe). Both round activations to f16 (2^-11 relative) through the forward and the
/// backward, but not at the same places (autocast keeps the norms' outputs, the softmax and
/// the loss in f32; lfvoid stores every activation between kernels in f16), so each is about
/// 1e-4 from PyTorch's f32 step on the loss and gradient norm and a few 1e-3 on whole updated
/// tensors; 1e-2 is the bar.
#[test]
fn one_mixed_precision_step_matches_pytorch_autocast() {
    if !gpu().features().contains(wgpu::Features::SHADER_F16) {
        eprintln!("skipped: the adapter has no SHADER_F16");
        return;
    }
    one_step_matches("autocast_step", false, true, DType::F16);
    one_step_matches("autocast_text_encoder_step", true, false, DType::F16);
}

/// With gradient checkpointing the U-Net recomputes the same function, so the step still matches
/// PyTorch's (which keeps its activations). What it keeps is measured in
/// `tests/diffusion_checkpointing.rs`, alone in its binary so no other test's tensors count.
#[test]
fn one_step_with_gradient_checkpointing_matches_pytorch() {
    one_step_matches("step", false, true, DType::F32);
}

#[test]
fn one_step_training_the_text_encoder_matches_pytorch() {
    one_step_matches("text_encoder_step", true, false, DType::F32);
}

/// tiny-a's image size: the smallest the VAE and U-Net take, quick on the software adapter.
const RESOLUTION: usize = 64;

/// A folder with tiny-a's two inversion sources as instance photos, and a class folder with one
/// class image generated once for every test of this binary.
struct Folders {
    root: tempfile::TempDir,
    instances: PathBuf,
    classes: PathBuf,
}

fn folders() -> &'static Folders {
    static FOLDERS: OnceLock<Folders> = OnceLock::new();
    FOLDERS.get_or_init(|| {
        let root = tempfile::tempdir().unwrap();
        let instances = root.path().join("instances");
        std::fs::create_dir(&instances).unwrap();
        let sources = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/inversion/tiny-a");
        for name in ["source0.png", "source1.png"] {
            std::fs::copy(sources.join(name), instances.join(name)).unwrap();
        }
        let classes = root.path().join("classes");
        let options = options(&instances, &root.path().join("unused"));
        let sd = StableDiffusion::load(gpu(), &fixture_dir("tiny-a"), &ProgressBar::hidden()).unwrap();
        let made = class_images(
            &sd,
            &DreamBoothOptions { class_dir: Some(classes.clone()), ..options },
            &ProgressBar::hidden(),
        )
        .unwrap();
        assert_eq!(made.generated, 1);
        Folders { root, instances, classes }
    })
}

/// Two steps at a rate high enough to move the samples visibly, one class image.
fn options(instances: &Path, out: &Path) -> DreamBoothOptions {
    DreamBoothOptions {
        model: fixture_dir("tiny-a"),
        instance_images: instances.to_path_buf(),
        instance_prompt: "a photo of sks cube".into(),
        class_prompt: "a photo of a cube".into(),
        class_images: 1,
        class_dir: None,
        steps: 2,
        lr: 1e-3,
        batch: 1,
        resolution: RESOLUTION,
        prior_weight: 1.0,
        train_text_encoder: false,
        seed: 3,
        gradient_checkpointing: false,
        dtype: Some(ModelDType::F32),
        checkpoint_every: None,
        resume: false,
        out: out.to_path_buf(),
    }
}

fn run(options: &DreamBoothOptions) -> Result<lfvoid::jobs::dreambooth::DreamBoothReport, DiffusionError> {
    let hidden = ProgressBar::hidden();
    train(gpu(), options, JobProgress { class_images: &hidden, steps: &hidden })
}

fn trained_options(name: &str) -> DreamBoothOptions {
    let folders = folders();
    DreamBoothOptions {
        class_dir: Some(folders.classes.clone()),
        ..options(&folders.instances, &folders.root.path().join(name))
    }
}

fn sample_latents(sd: &StableDiffusion) -> Vec<f32> {
    let request = SampleRequest {
        prompts: vec!["a photo of sks cube".into()],
        steps: 2,
        seed: 1,
        size: (RESOLUTION, RESOLUTION),
        ..SampleRequest::default()
    };
    sd.sample(&request, None, &ProgressBar::hidden()).unwrap().latents.to_vec_f32().unwrap()
}

/// Samples of two models that differ by less than this are taken as the same (they are
/// bit-identical for the same weights); two AdamW steps at 1e-3 move these latents by order 0.1.
const DIFFERENT: f32 = 1e-2;

#[test]
fn the_output_folder_loads_samples_differently_and_keeps_the_frozen_files() {
    let options = trained_options("trained");
    let report = run(&options).unwrap();
    assert_eq!(report.generated_class_images, 0, "the cached class image is reused");
    println!("peak memory of a tiny run: {:.1} MiB", report.peak_bytes as f64 / (1024.0 * 1024.0));
    let unet = load_component(&options.model, Component::Unet, &ProgressBar::hidden()).unwrap();
    let numel: usize = unet.keys().map(|k| unet.shape(k).unwrap().iter().product::<usize>()).sum();
    let memory = report.memory.expect("the run measured its first step");
    println!("memory of a tiny run: {memory}");
    assert_eq!(memory.gradients, 4 * numel as u64, "one float32 gradient per U-Net weight");
    let log = std::fs::read_to_string(options.out.join("train.jsonl")).unwrap();
    assert_eq!(log.lines().count(), 2, "one loss line per step");
    for file in ["vae/diffusion_pytorch_model.safetensors", "text_encoder/model.safetensors", "model_index.json"] {
        let same = std::fs::read(options.model.join(file)).unwrap() == std::fs::read(options.out.join(file)).unwrap();
        assert!(same, "{file} is copied byte for byte");
    }
    let base = StableDiffusion::load(gpu(), &options.model, &ProgressBar::hidden()).unwrap();
    let tuned = StableDiffusion::load(gpu(), &options.out, &ProgressBar::hidden()).unwrap();
    assert_ne!(base.unet_fingerprint(), tuned.unet_fingerprint());
    let error = relative_max_error(&sample_latents(&tuned), &sample_latents(&base));
    assert!(error > DIFFERENT, "the fine-tuned model samples like the base one ({error:e})");
}

#[test]
fn a_run_resumed_from_a_checkpoint_matches_an_uninterrupted_one() {
    let dir = fixture_dir("tiny-a");
    let sd = StableDiffusion::load(gpu(), &dir, &ProgressBar::hidden()).unwrap();
    let golden =
        Golden::read_files(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/dreambooth"), "step");
    let prompts = ["instance_prompt", "class_prompt"].map(|k| golden.get(&[k]).as_str().unwrap().to_string());
    let batch = StepBatch {
        latents: golden.tensor("latents"),
        noise: golden.tensor("noise"),
        timesteps: vec![10, 900],
        prompts: PromptInput::TokenIds(sd.prompt_ids(&prompts).unwrap()),
    };
    // Both models train, so the checkpoint must carry the text encoder and its AdamW moments too.
    let trainer = || {
        let load = |component| load_component(&dir, component, &ProgressBar::hidden()).unwrap();
        let models = TrainableModels::new(gpu(), load(Component::Unet), &sd.config().unet)
            .unwrap()
            .with_text_encoder(load(Component::TextEncoder), &sd.config().text_encoder)
            .unwrap();
        DreamBoothTrainer::new(models, TrainerConfig { lr: 1e-3, ..TrainerConfig::default() })
    };
    let mut straight = trainer();
    for _ in 0..2 {
        straight.step(sd.scheduler(), &batch).unwrap();
    }
    let scratch = tempfile::tempdir().unwrap();
    let checkpoint = scratch.path().join("checkpoint.safetensors");
    let mut first = trainer();
    first.step(sd.scheduler(), &batch).unwrap();
    first.save_checkpoint(&checkpoint).unwrap();
    let mut resumed = trainer();
    assert_eq!(resumed.load_checkpoint(&checkpoint).unwrap(), 1);
    resumed.step(sd.scheduler(), &batch).unwrap();
    let params = straight.models().params();
    assert!(params.iter().any(|(name, _)| name.starts_with(TEXT_ENCODER_PREFIX)));
    for (name, param) in params.iter() {
        let other = resumed.models().params().get(name).unwrap();
        assert_eq!(param.to_vec_f32().unwrap(), other.to_vec_f32().unwrap(), "{name} after resuming");
    }
}

fn error_of(options: &DreamBoothOptions) -> DiffusionError {
    match run(options) {
        Ok(_) => panic!("the run should fail"),
        Err(error) => error,
    }
}

#[test]
fn an_empty_instance_folder_is_refused() {
    let empty = tempfile::tempdir().unwrap();
    let error = error_of(&options(empty.path(), &empty.path().join("out")));
    assert!(matches!(error, DiffusionError::NoInstanceImages { .. }), "{error}");
}

#[test]
fn a_file_that_is_not_an_image_is_refused_by_name() {
    let folder = tempfile::tempdir().unwrap();
    std::fs::write(folder.path().join("notes.txt"), "not a picture").unwrap();
    let error = error_of(&options(folder.path(), &folder.path().join("out")));
    assert!(matches!(&error, DiffusionError::NotAnImage { path, .. } if path.ends_with("notes.txt")), "{error}");
}

#[test]
fn a_resolution_the_model_cannot_take_is_refused() {
    let folders = folders();
    let options = DreamBoothOptions { resolution: 60, ..trained_options("bad-resolution") };
    let error = error_of(&options);
    assert!(matches!(error, DiffusionError::Resolution { resolution: 60, multiple: 16, .. }), "{error}");
    assert!(!options.out.exists() && folders.root.path().exists());
}

#[test]
fn class_images_of_another_size_are_refused() {
    let folders = folders();
    let classes = folders.root.path().join("small-classes");
    std::fs::create_dir(&classes).unwrap();
    std::fs::copy(folders.instances.join("source0.png"), classes.join("class-0000.png")).unwrap();
    let options = DreamBoothOptions { class_dir: Some(classes), resolution: 32, ..trained_options("wrong-classes") };
    let error = error_of(&options);
    assert!(matches!(error, DiffusionError::ClassImageSize { width: 64, resolution: 32, .. }), "{error}");
}

/// The tensor names of a safetensors file's bytes, sorted, without transformers' position-id
/// buffer (older versions stored it; it is no weight).
fn weight_keys(bytes: &[u8]) -> Vec<String> {
    let file = safetensors::SafeTensors::deserialize(bytes).unwrap();
    let mut keys: Vec<String> =
        file.names().into_iter().filter(|k| !k.ends_with("position_ids")).map(|k| k.to_string()).collect();
    keys.sort();
    keys
}

/// Copies the folder `from` to `to`, files and subfolders.
fn copy_folder(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let path = entry.unwrap().path();
        let target = to.join(path.file_name().unwrap());
        if path.is_dir() {
            copy_folder(&path, &target);
        } else {
            std::fs::copy(&path, &target).unwrap();
        }
    }
}

#[test]
fn training_the_text_encoder_writes_it_in_transformers_names_and_keeps_the_vae() {
    let options = DreamBoothOptions { train_text_encoder: true, ..trained_options("text-encoder") };
    run(&options).unwrap();
    let file = "text_encoder/model.safetensors";
    let base = std::fs::read(options.model.join(file)).unwrap();
    let tuned = std::fs::read(options.out.join(file)).unwrap();
    assert_ne!(base, tuned, "the text encoder was trained");
    assert_eq!(
        weight_keys(&tuned),
        weight_keys(&base),
        "the key names of the base file (transformers 5 writes no `text_model.` prefix)"
    );
    for file in ["vae/diffusion_pytorch_model.safetensors", "text_encoder/config.json", "model_index.json"] {
        let same = std::fs::read(options.model.join(file)).unwrap() == std::fs::read(options.out.join(file)).unwrap();
        assert!(same, "{file} is copied byte for byte");
    }
    let base = StableDiffusion::load(gpu(), &options.model, &ProgressBar::hidden()).unwrap();
    let tuned = StableDiffusion::load(gpu(), &options.out, &ProgressBar::hidden()).unwrap();
    let prompt = ["a photo of sks cube".to_string()];
    let embedded = |sd: &StableDiffusion| sd.encode_prompts(&prompt).unwrap().hidden_states.to_vec_f32().unwrap();
    let error = relative_max_error(&embedded(&tuned), &embedded(&base));
    assert!(error > DIFFERENT, "the trained text encoder embeds the prompt as the base one does ({error:e})");
}

#[test]
fn a_base_text_encoder_in_transformers_4_names_is_trained_into_the_same_names() {
    let folders = folders();
    let model = folders.root.path().join("tiny-a-transformers-4");
    copy_folder(&fixture_dir("tiny-a"), &model);
    let file = model.join("text_encoder/model.safetensors");
    let bytes = std::fs::read(&file).unwrap();
    let base = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let prefixed: Vec<(String, safetensors::tensor::TensorView<'_>)> =
        base.tensors().into_iter().map(|(name, view)| (format!("text_model.{name}"), view)).collect();
    std::fs::write(&file, safetensors::serialize(prefixed, None).unwrap()).unwrap();
    let options =
        DreamBoothOptions { model, train_text_encoder: true, steps: 1, ..trained_options("from-transformers-4") };
    run(&options).unwrap();
    let tuned = std::fs::read(options.out.join("text_encoder/model.safetensors")).unwrap();
    let keys = weight_keys(&tuned);
    assert_eq!(keys, weight_keys(&std::fs::read(&file).unwrap()));
    assert!(keys.iter().all(|k| k.starts_with("text_model.")), "{keys:?}");
}

#[test]
fn the_memory_breakdown_counts_a_gradient_and_two_moments_per_parameter_and_prints_its_units() {
    let memory = MemoryBreakdown::new(3 << 30, 1 << 20, 512 << 20);
    assert_eq!((memory.gradients, memory.optimizer), (4 << 20, 8 << 20));
    assert_eq!(memory.total(), (3 << 30) + (12 << 20) + (512 << 20));
    let text = memory.to_string();
    assert!(text.starts_with("weights 3.00 GiB + gradients 4.00 MiB + AdamW state 8.00 MiB"), "{text}");
    assert!(text.ends_with("activations 512.00 MiB = 3.51 GiB"), "{text}");
}

/// SD-1.5-shaped models with constant weights (the kept bytes do not depend on the values): what
/// the text encoder and the U-Net's forward pass keep for the backward at batch 1 + 1 grows
/// linearly with the pixels (the fused attention keeps no probabilities), which a third size
/// checks, with the U-Net's layers recorded and checkpointed; the fits then give the memory of a
/// 512 px run, printed with and without the text encoder trained, as the job ran before (the
/// frozen pipeline kept beside the trained copy, activations recorded), as it runs with
/// `--gradient-checkpointing` (the pipeline freed once its work is done), and so in mixed
/// precision (`--dtype f16`: f16 activations over the same f32 weights, gradients and moments).
#[test]
#[ignore = "SD-1.5-sized: about 4.5 GiB and minutes on the software adapter; run with --ignored"]
fn sd_v1_5_activations_grow_linearly_with_the_pixels() {
    let mut config = StableDiffusionConfig::sd_v1_5();
    // The software adapter binds at most 128 MiB: the 49,408-token table (148 MiB) is counted, not
    // built; a shorter one keeps the same activations.
    let (vocab, shorter) = (config.text_encoder.vocab_size, 1000);
    config.text_encoder.vocab_size = shorter;
    let constant = |_: &str, _: &[usize]| Init::Constant(0.01);
    let mut unet_params = ParamStore::new(gpu(), 0, constant);
    let mut unet = UNet2DConditionModel::new(&mut Weights::new(&mut unet_params), &config.unet).unwrap();
    let mut encoder_params = ParamStore::new(gpu(), 0, constant);
    let mut encoder = ClipTextModel::new(&mut Weights::new(&mut encoder_params), &config.text_encoder).unwrap();
    let mut vae_params = ParamStore::new(gpu(), 0, constant);
    AutoencoderKL::new(&mut Weights::new(&mut vae_params), &config.vae).unwrap();
    let ids = Tensor::from_u32(gpu(), &[1; 2 * 77], [2, 77]).unwrap();
    let mut kept = |pixels: usize, checkpointing: bool, compute: DType| -> (u64, u64) {
        unet.set_gradient_checkpointing(checkpointing);
        unet.set_compute_dtype(compute);
        encoder.set_compute_dtype(compute);
        let live = || gpu().memory().live_bytes;
        let before = live();
        let context = encoder.forward(&ids).unwrap();
        let text = live() - before;
        let latent = pixels / 8;
        let latents = Tensor::zeros(gpu(), [2, 4, latent, latent], DType::F32).unwrap();
        let start = live();
        let prediction = unet.forward(&latents, &[10.0, 900.0], &context, &mut AttentionHook::none()).unwrap();
        let unet_kept = live() - start;
        drop(prediction);
        (text, unet_kept)
    };
    let sizes = [64, 128, 192];
    let pixels = |i: usize| (sizes[i] * sizes[i]) as f64;
    let mut at_512 = |checkpointing: bool, compute: DType| -> (u64, u64) {
        let measured: Vec<(u64, u64)> = sizes.iter().map(|&p| kept(p, checkpointing, compute)).collect();
        for (size, (text, unet_kept)) in sizes.iter().zip(&measured) {
            println!(
                "{size} px, checkpointing {checkpointing}, {compute:?}: text encoder keeps {text} B, U-Net keeps \
                 {unet_kept} B"
            );
        }
        let slope = |i: usize, j: usize| (measured[j].1 - measured[i].1) as f64 / (pixels(j) - pixels(i));
        let (small, large) = (slope(0, 1), slope(1, 2));
        println!(
            "U-Net: {small:.0} B per pixel from {} to {} px, {large:.0} from {} to {} px",
            sizes[0], sizes[1], sizes[1], sizes[2]
        );
        // Only the spatial tensors grow with the size, but the pool rounds every buffer up to a
        // size class (at most 12.5% more), so the slopes agree only within that.
        let error = (large - small).abs() / large;
        assert!(error < 0.125, "the kept bytes are not linear in the pixels ({error:.2e})");
        let text = measured[0].0;
        assert_eq!(measured.iter().map(|m| m.0).max(), Some(text), "the text encoder keeps the same at every size");
        ((measured[2].1 as f64 + large * (512.0 * 512.0 - pixels(2))) as u64, text)
    };
    let (recorded, text) = at_512(false, DType::F32);
    let (checkpointed, _) = at_512(true, DType::F32);
    let mixed = gpu().features().contains(wgpu::Features::SHADER_F16).then(|| at_512(true, DType::F16));
    assert!(checkpointed * 4 < recorded, "checkpointing keeps {checkpointed} B at 512 px, recording {recorded} B");
    let encoder_numel = encoder_params.numel() + (vocab - shorter) * config.text_encoder.hidden_size;
    let unet_numel = unet_params.numel();
    println!("parameters: U-Net {unet_numel}, text encoder {encoder_numel}, VAE {}", vae_params.numel());
    let pipeline = 4 * (unet_numel + encoder_numel + vae_params.numel()) as u64;
    let both = unet_numel + encoder_numel;
    let rows = [
        (
            "frozen pipeline kept, activations recorded, text encoder frozen",
            pipeline + 4 * unet_numel as u64,
            unet_numel,
            recorded,
        ),
        (
            "frozen pipeline kept, activations recorded, text encoder trained",
            pipeline + 4 * both as u64,
            both,
            recorded + text,
        ),
        (
            "pipeline freed, gradient checkpointing, text encoder frozen",
            4 * unet_numel as u64,
            unet_numel,
            checkpointed,
        ),
        ("pipeline freed, gradient checkpointing, text encoder trained", 4 * both as u64, both, checkpointed + text),
    ];
    let mixed_rows = mixed.map(|(kept, text)| {
        [
            ("pipeline freed, gradient checkpointing, mixed precision, text encoder frozen", unet_numel, kept),
            ("pipeline freed, gradient checkpointing, mixed precision, text encoder trained", both, kept + text),
        ]
        .map(|(what, trained, activations)| (what, 4 * trained as u64, trained, activations))
    });
    for (what, weights, trained, activations) in rows.into_iter().chain(mixed_rows.into_iter().flatten()) {
        println!("SD-1.5 at 512 px, batch 1 + 1, {what}: {}", MemoryBreakdown::new(weights, trained, activations));
    }
}
