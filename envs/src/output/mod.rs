//! The file-writing jobs behind the `lfvoid env` commands (one rendered image, a resumable set of
//! source images with their states, and policy rollouts as GIFs with metrics), and the one home
//! of file output for both crates: atomic files, folders swapped into place, RGB images and their
//! PNG files, resizing.

mod atomic;
mod collect;
mod folder;
mod images;
mod progress;
mod resample;
mod rgb;
mod rollout;

pub use atomic::{write_atomically, write_bytes, write_file, write_json};

use atomic::create_parent;
pub use collect::{collect, CollectRequest, CollectSummary};
pub use folder::{partial_folder, start_partial_folder, swap_in_folder};
pub use images::{write_gif, write_png};
pub use progress::{bytes_counter, progress_bar, rate_bar, spinner};
pub use rgb::RgbImage;
pub use rollout::{rollout, RolloutRequest, RolloutSummary};

use std::path::PathBuf;

use crate::env::{Env, EnvConfig};
use crate::error::EnvError;
use crate::render::{CameraView, Renderer};
use crate::task::TaskKind;

/// One image of one task's initial state.
#[derive(Clone, Debug)]
pub struct RenderRequest {
    /// The task.
    pub task: TaskKind,
    /// Episode seed.
    pub seed: u64,
    /// Image side, pixels.
    pub size: u32,
    /// Render the scene with the task solved (the "real goal") instead.
    pub goal: bool,
    /// The camera; `None` for the task's own ([`TaskKind::default_camera`]).
    pub camera: Option<CameraView>,
    /// PNG to write.
    pub out: PathBuf,
}

/// Renders the state `request.seed` resets to and writes it as a PNG, creating its folder.
pub fn render_image(request: &RenderRequest, device: &wgpu::Device, queue: &wgpu::Queue) -> Result<(), EnvError> {
    let config = EnvConfig::new(request.task).seen_through(request.camera);
    let env = Env::new(config, request.seed);
    let mut renderer = Renderer::new(device, queue, request.size)?;
    create_parent(&request.out)?;
    let frames = renderer.render(&[env.scene(request.goal)])?;
    write_png(&request.out, &frames, 0)
}

/// The seeds `first_seed`, `first_seed + 1`, … of `count` episodes or images; an error when they
/// would run past the largest seed instead of wrapping round to 0.
fn consecutive_seeds(first_seed: u64, count: usize) -> Result<Vec<u64>, EnvError> {
    let count = count as u64;
    let overflow = EnvError::SeedOverflow { first_seed, count, max: u64::MAX };
    first_seed.checked_add(count.saturating_sub(1)).ok_or(overflow)?;
    Ok((0..count).map(|i| first_seed + i).collect())
}
