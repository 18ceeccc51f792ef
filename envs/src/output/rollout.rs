//! Policy rollouts for inspection: a GIF per episode and one metrics JSON.

use std::path::PathBuf;

use serde::Serialize;

use super::atomic::{create_dir, write_json};
use super::consecutive_seeds;
use super::images::{write_gif, write_png};
use super::progress::progress_bar;
use crate::action::ActionMode;
use crate::env::EnvConfig;
use crate::episodes::{run_episodes, EpisodeMetrics};
use crate::error::EnvError;
use crate::policy::PolicyKind;
use crate::render::{CameraView, Frames, Renderer};
use crate::task::TaskKind;

/// Episodes run side by side (bounds the frames held in memory before their GIFs are written).
const EPISODES_AT_ONCE: usize = 8;

/// What to roll out.
#[derive(Clone, Debug)]
pub struct RolloutRequest {
    /// The task.
    pub task: TaskKind,
    /// The policy.
    pub policy: PolicyKind,
    /// Number of episodes.
    pub episodes: usize,
    /// Folder for `episode_{k:03}.gif` and `metrics.json`.
    pub out: PathBuf,
    /// GIF side, pixels.
    pub size: u32,
    /// Episode `k` is reset with seed `first_seed + k`.
    pub first_seed: u64,
    /// The camera the GIFs are seen through; `None` for the task's own ([`TaskKind::default_camera`]).
    pub camera: Option<CameraView>,
    /// The action form the policy acts in.
    pub action: ActionMode,
    /// Where to write each episode's frames as PNGs too, `episode_{k:03}/frame_{t:04}.png` under
    /// it, the reset frame first (what `lfvoid reward-curve --episodes` reads); `None` writes
    /// only the GIFs.
    pub frames: Option<PathBuf>,
}

/// The metrics JSON: every episode and the means over them.
#[derive(Clone, Debug, Serialize)]
pub struct RolloutSummary {
    /// The task.
    pub task: TaskKind,
    /// The policy's name.
    pub policy: String,
    /// The camera the GIFs were seen through.
    pub camera: CameraView,
    /// The action form the policy acted in.
    pub action: ActionMode,
    /// Fraction of episodes that solved the task.
    pub success_rate: f64,
    /// Mean sum of true rewards.
    pub mean_return: f64,
    /// Mean markers wiped (Wipe's metric).
    pub mean_markers_wiped: f64,
    /// Every episode.
    pub episodes: Vec<EpisodeMetrics>,
}

/// Runs the episodes, writes their GIFs (and, with `request.frames`, their frames) and the
/// metrics JSON, and returns the metrics.
pub fn rollout(
    request: &RolloutRequest,
    device: &wgpu::Device,
    queue: &wgpu::Queue,
) -> Result<RolloutSummary, EnvError> {
    if request.episodes == 0 {
        return Err(EnvError::ZeroCount { what: "episodes" });
    }
    let all_seeds = consecutive_seeds(request.first_seed, request.episodes)?;
    create_dir(&request.out)?;
    let mut renderer = Renderer::new(device, queue, request.size)?;
    let config = EnvConfig::new(request.task).seen_through(request.camera).driven_by(request.action);
    let label = format!("rollout {} {}", request.task, request.policy);
    let progress = progress_bar(&label, "episodes", request.episodes as u64);
    let mut episodes = Vec::new();
    let all: Vec<usize> = (0..request.episodes).collect();
    for chunk in all.chunks(EPISODES_AT_ONCE) {
        let seeds: Vec<u64> = chunk.iter().map(|&k| all_seeds[k]).collect();
        let mut recordings: Vec<Vec<Vec<u8>>> = vec![Vec::new(); chunk.len()];
        let mut was_running = vec![true; chunk.len()];
        let metrics = run_episodes(config, &seeds, request.policy, |envs, running| {
            let frames = renderer.render(&envs.iter().map(|e| e.scene(false)).collect::<Vec<_>>())?;
            for (i, recording) in recordings.iter_mut().enumerate() {
                if was_running[i] {
                    recording.push(frames.frame(i).to_vec());
                }
            }
            was_running.copy_from_slice(running);
            Ok(())
        })?;
        for (&k, recording) in chunk.iter().zip(&recordings) {
            let path = request.out.join(format!("episode_{k:03}.gif"));
            write_gif(&path, recording.iter().map(Vec::as_slice), request.size as usize)?;
            if let Some(frames_dir) = &request.frames {
                let folder = frames_dir.join(format!("episode_{k:03}"));
                create_dir(&folder)?;
                let side = request.size as usize;
                for (t, frame) in recording.iter().enumerate() {
                    let frames = Frames { pixels: frame.clone(), shape: [1, 3, side, side] };
                    write_png(&folder.join(format!("frame_{t:04}.png")), &frames, 0)?;
                }
            }
            progress.inc(1);
        }
        episodes.extend(metrics);
    }
    progress.finish();
    let n = episodes.len() as f64;
    let summary = RolloutSummary {
        task: request.task,
        policy: request.policy.to_string(),
        camera: config.camera,
        action: config.action,
        success_rate: episodes.iter().filter(|e| e.success).count() as f64 / n,
        mean_return: episodes.iter().map(|e| e.episode_return).sum::<f64>() / n,
        mean_markers_wiped: episodes.iter().map(|e| f64::from(e.markers_wiped)).sum::<f64>() / n,
        episodes,
    };
    write_json(&request.out.join("metrics.json"), &summary)?;
    Ok(summary)
}
