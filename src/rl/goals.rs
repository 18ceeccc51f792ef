//! The discriminator's positives: goal images from a folder of PNGs (any size, resized to the
//! observation size) or a goal set's `manifest.json`, or the env's real-goal renders of random
//! initial states. All come out as planar u8 frames [count, 3, size, size].

use std::path::{Path, PathBuf};

use lfvoid_envs::output::RgbImage;
use lfvoid_envs::render::Renderer;
use lfvoid_envs::{Env, EnvConfig};

use super::error::{RlError, RlResult};
use crate::jobs::goals::manifest::Manifest;

/// Goal frames, planar RGB.
pub struct GoalImages {
    /// [count, 3, size, size].
    pub frames: Vec<u8>,
    /// How many.
    pub count: usize,
}

impl GoalImages {
    /// Splits off every `every`-th image (at least one, when there are two or more) as a held-out
    /// set: (training frames, held-out frames).
    pub fn split(&self, every: usize, frame_len: usize) -> (Vec<u8>, Vec<u8>) {
        let (mut train, mut held) = (Vec::new(), Vec::new());
        for (i, frame) in self.frames.chunks(frame_len).enumerate() {
            if self.count > 1 && i % every.max(2) == every.max(2) - 1 {
                held.extend_from_slice(frame);
            } else {
                train.extend_from_slice(frame);
            }
        }
        if held.is_empty() {
            held = train.clone();
        }
        (train, held)
    }
}

fn goal_error(path: &Path, why: impl Into<String>) -> RlError {
    RlError::Goals { path: path.to_owned(), why: why.into() }
}

/// Reads the goal images at `path` (a folder of PNGs or a goal set's `manifest.json`), each
/// resized to `size` x `size`.
pub fn load_goals(path: &Path, size: usize) -> RlResult<GoalImages> {
    let files = if path.is_dir() {
        let entries = std::fs::read_dir(path).map_err(|e| goal_error(path, format!("cannot list the folder: {e}")))?;
        let mut files: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x.eq_ignore_ascii_case("png")))
            .collect();
        files.sort();
        files
    } else if path.is_file() {
        manifest_files(path)?
    } else {
        return Err(goal_error(
            path,
            "no such folder or file; pass --goals a folder of PNGs or a goal set's manifest.json",
        ));
    };
    if files.is_empty() {
        return Err(goal_error(path, "holds no PNG images; generate goals first or point --goals at their folder"));
    }
    let mut frames = Vec::with_capacity(files.len() * 3 * size * size);
    for file in &files {
        frames.extend(read_png_resized(file, size)?);
    }
    Ok(GoalImages { count: files.len(), frames })
}

/// The goals a goal set's manifest lists (as `lfvoid goals` writes it), relative to its folder:
/// each entry's goal at the agent's size, or its full-size goal when it has none; entries whose
/// edit failed are skipped, and a manifest without one goal is an error that quotes a failure.
fn manifest_files(path: &Path) -> RlResult<Vec<PathBuf>> {
    let text = std::fs::read_to_string(path).map_err(|e| goal_error(path, format!("cannot read: {e}")))?;
    let manifest: Manifest = serde_json::from_str(&text).map_err(|e| {
        goal_error(
            path,
            format!("not a goal set's manifest.json ({e}); pass the file `lfvoid goals` wrote, or a folder of PNGs"),
        )
    })?;
    let folder = path.parent().unwrap_or(Path::new("."));
    let files: Vec<PathBuf> = manifest
        .images
        .values()
        .filter_map(|entry| entry.goal_small.as_ref().or(entry.goal.as_ref()))
        .map(|goal| folder.join(goal))
        .collect();
    if files.is_empty() {
        let failure = manifest.images.values().find_map(|entry| entry.error.clone());
        let why = match failure {
            Some(error) => format!("lists no goal: every edit failed (the first: {error}); rerun `lfvoid goals`"),
            None => "lists no source images; run `lfvoid goals` on a folder of sources first".to_string(),
        };
        return Err(goal_error(path, why));
    }
    Ok(files)
}

/// A PNG as planar RGB u8 [3, size, size], resized bilinearly (alpha dropped, grey expanded).
fn read_png_resized(path: &Path, size: usize) -> RlResult<Vec<u8>> {
    let image = RgbImage::read_png(path).map_err(|e| goal_error(path, e.to_string()))?;
    Ok(image.resize_bilinear(size, size).planar().collect())
}

/// The real goals: `count` random initial states of `config`'s task (seeds from `first_seed`)
/// drawn with the task solved, at `size` x `size`, through its camera.
pub fn real_goals(
    config: EnvConfig,
    count: usize,
    first_seed: u64,
    size: u32,
    device: &wgpu::Device,
    queue: &wgpu::Queue,
) -> RlResult<GoalImages> {
    let mut renderer = Renderer::new(device, queue, size)?;
    let mut frames = Vec::new();
    let seeds: Vec<u64> = (0..count as u64).map(|i| first_seed + i).collect();
    for chunk in seeds.chunks(64) {
        let scenes: Vec<_> = chunk.iter().map(|&s| Env::new(config, s).scene(true)).collect();
        frames.extend(renderer.render(&scenes)?.pixels);
    }
    Ok(GoalImages { frames, count })
}
