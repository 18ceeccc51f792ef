//! The frames a reward curve is drawn on and trained against: successful scripted episodes,
//! random-policy episodes (the `random:N` negatives), or episodes saved by
//! `lfvoid env rollout --save-frames`.

use std::path::{Path, PathBuf};

use lfvoid_envs::policy::PolicyKind;
use lfvoid_envs::render::Renderer;
use lfvoid_envs::{run_episodes, EnvConfig, EpisodeMetrics, TaskKind};

use crate::rl::error::{RlError, RlResult};
use crate::rl::goals::load_goals;

/// One episode's frames, planar RGB [steps + 1, 3, size, size] (the reset frame first).
pub struct Trajectory {
    /// The seed it was reset with (None for episodes read from files).
    pub seed: Option<u64>,
    /// Its frames.
    pub frames: Vec<u8>,
}

/// Episodes run side by side (bounds the frames held in memory).
const EPISODES_AT_ONCE: usize = 8;

/// Plays `policy` from each seed, recording every frame at `renderer`'s size while the episode
/// runs, and returns each episode's metrics and frames.
fn record(
    task: TaskKind,
    policy: PolicyKind,
    seeds: &[u64],
    renderer: &mut Renderer,
) -> RlResult<Vec<(EpisodeMetrics, Vec<u8>)>> {
    let mut out = Vec::with_capacity(seeds.len());
    for chunk in seeds.chunks(EPISODES_AT_ONCE) {
        let mut frames: Vec<Vec<u8>> = vec![Vec::new(); chunk.len()];
        let mut was_running = vec![true; chunk.len()];
        let metrics = run_episodes(EnvConfig::new(task), chunk, policy, |envs, running| {
            let rendered = renderer.render(&envs.iter().map(|e| e.scene(false)).collect::<Vec<_>>())?;
            for (i, recording) in frames.iter_mut().enumerate().filter(|(i, _)| was_running[*i]) {
                recording.extend_from_slice(rendered.frame(i));
            }
            was_running.copy_from_slice(running);
            Ok(())
        })?;
        out.extend(metrics.into_iter().zip(frames));
    }
    Ok(out)
}

/// `count` successful scripted episodes of `task`, trying seeds from `first_seed` on (at most
/// four per episode wanted).
pub fn scripted_successes(
    task: TaskKind,
    count: usize,
    first_seed: u64,
    renderer: &mut Renderer,
) -> RlResult<Vec<Trajectory>> {
    let mut kept = Vec::new();
    let mut next = first_seed;
    while kept.len() < count && next < first_seed + 4 * count as u64 {
        let seeds: Vec<u64> = (next..next + (count - kept.len()) as u64).collect();
        next += seeds.len() as u64;
        for (metrics, frames) in record(task, PolicyKind::Scripted, &seeds, renderer)? {
            if metrics.success {
                kept.push(Trajectory { seed: Some(metrics.seed), frames });
            }
        }
    }
    if kept.len() < count {
        return Err(RlError::Run {
            path: PathBuf::from("--trajectories"),
            why: format!(
                "the scripted {task} policy solved {} of the {} episodes from seed {first_seed}; \
                 ask for fewer --trajectories or record them with `lfvoid env rollout --save-frames`",
                kept.len(),
                next - first_seed
            ),
        });
    }
    kept.truncate(count);
    Ok(kept)
}

/// Random-policy frames per episode, on average, in the `random:N` negatives.
const RANDOM_FRAMES_PER_EPISODE: usize = 16;

/// `count` frames of random-policy episodes of `task` (one per 16 frames asked for, seeds from
/// `first_seed` on), spread evenly over all their frames.
pub fn random_frames(task: TaskKind, count: usize, first_seed: u64, renderer: &mut Renderer) -> RlResult<Vec<u8>> {
    let frame_len = 3 * (renderer.size() as usize).pow(2);
    let episodes = count.div_ceil(RANDOM_FRAMES_PER_EPISODE) as u64;
    let seeds: Vec<u64> = (first_seed..first_seed + episodes).collect();
    let all: Vec<u8> = record(task, PolicyKind::Random, &seeds, renderer)?.into_iter().flat_map(|(_, f)| f).collect();
    let total = all.len() / frame_len;
    Ok((0..count).flat_map(|k| all[k * total / count * frame_len..][..frame_len].to_vec()).collect())
}

/// The episodes `lfvoid env rollout --save-frames` wrote into `dir` (one folder of PNG frames
/// per episode, in name order), each frame resized to `size`.
pub fn saved_episodes(dir: &Path, size: usize) -> RlResult<Vec<Trajectory>> {
    let error = |why: String| RlError::Run { path: dir.to_owned(), why };
    let entries = std::fs::read_dir(dir).map_err(|e| error(format!("cannot list the episodes folder: {e}")))?;
    let mut folders: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_dir()).collect();
    folders.sort();
    if folders.is_empty() {
        return Err(error("holds no episode folders; write them with `lfvoid env rollout --save-frames`".into()));
    }
    folders.iter().map(|f| Ok(Trajectory { seed: None, frames: load_goals(f, size)?.frames })).collect()
}
