//! The README a demo writes into its folder: what each file is, which model made the goals, and
//! how to run the same stages on a real model.

use std::path::Path;

use super::{preset_of, DemoLayout, DemoOptions, DemoResult, RewardCurveSummary, EMBEDDED_MODEL_NAME};
use lfvoid_envs::output::write_bytes;

/// `path` relative to the demo folder, for the README's links.
fn shown(path: &Path, out: &Path) -> String {
    path.strip_prefix(out).unwrap_or(path).display().to_string()
}

/// The README's text.
pub fn readme_text(options: &DemoOptions, layout: &DemoLayout, model: &Path, curve: &RewardCurveSummary) -> String {
    let out = &options.out;
    let task = options.task;
    let preset = preset_of(task);
    let model_line = match &options.model {
        None => format!(
            "The goals were made by **{EMBEDDED_MODEL_NAME}**, written out to `{}/`. Its weights are random, \
             so its goal images are noise by construction: the demo shows that every stage runs and what \
             each writes, not what the method can do. For real goals, download a Stable Diffusion 1.x \
             diffusers folder (e.g. CompVis/stable-diffusion-v1-4) and run\n\n\
             ```sh\nlfvoid demo --task {task} --model PATH/TO/stable-diffusion-v1-4 --out demo-real\n```\n\n\
             or make a full goal set from 512 px sources with the paper's settings:\n\n\
             ```sh\nlfvoid env collect --task {task} --count 1024 --size 512 --out sources/{task}\n\
             lfvoid goals --preset {preset} --model PATH/TO/stable-diffusion-v1-4 --images sources/{task} --out goals/{task}\n```",
            shown(model, out)
        ),
        Some(path) => format!("The goals were made by the model folder `{}`.", path.display()),
    };
    let rows = [
        (shown(&layout.summary, out), "everything below on one labelled sheet".to_string()),
        (
            format!("{}/", shown(&layout.sources, out)),
            format!(
                "{} start observations of {task} at 512 px with their states as JSON (`lfvoid env collect`)",
                options.sources
            ),
        ),
        (format!("{}/", shown(&layout.real_goals, out)), "the same seeds rendered solved: the real goals".into()),
        (
            format!("{}/", shown(&layout.model_sources, out)),
            format!("the sources at {} px, the size the model edits here", options.model_size),
        ),
        (
            format!("{}/", shown(&layout.goals, out)),
            format!(
                "the goal set (`lfvoid goals --preset {preset}`, {} DDIM steps): goals, `84/` for the agent, \
                 `inversions/`, `manifest.json` with every setting",
                options.steps
            ),
        ),
        (
            shown(&layout.attention_maps, out),
            "the first edit's per-word cross-attention maps over the steps (`lfvoid attn-maps`)".into(),
        ),
        (
            format!("{}/", shown(&layout.reward_curve, out)),
            format!(
                "a reward classifier trained on the real goals against random-policy frames, scoring {} scripted \
                 trajectories (`lfvoid reward-curve`): `curve.png`, `curves.json` (AUC {:.2})",
                curve.trajectories, curve.auc
            ),
        ),
    ];
    let mut text = format!("# lfvoid demo: {task}\n\n{model_line}\n\n| file | what it is |\n| --- | --- |\n");
    for (file, what) in rows {
        text.push_str(&format!("| `{file}` | {what} |\n"));
    }
    text.push_str("\nRerunning the same command reuses what is already on disk.\n");
    text
}

/// Writes the README of the demo folder.
pub fn write_readme(
    options: &DemoOptions,
    layout: &DemoLayout,
    model: &Path,
    curve: &RewardCurveSummary,
) -> DemoResult<()> {
    let text = readme_text(options, layout, model, curve);
    Ok(write_bytes(&layout.readme, text.as_bytes())?)
}
