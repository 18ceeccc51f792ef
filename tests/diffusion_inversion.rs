//! Inversion against the reference (tools/reference/make_inversion_golden.py) on both tiny
//! configs: DDIM-inversion latents, null-text embeddings and the guided reconstruction, with two
//! images inverted in one batch while the reference inverts each alone; the inversion file's
//! round trip and its refusal of another model or step count.

mod diffusion_fixture;

use std::path::PathBuf;

use diffusion_fixture::{gpu, model, relative_max_error, Golden};
use indicatif::ProgressBar;
use lfvoid::diffusion::control::AttentionHook;
use lfvoid::diffusion::ddim_step::ddim_step;
use lfvoid::diffusion::edit_sampling::EditRequest;
use lfvoid::diffusion::image::RgbImage;
use lfvoid::diffusion::inversion::{null_text_early_stop, Inversion, InversionMethod, InversionSettings};
use lfvoid::diffusion::DiffusionError;
use lfvoid::jobs::inversion_file::{InversionMeta, InversionRecord};
use lfvoid::ops::layout::concat;
use lfvoid::Tensor;

/// DDIM inversion is a chain of S deterministic U-Net steps: float32 kernel differences (~1e-6)
/// grow by the steps' gain; 1e-3 leaves room for that at S = 5.
const LATENTS_TOLERANCE: f32 = 1e-3;
/// Adam's first steps move each entry by about ±lr whatever the gradient's size, so a gradient
/// entry near zero whose sign differs between kernels moves that entry by 2·lr against the other
/// side: ~1e-3 relative to embeddings of magnitude ~1-10 per flip.
const NULL_TOLERANCE: f32 = 5e-3;

fn inversion_dir(config: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/inversion").join(config)
}

fn settings(golden: &Golden) -> InversionSettings {
    InversionSettings {
        prompt: golden.get(&["prompt"]).as_str().unwrap().to_string(),
        steps: golden.get(&["steps"]).as_u64().unwrap() as usize,
        guidance: golden.get(&["guidance"]).as_f64().unwrap() as f32,
        inner_steps: golden.get(&["inner_steps"]).as_u64().unwrap() as usize,
        method: InversionMethod::NullText,
    }
}

fn sources(golden: &Golden, dir: &std::path::Path) -> Vec<(String, RgbImage)> {
    golden
        .get(&["images"])
        .as_array()
        .unwrap()
        .iter()
        .map(|i| i["file"].as_str().unwrap().to_string())
        .map(|file| {
            let image = RgbImage::read_png(&dir.join(&file)).unwrap();
            (file, image)
        })
        .collect()
}

fn stacked(tensors: &[Tensor]) -> Vec<f32> {
    concat(&tensors.iter().collect::<Vec<_>>(), 0).unwrap().to_vec_f32().unwrap()
}

fn check(config: &str) {
    let dir = inversion_dir(config);
    let golden = Golden::read_files(&dir, "inversion");
    let sd = model(config);
    let settings = settings(&golden);
    let sources = sources(&golden, &dir);
    let images: Vec<RgbImage> = sources.iter().map(|(_, image)| image.clone()).collect();
    let mut direct = settings.clone();
    direct.method = InversionMethod::Direct;
    let trajectories = sd.invert(&images, &direct, &ProgressBar::hidden()).unwrap();
    let inversions = sd.invert(&images, &settings, &ProgressBar::hidden()).unwrap();
    for (((file, _), inversion), trajectory) in sources.iter().zip(&inversions).zip(&trajectories) {
        let latents = trajectory.ddim_latents.as_ref().expect("direct inversion keeps the trajectory");
        let error = relative_max_error(&stacked(latents), &golden.values(&format!("{file}.ddim_latents")).1);
        println!("{config} {file} DDIM-inversion latents: relative max error {error:.2e}");
        assert!(error <= LATENTS_TOLERANCE, "{config} {file}: DDIM latents off by {error:.2e}");

        let error = relative_max_error(
            &stacked(&inversion.null_embeddings),
            &golden.values(&format!("{file}.null_embeddings")).1,
        );
        println!("{config} {file} null embeddings: relative max error {error:.2e}");
        assert!(error <= NULL_TOLERANCE, "{config} {file}: null embeddings off by {error:.2e}");

        let request =
            EditRequest { prompts: vec![settings.prompt.clone()], steps: settings.steps, guidance: settings.guidance };
        let reconstruction = sd.edit(inversion, &request, None, &ProgressBar::hidden()).unwrap();
        let error = relative_max_error(
            &reconstruction.to_vec_f32().unwrap(),
            &golden.values(&format!("{file}.reconstruction")).1,
        );
        println!("{config} {file} reconstruction: relative max error {error:.2e}");
        assert!(error <= LATENTS_TOLERANCE, "{config} {file}: reconstruction off by {error:.2e}");
    }
}

#[test]
fn tiny_a_matches_the_reference_inversion() {
    check("tiny-a");
}

#[test]
fn tiny_b_matches_the_reference_inversion() {
    check("tiny-b");
}

fn quick_inversion(config: &str, method: InversionMethod) -> (InversionSettings, Inversion) {
    let dir = inversion_dir(config);
    let golden = Golden::read_files(&dir, "inversion");
    let mut settings = settings(&golden);
    settings.method = method;
    let image = sources(&golden, &dir).remove(0).1;
    let inversion = model(config).invert(&[image], &settings, &ProgressBar::hidden()).unwrap().remove(0);
    (settings, inversion)
}

#[test]
fn direct_inversion_keeps_the_source_branch_on_the_trajectory() {
    let (settings, inversion) = quick_inversion("tiny-a", InversionMethod::Direct);
    let request = EditRequest {
        prompts: vec![settings.prompt.clone(), "A green cylinder on a white table".into()],
        steps: settings.steps,
        guidance: settings.guidance,
    };
    let out = model("tiny-a").edit(&inversion, &request, None, &ProgressBar::hidden()).unwrap();
    let source = lfvoid::ops::layout::narrow(&out, 0, 0, 1).unwrap().to_vec_f32().unwrap();
    let z0 = inversion.ddim_latents.as_ref().unwrap()[0].to_vec_f32().unwrap();
    assert_eq!(source, z0, "the source branch ends on x'_0 exactly");
    let target = lfvoid::ops::layout::narrow(&out, 0, 1, 1).unwrap().to_vec_f32().unwrap();
    assert!(relative_max_error(&target, &z0) > 1e-3, "the target branch follows its own prompt");
}

#[test]
fn inversion_files_round_trip_and_refuse_another_model_or_step_count() {
    let sd = model("tiny-a");
    let (settings, inversion) = quick_inversion("tiny-a", InversionMethod::NegativePrompt);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("inv.safetensors");
    let meta =
        InversionMeta::new(sd, "tiny-a", &settings.prompt, settings.steps, settings.guidance, settings.method).unwrap();
    InversionRecord { inversion: inversion.clone(), meta: meta.clone() }.write(&path).unwrap();
    let read = InversionRecord::read(gpu(), &path).unwrap();
    assert_eq!(read.meta, meta);
    assert_eq!(read.inversion.latent_t.to_vec_f32().unwrap(), inversion.latent_t.to_vec_f32().unwrap());
    assert_eq!(stacked(&read.inversion.null_embeddings), stacked(&inversion.null_embeddings));
    assert_eq!(read.meta.check_fits(&path, sd, "tiny-a", settings.steps).unwrap(), None, "no warning");

    let error = read.meta.check_fits(&path, sd, "tiny-a", settings.steps + 1).unwrap_err();
    assert!(matches!(error, DiffusionError::InversionFile { .. }), "{error:?}");
    assert!(error.to_string().contains(&format!("--steps {}", settings.steps)), "{error}");
    let error = read.meta.check_fits(&path, model("tiny-b"), "tiny-b", settings.steps).unwrap_err();
    let message = error.to_string();
    assert!(message.contains("tiny-a") && message.contains("tiny-b"), "names both models: {message}");

    std::fs::write(&path, b"not safetensors").unwrap();
    assert!(matches!(InversionRecord::read(gpu(), &path).unwrap_err(), DiffusionError::InversionFile { .. }));
}

#[test]
fn null_text_early_stop_keeps_the_update_of_the_iteration_that_meets_it() {
    let sd = model("tiny-a");
    let golden = Golden::read_files(&inversion_dir("tiny-a"), "inversion");
    let settings = InversionSettings { steps: 1, ..settings(&golden) };
    let (shape, latents) = golden.values("source0.png.ddim_latents");
    let x_t =
        Tensor::from_f32(gpu(), &latents[latents.len() - shape[2..].iter().product::<usize>()..], shape[1..].to_vec())
            .unwrap();
    let embed = |prompt: &str| sd.encode_prompts(&[prompt.to_string()]).unwrap().hidden_states;
    let (cond, empty) = (embed(&settings.prompt), embed(""));
    // A one-step trajectory whose target is the guided step from the empty embedding plus
    // `offset` everywhere: the first inner loss is offset², and its gradient is not zero.
    let t = sd.scheduler().timesteps(1).unwrap()[0];
    let eps = sd.predict_noise(&x_t, t, Some(&empty), &cond, settings.guidance, &mut AttentionHook::none()).unwrap();
    let guided = ddim_step(&sd.scheduler().coefficients(t, 1, 0.0).unwrap(), &eps, &x_t, None).unwrap();
    let fit = |offset: f32, inner_steps: usize| {
        let target =
            guided.add(&Tensor::from_f32(gpu(), &vec![offset; x_t.numel()], x_t.dims().to_vec()).unwrap()).unwrap();
        let settings = InversionSettings { inner_steps, ..settings.clone() };
        let (nulls, losses) =
            sd.null_text_inversion(&[target, x_t.clone()], &cond, &empty, &settings, &ProgressBar::hidden()).unwrap();
        (nulls[0].to_vec_f32().unwrap(), losses[0][0])
    };
    let ((three, loss), (one, _)) = (fit(1e-3, 3), fit(1e-3, 1));
    assert!(loss < null_text_early_stop(0), "loss {loss:.3e} is under the threshold");
    assert_eq!(three, one, "the loop stopped after its first update");
    let moved = relative_max_error(&three, &empty.to_vec_f32().unwrap());
    assert!(moved > 1e-4, "the update of the iteration that met the threshold is kept (moved {moved:.1e})");
    // Far from the target the loss stays above the threshold and three updates differ from one.
    let ((three, loss), (one, _)) = (fit(1.0, 3), fit(1.0, 1));
    assert!(loss >= null_text_early_stop(0), "loss {loss:.3e}");
    assert_ne!(three, one);
}

/// Writes `tensors` (name, shape, values) as a safetensors file with no metadata, as another
/// implementation of null-text inversion would.
fn write_foreign(path: &std::path::Path, tensors: &[(&str, Vec<usize>, Vec<f32>)]) {
    let views = tensors.iter().map(|(name, shape, values)| {
        let view = safetensors::tensor::TensorView::new(
            safetensors::tensor::Dtype::F32,
            shape.clone(),
            bytemuck::cast_slice(values),
        );
        (*name, view.unwrap())
    });
    std::fs::write(path, safetensors::tensor::serialize(views, None).unwrap()).unwrap();
}

#[test]
fn an_inversion_from_another_implementation_is_read_with_one_warning() {
    let sd = model("tiny-a");
    let (settings, inversion) = quick_inversion("tiny-a", InversionMethod::NegativePrompt);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("foreign.safetensors");
    let nulls = stacked(&inversion.null_embeddings);
    let width = nulls.len() / (settings.steps * 77);
    let latent = inversion.latent_t.to_vec_f32().unwrap();
    // null_embeddings as a stack of [1, 77, D] tensors: [S, 1, 77, D].
    write_foreign(
        &path,
        &[
            ("latent_T", inversion.latent_t.dims().to_vec(), latent.clone()),
            ("null_embeddings", vec![settings.steps, 1, 77, width], nulls.clone()),
        ],
    );
    let read = InversionRecord::read(gpu(), &path).unwrap();
    assert_eq!(
        (read.meta.steps, read.meta.method, &read.meta.made),
        (settings.steps, InversionMethod::NullText, &None)
    );
    assert_eq!(stacked(&read.inversion.null_embeddings), nulls);
    assert_eq!(read.inversion.latent_t.to_vec_f32().unwrap(), latent);
    let warning = read.meta.check_fits(&path, sd, "tiny-a", settings.steps).unwrap().expect("a warning");
    assert!(warning.starts_with("warning: ") && !warning.contains('\n'), "one line: {warning}");
    assert!(warning.contains(&format!("{} steps from `null_embeddings`", settings.steps)), "{warning}");
    assert!(warning.contains("model check is skipped"), "{warning}");
    let other = read.meta.check_fits(&path, model("tiny-b"), "tiny-b", settings.steps).unwrap();
    assert!(other.is_some_and(|w| w.contains("`tiny-b`")), "nothing says which model made it");
    let error = read.meta.check_fits(&path, sd, "tiny-a", settings.steps + 1).unwrap_err();
    assert!(error.to_string().contains(&format!("--steps {}", settings.steps)), "{error}");

    write_foreign(
        &path,
        &[("latent_T", inversion.latent_t.dims().to_vec(), latent), ("null_embeddings", vec![nulls.len()], nulls)],
    );
    let error = InversionRecord::read(gpu(), &path).unwrap_err().to_string();
    assert!(error.contains("expected [S, 77, D] or [S, 1, 77, D]"), "{error}");
}

#[test]
fn images_the_model_cannot_take_are_refused_with_the_fix() {
    let sd = model("tiny-a");
    let odd = RgbImage { width: 60, height: 60, pixels: vec![128; 60 * 60 * 3] };
    let message = sd.encode_images(&[odd]).unwrap_err().to_string();
    assert!(message.contains("60×60") && message.contains("multiples of"), "{message}");
    let (a, b) = (
        RgbImage { width: 64, height: 64, pixels: vec![0; 64 * 64 * 3] },
        RgbImage { width: 128, height: 64, pixels: vec![0; 128 * 64 * 3] },
    );
    let message = sd.encode_images(&[a, b]).unwrap_err().to_string();
    assert!(message.contains("one size"), "{message}");
}
