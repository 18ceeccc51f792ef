//! `lfvoid goals`: a task's goal set from a folder of source observations. Sources are taken in
//! name order (shard k of n takes every n-th), inverted in batches with their inversions cached
//! in `OUT/inversions/`, edited one by one (or each edited by InstructPix2Pix, the baseline), and written as `OUT/<stem>.png` at the source's size
//! and `OUT/<small>/<stem>.png` at the agent's. A rerun skips finished goals; an image that fails
//! is recorded in the manifest and the job goes on.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use indicatif::ProgressBar;
use serde_json::json;

use crate::diffusion::control::{EditController, EditSpec};
use crate::diffusion::image::RgbImage;
use crate::diffusion::inversion::{null_text_early_stop, null_text_learning_rate, InversionSettings};
use crate::diffusion::pipeline::StableDiffusion;
use crate::diffusion::{DiffusionError, Result};
use crate::gpu::Precision;
use crate::jobs::edit::{check_blend_fits, edit_inversion};
use crate::jobs::goals::baseline::{check_instruct_model, instruct_goal, InstructGoals};
use crate::jobs::goals::manifest::{GoalEntry, Manifest};
use crate::jobs::goals::presets::Preset;
use crate::jobs::inversion_file::{inversion_path, model_name, InversionMeta, InversionRecord};
use crate::jobs::invert::read_source;
use crate::jobs::precision::{load_model, ModelDType};
use crate::Gpu;

/// The side of the goals the agent sees (DrQ-v2's 84×84 observations).
pub const AGENT_SIZE: usize = 84;

/// Everything `lfvoid goals` is asked to do.
#[derive(Debug, Clone)]
pub struct GoalsOptions {
    /// The preset the settings came from.
    pub preset: Preset,
    /// The diffusers SD 1.x folder (DreamBooth-tuned for the presets that want it).
    pub model: PathBuf,
    /// Weights and activations in f16 or f32 (None: f16 where the adapter has SHADER_F16).
    pub dtype: Option<ModelDType>,
    /// The folder of source PNGs.
    pub images: PathBuf,
    /// The output folder.
    pub out: PathBuf,
    /// Inversion settings (the prompt is the edit's source prompt).
    pub inversion: InversionSettings,
    /// The edit.
    pub spec: EditSpec,
    /// Images inverted together.
    pub batch: usize,
    /// (k, n): this run takes the sources whose index i has i mod n = k.
    pub shard: (usize, usize),
    /// Some: goals by InstructPix2Pix with these settings (the paper's baseline) instead of
    /// inversion and the preset's edit; `inversion` then gives only its steps and guidance.
    pub instruct: Option<InstructGoals>,
}

/// What a goals run did.
#[derive(Debug, Clone)]
pub struct GoalsReport {
    /// Goals made by this run.
    pub made: usize,
    /// Goals already on disk.
    pub skipped: usize,
    /// Sources that failed, with the reason.
    pub failed: Vec<(String, String)>,
    /// Mean seconds per goal made.
    pub seconds_per_goal: f64,
    /// The manifest written.
    pub manifest: PathBuf,
    /// The note when the folder's scheduler config was converted to DDIM.
    pub scheduler_note: Option<String>,
}

/// The source PNGs of `dir`, sorted by name, and the shard's share of them.
pub fn shard_sources(dir: &Path, shard: (usize, usize)) -> Result<Vec<PathBuf>> {
    let bad = |message: String| DiffusionError::Request { what: "--images", message };
    let (k, n) = shard;
    if n == 0 || k >= n {
        return Err(DiffusionError::Request {
            what: "--shard",
            message: format!("{k}/{n}: give k/n with 0 ≤ k < n (k is the array index, e.g. $SLURM_ARRAY_TASK_ID)"),
        });
    }
    let entries = std::fs::read_dir(dir).map_err(|e| bad(format!("{}: {e}; give a folder of PNGs", dir.display())))?;
    let mut sources: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x.eq_ignore_ascii_case("png")))
        .collect();
    if sources.is_empty() {
        return Err(bad(format!("{} holds no PNG; make sources with `lfvoid env collect`", dir.display())));
    }
    sources.sort();
    Ok(sources.into_iter().enumerate().filter(|(i, _)| i % n == k).map(|(_, p)| p).collect())
}

/// Every setting of a run, as the manifest records it: the settings asked for, and what they
/// come to on this model (the DDIM timesteps, the edit's step windows, mappers and token
/// positions, the precision), checked before any image is inverted.
fn parameters(sd: &StableDiffusion, options: &GoalsOptions) -> Result<serde_json::Value> {
    let s = &options.inversion;
    if let Some(instruct) = &options.instruct {
        check_instruct_model(sd)?;
        return Ok(json!({
            "method": "ip2p",
            "instruct": instruct,
            "steps": s.steps,
            "guidance": s.guidance,
            "timesteps": sd.scheduler().timesteps(s.steps)?,
            "agent_size": AGENT_SIZE,
            "dtype": dtype_name(sd),
        }));
    }
    if sd.config().image_channels() > 0 {
        return Err(DiffusionError::Request {
            what: "--model",
            message: "an InstructPix2Pix folder edits by instruction: pass --method ip2p --instruction \"...\"".into(),
        });
    }
    let controller = EditController::new(&options.spec, sd.tokenizer(), sd.gpu())?;
    Ok(json!({
        "inversion": {
            "prompt": s.prompt, "steps": s.steps, "guidance": s.guidance,
            "inner_steps": s.inner_steps, "method": s.method.name(),
            "learning_rate": [null_text_learning_rate(0), null_text_learning_rate(s.steps.saturating_sub(1))],
            "early_stop": [null_text_early_stop(0), null_text_early_stop(s.steps.saturating_sub(1))],
        },
        "timesteps": sd.scheduler().timesteps(s.steps)?,
        "edit": options.spec,
        "effective_edit": controller.effective(),
        "agent_size": AGENT_SIZE,
        "dtype": dtype_name(sd),
    }))
}

/// The precision the U-Net ran at, as `--dtype` spells it.
fn dtype_name(sd: &StableDiffusion) -> String {
    Precision::of(sd.unet().dtype()).name().to_string()
}

fn file_name(path: &Path) -> String {
    path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
}

fn stem(path: &Path) -> String {
    path.file_stem().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
}

/// Makes the goals of `options` not yet on disk; `progress` counts source images.
pub fn make_goals(
    gpu: &Gpu,
    options: &GoalsOptions,
    load_progress: &ProgressBar,
    progress: &ProgressBar,
) -> Result<GoalsReport> {
    if options.batch == 0 {
        return Err(DiffusionError::Request { what: "--batch", message: "0 images; use 1 or more".into() });
    }
    let sources = shard_sources(&options.images, options.shard)?;
    let sd = load_model(gpu, &options.model, options.dtype, load_progress)?;
    let mut manifest = Manifest {
        preset: options.preset.name().to_string(),
        parameters: parameters(&sd, options)?,
        model: model_name(&options.model),
        unet_fingerprint: sd.unet_fingerprint().to_string(),
        images: Default::default(),
    };
    // The parameters as a manifest file gives them back: serde_json parses a number to within
    // an ulp of the f64 it wrote, so an earlier manifest is compared with this text read back.
    let written: serde_json::Value = serde_json::from_str(&manifest.parameters.to_string())
        .map_err(|e| DiffusionError::Request { what: "--out", message: format!("the run's settings as JSON: {e}") })?;
    for (path, earlier) in Manifest::read_all(&options.out)? {
        if (&earlier.preset, &earlier.parameters, &earlier.unet_fingerprint)
            != (&manifest.preset, &written, &manifest.unet_fingerprint)
        {
            return Err(DiffusionError::Request {
                what: "--out",
                message: format!(
                    "{} was made with other settings or another model ({} on {}); give a new --out, or the same settings",
                    path.display(),
                    earlier.preset,
                    earlier.model
                ),
            });
        }
        manifest.images.extend(earlier.images);
    }
    let out = &options.out;
    let inversions = options.instruct.is_none().then(|| out.join("inversions"));
    for dir in [out.clone(), out.join(AGENT_SIZE.to_string())].into_iter().chain(inversions) {
        std::fs::create_dir_all(&dir).map_err(DiffusionError::write(&dir))?;
    }
    let manifest_path = out.join(Manifest::file_name(options.shard));
    let finished = |source: &Path| {
        manifest.images.get(&file_name(source)).is_some_and(|e| e.goal.as_ref().is_some_and(|g| out.join(g).is_file()))
    };
    let pending: Vec<PathBuf> = sources.iter().filter(|s| !finished(s)).cloned().collect();
    let skipped = sources.len() - pending.len();
    progress.set_length(pending.len() as u64);
    let (mut made, mut failed, mut seconds) = (0, Vec::new(), 0.0);
    for chunk in pending.chunks(options.batch) {
        let entries = match &options.instruct {
            Some(settings) => instructed_goals(&sd, options, settings, chunk),
            None => goals_of_chunk(&sd, options, chunk),
        };
        for entry in entries {
            match &entry.error {
                None => {
                    made += 1;
                    seconds += entry.seconds;
                }
                Some(error) => failed.push((entry.source.clone(), error.clone())),
            }
            manifest.images.insert(entry.source.clone(), entry);
            manifest.write(&manifest_path)?;
            progress.inc(1);
        }
    }
    manifest.write(&manifest_path)?;
    Ok(GoalsReport {
        made,
        skipped,
        failed,
        seconds_per_goal: if made > 0 { seconds / made as f64 } else { 0.0 },
        manifest: manifest_path,
        scheduler_note: sd.config().scheduler_origin.note(),
    })
}

/// Inverts the sources of one batch that have no usable cached inversion, then edits each;
/// every failure becomes the entry's error.
fn goals_of_chunk(sd: &StableDiffusion, options: &GoalsOptions, chunk: &[PathBuf]) -> Vec<GoalEntry> {
    let out = &options.out;
    let s = &options.inversion;
    let started = Instant::now();
    let inversion_file = |source: &Path| inversion_path(&out.join("inversions"), source);
    let cached = |source: &Path| -> Option<InversionRecord> {
        let path = inversion_file(source);
        let record = InversionRecord::read(sd.gpu(), &path).ok()?;
        let m = &record.meta;
        let same = m.method == s.method
            && m.made.as_ref().is_some_and(|made| made.prompt == s.prompt && made.guidance == s.guidance);
        (same && m.check_fits(&path, sd, &model_name(&options.model), s.steps).is_ok()).then_some(record)
    };
    let slots: Vec<Slot> = chunk
        .iter()
        .map(|source| match cached(source) {
            Some(record) => Slot::Done(Ok(record)),
            None => match read_source(source).and_then(|image| {
                let latent = sd.latent_size((image.height, image.width))?;
                check_blend_fits(sd, &options.spec, latent).map(|()| image)
            }) {
                Ok(image) => Slot::Invert(image),
                Err(error) => Slot::Done(Err(error)),
            },
        })
        .collect();
    let images: Vec<RgbImage> = slots.iter().filter_map(Slot::image).cloned().collect();
    let inverted = if images.is_empty() {
        Ok(Vec::new())
    } else {
        InversionMeta::new(sd, &model_name(&options.model), &s.prompt, s.steps, s.guidance, s.method).and_then(|meta| {
            let inversions = sd.invert(&images, s, &ProgressBar::hidden())?;
            Ok(inversions.into_iter().map(|inversion| InversionRecord { inversion, meta: meta.clone() }).collect())
        })
    };
    let mut inverted = inverted.map(Vec::into_iter).map_err(Arc::new);
    let records: Vec<Result<InversionRecord>> = slots
        .into_iter()
        .zip(chunk)
        .map(|(slot, source)| match slot {
            Slot::Done(record) => record,
            Slot::Invert(_) => match &mut inverted {
                Ok(records) => {
                    let record = records.next().ok_or(DiffusionError::Request {
                        what: "inversion",
                        message: "the batch gave fewer inversions than images".into(),
                    })?;
                    record.write(&inversion_file(source)).map(|()| record)
                }
                Err(error) => Err(DiffusionError::Batch { what: "inversion", source: Arc::clone(error) }),
            },
        })
        .collect();
    let inversion_seconds = started.elapsed().as_secs_f64() / chunk.len() as f64;
    chunk
        .iter()
        .zip(records)
        .map(|(source, record)| {
            let started = Instant::now();
            let inversion = record.is_ok().then(|| inversion_file(source));
            let goal = record.and_then(|record| {
                Ok(edit_inversion(sd, &record, &options.spec, s.guidance, &ProgressBar::hidden())?.target)
            });
            record_goal(out, source, goal, inversion, inversion_seconds + started.elapsed().as_secs_f64())
        })
        .collect()
}

/// One source of a chunk on its way to an inversion record.
enum Slot {
    /// Read from the cache, or failed before it could be inverted.
    Done(Result<InversionRecord>),
    /// Read, waiting for the chunk's one batched inversion.
    Invert(RgbImage),
}

impl Slot {
    /// The image waiting to be inverted, if any.
    fn image(&self) -> Option<&RgbImage> {
        match self {
            Slot::Invert(image) => Some(image),
            Slot::Done(_) => None,
        }
    }
}

/// Edits each source of one batch by its instruction (no inversion).
fn instructed_goals(
    sd: &StableDiffusion,
    options: &GoalsOptions,
    settings: &InstructGoals,
    chunk: &[PathBuf],
) -> Vec<GoalEntry> {
    let s = &options.inversion;
    chunk
        .iter()
        .map(|source| {
            let started = Instant::now();
            let goal = read_source(source).and_then(|image| instruct_goal(sd, image, settings, s.steps, s.guidance));
            record_goal(&options.out, source, goal, None, started.elapsed().as_secs_f64())
        })
        .collect()
}

/// Writes a made goal as `OUT/<stem>.png` and `OUT/84/<stem>.png` and records it, or records
/// why it failed; `seconds` is the time it took so far.
fn record_goal(
    out: &Path,
    source: &Path,
    goal: Result<RgbImage>,
    inversion: Option<PathBuf>,
    seconds: f64,
) -> GoalEntry {
    let started = Instant::now();
    let name = format!("{}.png", stem(source));
    let small = format!("{AGENT_SIZE}/{name}");
    let result = goal.and_then(|goal| {
        goal.resize(AGENT_SIZE, AGENT_SIZE).write_png(&out.join(&small))?;
        Ok(goal.write_png(&out.join(&name))?)
    });
    let ok = result.is_ok();
    let relative = |p: PathBuf| p.strip_prefix(out).map(|p| p.display().to_string()).ok();
    GoalEntry {
        source: file_name(source),
        goal: ok.then(|| name.clone()),
        goal_small: ok.then(|| small.clone()),
        inversion: inversion.filter(|_| ok).and_then(relative),
        seconds: seconds + started.elapsed().as_secs_f64(),
        error: result.err().map(|e| e.to_string()),
    }
}
