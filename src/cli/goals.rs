//! `lfvoid invert`, `edit`, `goals` and `attn-maps`: parse arguments, call the goal-generation
//! library, print notes, progress and peak memory.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use lfvoid::diffusion::control::{BoundingBox, DirectedSpec, EditSpec, StructureMode};
use lfvoid::diffusion::inversion::{InversionMethod, InversionSettings};
use lfvoid::gpu::Gpu;
use lfvoid::jobs::attn_maps::{attn_maps, AttnMapsOptions};
use lfvoid::jobs::edit::{edit, EditOptions};
use lfvoid::jobs::generate::Profile;
use lfvoid::jobs::goals::baseline::InstructGoals;
use lfvoid::jobs::goals::batch::{make_goals, GoalsOptions};
use lfvoid::jobs::goals::presets::Preset;
use lfvoid::jobs::invert::{invert, InvertOptions};
use lfvoid::jobs::precision::ModelDType;
use lfvoid_envs::output::{bytes_counter, progress_bar};

/// Writes a run's device counts to `path` when `--profile` gave one, and says so.
pub fn write_profile(profile: &Profile, path: Option<&std::path::Path>) -> Result<()> {
    if let Some(path) = path {
        profile.write(path)?;
        eprintln!("wrote {} ({:.0} dispatches per U-Net call)", path.display(), profile.dispatches_per_unet_call);
    }
    Ok(())
}

/// Runs `lfvoid invert`.
pub fn run_invert(options: InvertOptions) -> Result<()> {
    let gpu = Gpu::from_env().context("opening the GPU")?;
    let (loading, progress) = (bytes_counter("loading"), progress_bar("inverting", "U-Net calls", 0));
    let report = invert(&gpu, &options, &loading, &progress)
        .with_context(|| format!("inverting with {}", options.model.display()))?;
    loading.finish_and_clear();
    progress.finish();
    if let Some(note) = &report.scheduler_note {
        eprintln!("{note}");
    }
    for (path, loss) in report.written.iter().zip(&report.mean_losses) {
        match loss {
            Some(loss) => eprintln!("wrote {} (mean null-text loss {loss:.3e})", path.display()),
            None => eprintln!("wrote {}", path.display()),
        }
    }
    eprintln!("peak GPU memory: {:.1} MiB", report.peak_bytes as f64 / (1024.0 * 1024.0));
    Ok(())
}

/// The edit settings shared by `lfvoid edit`, `goals` and `attn-maps`; each one given replaces
/// the base edit's value (the defaults for `edit`, the preset's for `goals`).
#[derive(Args)]
pub struct EditFlags {
    /// The target prompt [default: the source prompt, as structure edits use]. With as many
    /// words as the source, Replace maps word k to word k (a word of another token count weighted
    /// 1/len) and pairs every later token with its own counterpart; prompt-to-prompt's
    /// `get_replacement_mapper` instead writes `mapper[j, j]` after such a word, and so pairs
    /// source "a" with target "cylinder" in "a red cylinder …" → "a chartreuse cylinder …".
    /// With another word count, Refine aligns the unpadded token sequences as prompt-to-prompt's
    /// `get_refinement_mapper` does.
    #[arg(long)]
    target_prompt: Option<String>,
    /// Cross-attention replacement for steps i < int(s·(steps+1)) [default: 0.8].
    #[arg(long)]
    cross_steps: Option<f32>,
    /// Self-attention injection for steps i < int(steps·s), on maps of at most 32×32 queries [default: 0].
    #[arg(long)]
    self_steps: Option<f32>,
    /// WORD=W: multiply the target's maps of WORD by W while cross replacement runs (repeatable).
    #[arg(long = "reweight", value_parser = parse_reweight)]
    reweight: Vec<(String, f32)>,
    /// Words whose maps make LocalBlend's mask (blending from 20% of the steps on) [default: none;
    /// the appearance presets': markings nothing (wipe), red green (led-sim), yellow dark
    /// (led-real)].
    #[arg(long = "blend", num_args = 1..)]
    blend: Vec<String>,
    /// x0,x1,y0,y1 in [0, 1] (x right, y down): a structure edit moving --tokens into this box.
    #[arg(long = "box", value_parser = parse_box)]
    bbox: Option<BoundingBox>,
    /// Token indices (0 = the start token) of the object to move: I,J,… with ranges A..B inclusive.
    #[arg(long, value_parser = parse_tokens)]
    tokens: Option<TokenList>,
    /// Trailing tokens strengthened too, from the first end-of-text token [default: 20].
    #[arg(long)]
    trailing: Option<usize>,
    /// Steps at the start edited by Directed Diffusion [default: 10].
    #[arg(long)]
    dd_steps: Option<usize>,
    /// Factor on every map entry outside the box or of other tokens [default: 0.01; the push
    /// presets: 1]. 0.01 is Directed Diffusion's own weakening; the presets weaken by 1, as the
    /// released LfVoid scripts do (their weakening mask is boolean, so the 0.01 written there
    /// becomes 1 and nothing is weakened). Give `--dd-weaken 0.01` for Directed Diffusion's own.
    #[arg(long)]
    dd_weaken: Option<f32>,
    /// p2p-dd: Directed Diffusion on the source's injected maps (the paper's); dd: on the
    /// target's own [default: p2p-dd].
    #[arg(long, value_parser = parse_structure)]
    structure: Option<StructureMode>,
}

impl EditFlags {
    /// `base` with every flag given put in; an error when a structure flag comes without the
    /// box and tokens it needs.
    pub fn apply(&self, mut base: EditSpec) -> Result<EditSpec> {
        if let Some(target) = &self.target_prompt {
            base.target_prompts = vec![target.clone()];
        }
        base.cross_steps = self.cross_steps.unwrap_or(base.cross_steps);
        base.self_steps = self.self_steps.unwrap_or(base.self_steps);
        if !self.reweight.is_empty() {
            base.reweight = self.reweight.clone();
        }
        if !self.blend.is_empty() {
            base.blend_words = self.blend.clone();
        }
        let mut directed = match (base.directed.take(), self.bbox, &self.tokens) {
            (Some(d), _, _) => Some(d),
            (None, Some(bbox), Some(tokens)) => Some(DirectedSpec::new(bbox, tokens.0.clone())),
            (None, None, None) => None,
            (None, _, _) => anyhow::bail!("a structure edit needs both --box x0,x1,y0,y1 and --tokens I,J,…"),
        };
        match &mut directed {
            Some(d) => {
                d.bbox = self.bbox.unwrap_or(d.bbox);
                d.tokens = self.tokens.clone().map_or(d.tokens.clone(), |t| t.0);
                d.trailing = self.trailing.unwrap_or(d.trailing);
                d.steps = self.dd_steps.unwrap_or(d.steps);
                d.weaken = self.dd_weaken.unwrap_or(d.weaken);
                d.mode = self.structure.unwrap_or(d.mode);
            }
            None if self.trailing.is_some()
                || self.dd_steps.is_some()
                || self.dd_weaken.is_some()
                || self.structure.is_some() =>
            {
                anyhow::bail!("--trailing, --dd-steps, --dd-weaken and --structure shape a structure edit: add --box and --tokens")
            }
            None => {}
        }
        base.directed = directed;
        Ok(base)
    }
}

fn parse_reweight(text: &str) -> Result<(String, f32), String> {
    let (word, weight) = text.split_once('=').ok_or_else(|| format!("`{text}`: write WORD=WEIGHT, e.g. green=3"))?;
    let weight: f32 = weight.parse().map_err(|e| format!("`{text}`: the weight is not a number ({e})"))?;
    Ok((word.to_string(), weight))
}

fn parse_box(text: &str) -> Result<BoundingBox, String> {
    let values: Vec<f32> = text
        .split(',')
        .map(|v| v.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("`{text}`: {e}; write x0,x1,y0,y1, e.g. 0.5,0.7,0.7,0.9"))?;
    match values[..] {
        [x0, x1, y0, y1] => Ok(BoundingBox { x0, x1, y0, y1 }),
        _ => Err(format!("`{text}` has {} numbers; write four: x0,x1,y0,y1", values.len())),
    }
}

/// Token indices given as one `--tokens` value.
#[derive(Debug, Clone)]
struct TokenList(Vec<usize>);

fn parse_tokens(text: &str) -> Result<TokenList, String> {
    let index = |v: &str| v.trim().parse::<usize>().map_err(|e| format!("`{v}` in `{text}`: {e}"));
    let mut tokens = Vec::new();
    for part in text.split(',') {
        match part.split_once("..") {
            Some((a, b)) => {
                let (a, b) = (index(a)?, index(b)?);
                if a > b {
                    return Err(format!("`{part}`: a range A..B needs A ≤ B"));
                }
                tokens.extend(a..=b);
            }
            None => tokens.push(index(part)?),
        }
    }
    Ok(TokenList(tokens))
}

fn parse_structure(text: &str) -> Result<StructureMode, String> {
    match text {
        "p2p-dd" => Ok(StructureMode::P2pDd),
        "dd" => Ok(StructureMode::Dd),
        other => Err(format!("unknown structure mode `{other}`; use p2p-dd or dd")),
    }
}

/// An edit of an inversion file: what `lfvoid edit` and `lfvoid attn-maps` share.
#[derive(Args)]
pub struct EditRun {
    /// The diffusers folder the inversion was made with.
    #[arg(long)]
    model: PathBuf,
    /// Weights and activations in f16 (half the memory) or f32 [default: f16 where the adapter
    /// has SHADER_F16, f32 elsewhere].
    #[arg(long, value_enum)]
    dtype: Option<ModelDType>,
    /// The inversion file written by `lfvoid invert`.
    #[arg(long)]
    inversion: PathBuf,
    /// The source prompt.
    #[arg(long)]
    prompt: String,
    /// DDIM steps; must be the inversion's.
    #[arg(long, default_value_t = InversionSettings::default().steps)]
    steps: usize,
    /// Guidance scale.
    #[arg(long, default_value_t = InversionSettings::default().guidance)]
    guidance: f32,
    #[command(flatten)]
    edit: EditFlags,
}

impl EditRun {
    /// The edit: the defaults for the source prompt with the flags given put in.
    fn spec(&self) -> Result<EditSpec> {
        self.edit.apply(EditSpec::new(&self.prompt, &self.prompt, self.steps))
    }
}

/// Arguments of `lfvoid edit`.
#[derive(Args)]
pub struct EditArgs {
    #[command(flatten)]
    run: EditRun,
    /// Write the target's final latents (before decoding) as tensor `latents` [1, 4, h, w].
    #[arg(long)]
    save_latents: Option<PathBuf>,
    /// Write the decoded source branch (the reconstruction) as PNG.
    #[arg(long)]
    save_source: Option<PathBuf>,
    /// The goal PNG.
    #[arg(long)]
    out: PathBuf,
    /// Write the run's device counts to this JSON file: dispatches_per_unet_call (per step, both
    /// branches guided in one call), unet_calls, peak_device_bytes and bytes_allocated.
    #[arg(long)]
    profile: Option<PathBuf>,
}

/// Runs `lfvoid edit`.
pub fn run_edit(args: EditArgs) -> Result<()> {
    let args_profile = args.profile.clone();
    let options = EditOptions {
        spec: args.run.spec()?,
        model: args.run.model,
        dtype: args.run.dtype,
        inversion: args.run.inversion,
        guidance: args.run.guidance,
        save_latents: args.save_latents,
        save_source: args.save_source,
        out: args.out,
    };
    let gpu = Gpu::from_env().context("opening the GPU")?;
    let (loading, progress) = (bytes_counter("loading"), progress_bar("editing", "steps", 0));
    let (edited, notes) = edit(&gpu, &options, &loading, &progress)
        .with_context(|| format!("editing {}", options.inversion.display()))?;
    loading.finish_and_clear();
    progress.finish();
    for note in notes {
        eprintln!("{note}");
    }
    if options.spec.directed.is_none() {
        eprintln!("token mapping: {:?}", edited.mappers);
    }
    eprintln!("peak GPU memory: {:.1} MiB", gpu.memory().peak_bytes as f64 / (1024.0 * 1024.0));
    write_profile(&Profile::of_run(&gpu, edited.dispatches, options.spec.num_steps), args_profile.as_deref())?;
    eprintln!("wrote {}", options.out.display());
    Ok(())
}

/// Arguments of `lfvoid goals`.
#[derive(Args)]
pub struct GoalsArgs {
    /// The task's settings from the paper: wipe-sim, led-sim, push-sim, wipe-real, led-real or
    /// push-real (wipe and push expect a DreamBooth-tuned --model).
    #[arg(long)]
    preset: Preset,
    /// The diffusers folder.
    #[arg(long)]
    model: PathBuf,
    /// Weights and activations in f16 (half the memory) or f32 [default: f16 where the adapter
    /// has SHADER_F16, f32 elsewhere].
    #[arg(long, value_enum)]
    dtype: Option<ModelDType>,
    /// The folder of source PNGs (e.g. from `lfvoid env collect`).
    #[arg(long)]
    images: PathBuf,
    /// The goal set's folder: <stem>.png, 84/<stem>.png, inversions/, manifest.json.
    #[arg(long)]
    out: PathBuf,
    /// DDIM steps; the preset's step counts scale with them.
    #[arg(long, default_value_t = InversionSettings::default().steps)]
    steps: usize,
    /// Null-text inner steps [default: the preset's, 10 for push and 5 otherwise].
    #[arg(long)]
    inner_steps: Option<usize>,
    /// null-text (the paper's), negative-prompt or direct inversion before the preset's edit, or
    /// ip2p: InstructPix2Pix on each source with --instruction and an InstructPix2Pix --model (the
    /// paper's baseline; no inversion, the preset names the goal set).
    #[arg(long, default_value_t = GoalMethod::Invert(InversionSettings::default().method))]
    method: GoalMethod,
    /// What InstructPix2Pix changes in each source (--method ip2p), e.g. "turn the light green".
    #[arg(long)]
    instruction: Option<String>,
    /// Image guidance scale of --method ip2p: how closely to keep the source.
    #[arg(long, default_value_t = lfvoid::diffusion::DEFAULT_IMAGE_GUIDANCE)]
    image_guidance: f32,
    /// Seed of every source's initial latents under --method ip2p.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Guidance scale.
    #[arg(long, default_value_t = InversionSettings::default().guidance)]
    guidance: f32,
    /// Images inverted together in one batch.
    #[arg(long, default_value_t = 4)]
    batch: usize,
    /// k/n: take every n-th source starting at index k (0 ≤ k < n), e.g. one Slurm array task.
    #[arg(long, value_parser = parse_shard, default_value = "0/1")]
    shard: (usize, usize),
    /// The source prompt [default: the preset's].
    #[arg(long)]
    prompt: Option<String>,
    #[command(flatten)]
    edit: EditFlags,
}

/// How `lfvoid goals` makes each goal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GoalMethod {
    /// Inversion by this method, then the preset's edit.
    Invert(InversionMethod),
    /// InstructPix2Pix by an instruction.
    InstructPix2Pix,
}

impl std::str::FromStr for GoalMethod {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        match text {
            "ip2p" => Ok(GoalMethod::InstructPix2Pix),
            other => other
                .parse::<InversionMethod>()
                .map(GoalMethod::Invert)
                .map_err(|e| format!("{e}, or ip2p (InstructPix2Pix)")),
        }
    }
}

impl std::fmt::Display for GoalMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GoalMethod::Invert(method) => f.write_str(method.name()),
            GoalMethod::InstructPix2Pix => f.write_str("ip2p"),
        }
    }
}

fn parse_shard(text: &str) -> Result<(usize, usize), String> {
    let (k, n) = text.split_once('/').ok_or_else(|| format!("`{text}`: write k/n, e.g. 3/8"))?;
    let parse = |v: &str| v.trim().parse::<usize>().map_err(|e| format!("`{text}`: {e}; write k/n, e.g. 3/8"));
    Ok((parse(k)?, parse(n)?))
}

/// Runs `lfvoid goals`.
pub fn run_goals(args: GoalsArgs) -> Result<()> {
    let mut base = args.preset.spec(args.steps);
    if let Some(prompt) = &args.prompt {
        base.source_prompt = prompt.clone();
    }
    let spec = args.edit.apply(base)?;
    let (method, instruct) = match (args.method, args.instruction) {
        (GoalMethod::Invert(method), None) => (method, None),
        (GoalMethod::InstructPix2Pix, Some(instruction)) => (
            InversionSettings::default().method,
            Some(InstructGoals { instruction, image_guidance: args.image_guidance, seed: args.seed }),
        ),
        (GoalMethod::InstructPix2Pix, None) => anyhow::bail!("--method ip2p needs --instruction \"...\""),
        (GoalMethod::Invert(_), Some(_)) => {
            anyhow::bail!("--instruction is for --method ip2p (InstructPix2Pix); drop it or add --method ip2p")
        }
    };
    let options = GoalsOptions {
        preset: args.preset,
        model: args.model,
        images: args.images,
        out: args.out,
        inversion: InversionSettings {
            prompt: spec.source_prompt.clone(),
            steps: args.steps,
            guidance: args.guidance,
            inner_steps: args.inner_steps.unwrap_or(args.preset.inner_steps()),
            method,
        },
        spec,
        batch: args.batch,
        shard: args.shard,
        instruct,
        dtype: args.dtype,
    };
    let gpu = Gpu::from_env().context("opening the GPU")?;
    let (loading, progress) = (bytes_counter("loading"), progress_bar("goals", "images", 0));
    let report = make_goals(&gpu, &options, &loading, &progress)
        .with_context(|| format!("making {} goals in {}", options.preset, options.out.display()))?;
    loading.finish_and_clear();
    progress.finish();
    if let Some(note) = &report.scheduler_note {
        eprintln!("{note}");
    }
    for (source, error) in &report.failed {
        eprintln!("failed: {source}: {error}");
    }
    eprintln!(
        "{} goals made ({:.2} s each), {} already there, {} failed; manifest {}",
        report.made,
        report.seconds_per_goal,
        report.skipped,
        report.failed.len(),
        report.manifest.display()
    );
    eprintln!("peak GPU memory: {:.1} MiB", gpu.memory().peak_bytes as f64 / (1024.0 * 1024.0));
    if report.failed.is_empty() {
        Ok(())
    } else {
        anyhow::bail!("{} of the sources failed; see the manifest", report.failed.len())
    }
}

/// Arguments of `lfvoid attn-maps`.
#[derive(Args)]
pub struct AttnMapsArgs {
    #[command(flatten)]
    run: EditRun,
    /// Side of the maps drawn (16: the 16×16 maps of 512 px images, as in the paper's figures).
    #[arg(long, default_value_t = 16)]
    res: usize,
    /// The PNG to write.
    #[arg(long)]
    out: PathBuf,
}

/// Runs `lfvoid attn-maps`.
pub fn run_attn_maps(args: AttnMapsArgs) -> Result<()> {
    let options = AttnMapsOptions {
        spec: args.run.spec()?,
        model: args.run.model,
        dtype: args.run.dtype,
        inversion: args.run.inversion,
        guidance: args.run.guidance,
        res: args.res,
        out: args.out,
    };
    let gpu = Gpu::from_env().context("opening the GPU")?;
    let (loading, progress) = (bytes_counter("loading"), progress_bar("editing", "steps", 0));
    let warning = attn_maps(&gpu, &options, &loading, &progress)
        .with_context(|| format!("drawing the attention maps of {}", options.inversion.display()))?;
    loading.finish_and_clear();
    progress.finish();
    if let Some(warning) = warning {
        eprintln!("{warning}");
    }
    eprintln!("wrote {}", options.out.display());
    Ok(())
}
