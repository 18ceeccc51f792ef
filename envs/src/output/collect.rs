//! The source set for goal generation: images of randomly initialised envs, each with a JSON of
//! its privileged state. Resumable: images already on disk are kept and skipped.

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::Serialize;

use super::atomic::{create_dir, write_json};
use super::consecutive_seeds;
use super::images::write_png;
use super::progress::progress_bar;
use crate::env::{Env, EnvConfig, EnvState};
use crate::error::EnvError;
use crate::render::{CameraView, Renderer, MAX_TILES_PER_PASS};
use crate::task::TaskKind;

/// What to collect.
#[derive(Clone, Debug)]
pub struct CollectRequest {
    /// The task.
    pub task: TaskKind,
    /// Number of images (the paper's goal sets hold 1024).
    pub count: usize,
    /// Image side, pixels (512 for source images).
    pub size: u32,
    /// Folder to write `{task}_{index:05}.png` and `.json` into.
    pub out: PathBuf,
    /// Image `i` shows the env reset with seed `first_seed + i`.
    pub first_seed: u64,
    /// The camera; `None` for the task's own ([`TaskKind::default_camera`]).
    pub camera: Option<CameraView>,
}

/// What a collection did.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct CollectSummary {
    /// Images rendered and written now.
    pub written: usize,
    /// Images found complete on disk and kept.
    pub kept: usize,
}

#[derive(Serialize)]
struct Record<'a> {
    image: &'a str,
    size: u32,
    state: EnvState,
}

fn stem(task: TaskKind, index: usize) -> String {
    format!("{task}_{index:05}")
}

fn is_complete(out: &Path, task: TaskKind, index: usize) -> bool {
    let stem = stem(task, index);
    out.join(format!("{stem}.png")).is_file() && out.join(format!("{stem}.json")).is_file()
}

/// Renders and writes the images that are not on disk yet, in batches of one render pass.
pub fn collect(
    request: &CollectRequest,
    device: &wgpu::Device,
    queue: &wgpu::Queue,
) -> Result<CollectSummary, EnvError> {
    if request.count == 0 {
        return Err(EnvError::ZeroCount { what: "count" });
    }
    let seeds = consecutive_seeds(request.first_seed, request.count)?;
    create_dir(&request.out)?;
    let missing: Vec<usize> = (0..request.count).filter(|&i| !is_complete(&request.out, request.task, i)).collect();
    let kept = request.count - missing.len();
    let progress =
        progress_bar(&format!("collect {}", request.task), "images", request.count as u64).with_position(kept as u64);
    let mut renderer = Renderer::new(device, queue, request.size)?;
    let config = EnvConfig::new(request.task).seen_through(request.camera);
    for chunk in missing.chunks(MAX_TILES_PER_PASS as usize) {
        let envs: Vec<Env> = chunk.par_iter().map(|&i| Env::new(config, seeds[i])).collect();
        let scenes: Vec<_> = envs.iter().map(|e| e.scene(false)).collect();
        let frames = renderer.render(&scenes)?;
        for (k, (&index, env)) in chunk.iter().zip(&envs).enumerate() {
            let stem = stem(request.task, index);
            let image = format!("{stem}.png");
            write_json(
                &request.out.join(format!("{stem}.json")),
                &Record { image: &image, size: request.size, state: env.state() },
            )?;
            write_png(&request.out.join(&image), &frames, k)?;
            progress.inc(1);
        }
    }
    progress.finish();
    Ok(CollectSummary { written: missing.len(), kept })
}
