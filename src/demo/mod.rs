//! `lfvoid demo`: the method end to end on one task, small enough for a laptop's CPU. It renders
//! start observations and their real goals, edits the observations into goal images with the
//! task's preset (inversion, attention control, manifest), draws one edit's attention maps, scores
//! scripted trajectories with a reward classifier, and puts it all on one labelled sheet. Every
//! stage writes the files the corresponding command writes, in the same layout, so the output
//! folder is a worked example of `env collect`, `goals`, `attn-maps` and `reward-curve`.

mod embedded;
mod error;
mod readme;
mod sheet;

use std::path::{Path, PathBuf};

use indicatif::ProgressBar;
use lfvoid_envs::output::{collect, progress_bar, spinner, write_png, CollectRequest};
use lfvoid_envs::render::Renderer;
use lfvoid_envs::{Env, EnvConfig, TaskKind};

pub use embedded::{write_embedded_model, EMBEDDED_MODEL_NAME};
pub use error::{DemoError, DemoResult};

use crate::diffusion::image::RgbImage;
use crate::diffusion::inversion::{InversionMethod, InversionSettings};
use crate::jobs::attn_maps::{attn_maps, AttnMapsOptions};
use crate::jobs::goals::batch::{make_goals, GoalsOptions, GoalsReport};
use crate::jobs::goals::presets::Preset;
use crate::jobs::inversion_file::inversion_path;
use crate::jobs::precision::ModelDType;
use crate::rl::reward_curve::{reward_curve, ClassifierTraining, CurveScorer, Negatives, RewardCurveRequest};
use crate::Gpu;

/// Side of the rendered start observations and real goals (the paper's source size).
pub const SOURCE_SIZE: u32 = 512;

/// Everything `lfvoid demo` is asked to do; its defaults fit the built-in model in a few minutes on
/// two CPU cores.
#[derive(Debug, Clone, clap::Args)]
pub struct DemoOptions {
    /// push, wipe or led.
    #[arg(long, default_value = "led")]
    pub task: TaskKind,
    /// A diffusers Stable Diffusion 1.x folder [default: the tiny random model built into lfvoid,
    /// whose goals are noise by construction].
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Weights and activations in f16 (half the memory) or f32 [default: f16 where the adapter
    /// has SHADER_F16, f32 elsewhere].
    #[arg(long, value_enum)]
    pub dtype: Option<ModelDType>,
    /// Start observations rendered and edited (seeds 0, 1, …).
    #[arg(long, default_value_t = 8)]
    pub sources: usize,
    /// Side in pixels of the images the model edits, a multiple of 8 (512 for a real model, as
    /// the paper).
    #[arg(long = "size", default_value_t = 64)]
    pub model_size: usize,
    /// DDIM steps of inversion and editing (the paper: 50).
    #[arg(long, default_value_t = 10)]
    pub steps: usize,
    /// Null-text Adam updates per DDIM step at most (the paper: 5 or 10).
    #[arg(long, default_value_t = 2)]
    pub inner_steps: usize,
    /// Epochs of the reward classifier (the paper: 200).
    #[arg(long, default_value_t = 30)]
    pub epochs: usize,
    /// Scripted trajectories the reward curve scores (the paper: 5).
    #[arg(long, default_value_t = 3)]
    pub trajectories: usize,
    /// The output folder.
    #[arg(long)]
    pub out: PathBuf,
}

/// The goal-generation preset of a task's simulated version.
pub fn preset_of(task: TaskKind) -> Preset {
    match task {
        TaskKind::Push => Preset::PushSim,
        TaskKind::Wipe => Preset::WipeSim,
        TaskKind::Led => Preset::LedSim,
    }
}

/// The files a demo wrote, by stage.
#[derive(Debug, Clone)]
pub struct DemoReport {
    /// The model folder the goals were made with.
    pub model: PathBuf,
    /// What the goal-set job did.
    pub goals: GoalsReport,
    /// The one-page summary.
    pub summary: PathBuf,
    /// The README describing the folder.
    pub readme: PathBuf,
}

/// The folders of a demo's output, named once for every stage and the README.
#[derive(Debug, Clone)]
pub struct DemoLayout {
    /// The built-in model, written out when no `--model` is given.
    pub model: PathBuf,
    /// Start observations at 512 px with their states (`env collect`'s layout).
    pub sources: PathBuf,
    /// The solved states of the same seeds at 512 px.
    pub real_goals: PathBuf,
    /// The sources at the model's size, the goal job's input.
    pub model_sources: PathBuf,
    /// The goal set (`goals`' layout: goals, 84/, inversions/, manifest.json).
    pub goals: PathBuf,
    /// One edit's cross-attention maps (`attn-maps`' figure).
    pub attention_maps: PathBuf,
    /// The reward-curve check (`reward-curve`'s layout).
    pub reward_curve: PathBuf,
    /// The summary sheet.
    pub summary: PathBuf,
    /// The folder's README.
    pub readme: PathBuf,
}

impl DemoLayout {
    /// The layout under `out` for images edited at `model_size` pixels.
    pub fn new(out: &Path, model_size: usize) -> Self {
        Self {
            model: out.join("model"),
            sources: out.join("sources"),
            real_goals: out.join("real-goals"),
            model_sources: out.join(format!("sources-{model_size}")),
            goals: out.join("goals"),
            attention_maps: out.join("attention-maps.png"),
            reward_curve: out.join("reward-curve"),
            summary: out.join("summary.png"),
            readme: out.join("README.md"),
        }
    }
}

/// A bar for one stage, counted in `unit`.
fn stage_bar(stage: &str, unit: &str, length: usize) -> ProgressBar {
    progress_bar(&format!("{stage:<16}"), unit, length as u64)
}

/// The PNG names of `env collect` for the first `count` seeds of `task`, in seed order.
fn source_stems(task: TaskKind, count: usize) -> Vec<String> {
    (0..count).map(|i| format!("{task}_{i:05}")).collect()
}

fn checked(options: &DemoOptions) -> DemoResult<()> {
    let request = |what: &'static str, message: String| Err(DemoError::Request { what, message });
    if options.sources == 0 {
        return request("--sources", "0 sources; give 1 or more".into());
    }
    if options.model_size == 0 || !options.model_size.is_multiple_of(8) {
        return request(
            "--size",
            format!("{} px; give a multiple of 8 (the VAE's factor), e.g. 64", options.model_size),
        );
    }
    if options.steps < 2 {
        return request("--steps", format!("{} DDIM steps; give 2 or more", options.steps));
    }
    if let Some(model) = &options.model {
        if !model.join("model_index.json").is_file() {
            return request(
                "--model",
                format!("{} holds no model_index.json; give a diffusers Stable Diffusion 1.x folder", model.display()),
            );
        }
    }
    if options.trajectories == 0 || options.epochs == 0 {
        return request("--trajectories/--epochs", "give 1 or more of each".into());
    }
    Ok(())
}

/// Renders the start observations (resumably, as `env collect` does) and their real goals.
fn render_sources(gpu: &Gpu, options: &DemoOptions, layout: &DemoLayout) -> DemoResult<()> {
    let request = CollectRequest {
        task: options.task,
        count: options.sources,
        size: SOURCE_SIZE,
        out: layout.sources.clone(),
        first_seed: 0,
        camera: None,
    };
    collect(&request, gpu.device(), gpu.queue())?;
    std::fs::create_dir_all(&layout.real_goals).map_err(DemoError::write(&layout.real_goals))?;
    let bar = stage_bar("real goals", "images", options.sources);
    let mut renderer = Renderer::new(gpu.device(), gpu.queue(), SOURCE_SIZE)?;
    let config = EnvConfig::new(options.task);
    for (seed, stem) in source_stems(options.task, options.sources).iter().enumerate() {
        let env = Env::new(config, seed as u64);
        let frames = renderer.render(&[env.scene(true)])?;
        write_png(&layout.real_goals.join(format!("{stem}.png")), &frames, 0)?;
        bar.inc(1);
    }
    bar.finish();
    Ok(())
}

/// The sources resized (area averaging) to the side the model edits.
fn shrink_sources(options: &DemoOptions, layout: &DemoLayout) -> DemoResult<()> {
    std::fs::create_dir_all(&layout.model_sources).map_err(DemoError::write(&layout.model_sources))?;
    for stem in source_stems(options.task, options.sources) {
        let image = read_png(&layout.sources.join(format!("{stem}.png")))?;
        let small = image.resize(options.model_size, options.model_size);
        small.write_png(&layout.model_sources.join(format!("{stem}.png")))?;
    }
    Ok(())
}

/// A PNG the demo wrote or collected, its failure named as a read.
fn read_png(path: &Path) -> DemoResult<RgbImage> {
    RgbImage::read_png(path).map_err(DemoError::Read)
}

/// Inverts and edits every source with the task's preset, then draws the first edit's maps.
fn make_demo_goals(gpu: &Gpu, options: &DemoOptions, layout: &DemoLayout, model: &Path) -> DemoResult<GoalsReport> {
    let preset = preset_of(options.task);
    let spec = preset.spec(options.steps);
    let goals = GoalsOptions {
        preset,
        model: model.to_path_buf(),
        images: layout.model_sources.clone(),
        out: layout.goals.clone(),
        inversion: InversionSettings {
            prompt: spec.source_prompt.clone(),
            steps: options.steps,
            inner_steps: options.inner_steps,
            method: InversionMethod::NullText,
            ..InversionSettings::default()
        },
        spec: spec.clone(),
        batch: options.sources,
        shard: (0, 1),
        instruct: None,
        dtype: options.dtype,
    };
    let loading = ProgressBar::hidden();
    let bar = stage_bar("goals", "images", options.sources);
    let report = make_goals(gpu, &goals, &loading, &bar)?;
    bar.finish();
    if let Some((source, error)) = report.failed.first() {
        return Err(DemoError::Goal { image: source.clone(), message: error.clone() });
    }
    let first = layout.model_sources.join(format!("{}.png", source_stems(options.task, 1)[0]));
    let maps = AttnMapsOptions {
        model: model.to_path_buf(),
        inversion: inversion_path(&layout.goals.join("inversions"), &first),
        spec,
        guidance: goals.inversion.guidance,
        res: attention_side(options.model_size),
        out: layout.attention_maps.clone(),
        dtype: options.dtype,
    };
    let bar = stage_bar("attention maps", "steps", options.steps);
    attn_maps(gpu, &maps, &loading, &bar)?;
    bar.finish();
    Ok(report)
}

/// The side of the maps drawn: the paper's 16×16 at 512 px, i.e. the latent side / 4, at least
/// the coarsest cross-attention the small U-Nets have (the latent side itself).
fn attention_side(model_size: usize) -> usize {
    let latent = model_size / 8;
    if latent >= 64 {
        latent / 4
    } else {
        latent
    }
}

/// Runs the whole demo; `progress` bars are drawn per stage on stderr.
pub fn run_demo(gpu: &Gpu, options: &DemoOptions) -> DemoResult<DemoReport> {
    checked(options)?;
    let layout = DemoLayout::new(&options.out, options.model_size);
    std::fs::create_dir_all(&options.out).map_err(DemoError::write(&options.out))?;
    let model = match &options.model {
        Some(model) => model.clone(),
        None => {
            write_embedded_model(&layout.model)?;
            layout.model.clone()
        }
    };
    render_sources(gpu, options, &layout)?;
    shrink_sources(options, &layout)?;
    let goals = make_demo_goals(gpu, options, &layout, &model)?;
    let curve = reward_curve_stage(gpu, options, &layout)?;
    sheet::write_summary(options, &layout, &curve)?;
    readme::write_readme(options, &layout, &model, &curve)?;
    Ok(DemoReport { model, goals, summary: layout.summary.clone(), readme: layout.readme.clone() })
}

/// What the reward-curve stage measured, for the sheet and the README.
#[derive(Debug, Clone)]
pub struct RewardCurveSummary {
    /// The curve figure.
    pub plot: PathBuf,
    /// Trajectories scored.
    pub trajectories: usize,
    /// How well the scores tell the trajectories' last frames from their first.
    pub auc: f64,
}

/// Side of the observations the reward classifier sees: smaller than the agent's 84 so the
/// demo's classifier trains in about a minute on two CPU cores.
const REWARD_SIZE: u32 = 48;
/// Random-policy frames per source, the classifier's negatives.
const NEGATIVES_PER_SOURCE: usize = 4;
/// Hidden width of the demo's classifier head (the paper's 1024 is for 84 px).
const REWARD_HIDDEN: usize = 256;

/// Trains a classifier on the real goals against random-policy frames and scores scripted
/// trajectories, as `lfvoid reward-curve` does.
fn reward_curve_stage(gpu: &Gpu, options: &DemoOptions, layout: &DemoLayout) -> DemoResult<RewardCurveSummary> {
    let request = RewardCurveRequest {
        task: options.task,
        scorer: CurveScorer::Classifier {
            positives: layout.real_goals.clone(),
            negatives: Negatives::Random(NEGATIVES_PER_SOURCE * options.sources),
            training: ClassifierTraining {
                epochs: options.epochs,
                batch: options.sources.min(32),
                lr: 1e-4,
                hidden_dim: REWARD_HIDDEN,
                seed: 1,
            },
        },
        trajectories: options.trajectories,
        episodes: None,
        size: REWARD_SIZE,
        out: layout.reward_curve.clone(),
    };
    let bar = spinner("reward curve: training the classifier, scoring trajectories");
    let curves = reward_curve(&request, gpu)?;
    bar.finish_with_message(format!("reward curve: AUC {:.2}", curves.auc));
    Ok(RewardCurveSummary {
        plot: layout.reward_curve.join("curve.png"),
        trajectories: curves.trajectories.len(),
        auc: curves.auc,
    })
}
