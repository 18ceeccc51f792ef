//! `lfvoid env`: render, collect and roll out the tabletop tasks. Parses arguments and hands them
//! to lfvoid-envs; all the work (and its progress bars) lives there.

use std::path::PathBuf;

use lfvoid_envs::output::{self, CollectRequest, RenderRequest, RolloutRequest};
use lfvoid_envs::policy::PolicyKind;
use lfvoid_envs::{ActionMode, CameraView, TaskKind};

use super::stdout::outln;

/// The `env` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum EnvCommand {
    /// Render one task's initial state (or its solved state with --goal) as a PNG.
    Render {
        /// push, wipe or led.
        #[arg(long)]
        task: TaskKind,
        /// Episode seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Image side in pixels.
        #[arg(long, default_value_t = 512)]
        size: u32,
        /// Show the task solved: markers gone, light green, cube on the dot.
        #[arg(long)]
        goal: bool,
        /// Camera: agentview, sideview or front (default: the paper's view of the task,
        /// agentview for push and led, sideview for wipe).
        #[arg(long)]
        camera: Option<CameraView>,
        /// PNG to write.
        #[arg(long)]
        out: PathBuf,
    },
    /// Render randomly initialised envs with a JSON of each state (the source set for goal
    /// generation); resumes where an earlier run stopped.
    Collect {
        /// push, wipe or led.
        #[arg(long)]
        task: TaskKind,
        /// Number of images.
        #[arg(long, default_value_t = 1024)]
        count: usize,
        /// Image side in pixels.
        #[arg(long, default_value_t = 512)]
        size: u32,
        /// Image i is seed first_seed + i.
        #[arg(long, default_value_t = 0)]
        first_seed: u64,
        /// Camera: agentview, sideview or front (default: the paper's view of the task,
        /// agentview for push and led, sideview for wipe).
        #[arg(long)]
        camera: Option<CameraView>,
        /// Folder to write into.
        #[arg(long)]
        out: PathBuf,
    },
    /// Roll out a policy: a GIF per episode and a metrics JSON.
    Rollout {
        /// push, wipe or led.
        #[arg(long)]
        task: TaskKind,
        /// scripted or random.
        #[arg(long, default_value = "scripted")]
        policy: PolicyKind,
        /// Number of episodes.
        #[arg(long, default_value_t = 4)]
        episodes: usize,
        /// GIF side in pixels.
        #[arg(long, default_value_t = 128)]
        size: u32,
        /// Episode k is seed first_seed + k.
        #[arg(long, default_value_t = 0)]
        first_seed: u64,
        /// Camera: agentview, sideview or front (default: the paper's view of the task,
        /// agentview for push and led, sideview for wipe).
        #[arg(long)]
        camera: Option<CameraView>,
        /// Action form: pose (robosuite's OSC_POSE, 6 components) or position (3).
        #[arg(long, default_value_t = ActionMode::default())]
        action: ActionMode,
        /// Folder to write into.
        #[arg(long)]
        out: PathBuf,
        /// Also write each episode's frames as PNGs (episode_K/frame_T.png), for
        /// `lfvoid reward-curve --episodes`; --size 84 gives the agent's frames.
        #[arg(long)]
        save_frames: bool,
    },
}

/// Runs an `env` subcommand on the given device.
pub fn run(command: EnvCommand, device: &wgpu::Device, queue: &wgpu::Queue) -> anyhow::Result<()> {
    match command {
        EnvCommand::Render { task, seed, size, goal, camera, out } => {
            output::render_image(&RenderRequest { task, seed, size, goal, camera, out: out.clone() }, device, queue)?;
            outln!("wrote {}", out.display())?;
        }
        EnvCommand::Collect { task, count, size, first_seed, camera, out } => {
            let request = CollectRequest { task, count, size, out: out.clone(), first_seed, camera };
            let summary = output::collect(&request, device, queue)?;
            outln!("{}: {} written, {} kept", out.display(), summary.written, summary.kept)?;
        }
        EnvCommand::Rollout { task, policy, episodes, size, first_seed, camera, action, out, save_frames } => {
            let frames = save_frames.then(|| out.clone());
            let request =
                RolloutRequest { task, policy, episodes, out: out.clone(), size, first_seed, camera, action, frames };
            let summary = output::rollout(&request, device, queue)?;
            outln!(
                "{}: success rate {:.2}, mean return {:.1}, mean markers wiped {:.1}",
                out.display(),
                summary.success_rate,
                summary.mean_return,
                summary.mean_markers_wiped
            )?;
        }
    }
    Ok(())
}
