//! Checkpoints of a run: agent, target critic, ensemble, optimisers, random streams, counters,
//! the replay buffer's bookkeeping (its frames stay in their mapped file, and the frames the run
//! overwrites afterwards are kept in the folder's undo log) and the envs' running episodes (see
//! [`super::open_episodes`]), written into a fresh folder that replaces the last one by renames
//! ([`swap_in_folder`]), so a crash leaves one whole checkpoint. Taking one changes nothing in
//! the run.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::env::PixelEnvs;
use super::error::{RlError, RlResult};
use super::open_episodes::OpenEpisodeState;
use super::replay::ReplayState;
use super::trainer::{Counters, Streams, TrainMetrics, Trainer};
use crate::nn::{load_checkpoint, save_checkpoint, FileDType, Optimizer, ParamStore};
use lfvoid_envs::output::{start_partial_folder, swap_in_folder, write_json};

/// The replay buffer's bookkeeping in a checkpoint folder.
const REPLAY_STATE: &str = "replay.bin";

/// The frames overwritten since the checkpoint, in its folder.
const UNDO_LOG: &str = "replay.undo";

/// The loop's state beside the parameters.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct LoopState {
    counters: Counters,
    streams: Streams,
    metrics: TrainMetrics,
    /// Each env's running episode (absent in checkpoints that ended them, whose resume starts
    /// the envs afresh).
    #[serde(default)]
    open_episodes: Vec<OpenEpisodeState>,
}

fn run_error(path: &Path, why: impl std::fmt::Display) -> RlError {
    RlError::Run { path: path.to_owned(), why: why.to_string() }
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> RlResult<T> {
    let text = std::fs::read_to_string(path).map_err(|e| run_error(path, format!("cannot read: {e}")))?;
    serde_json::from_str(&text).map_err(|e| run_error(path, format!("not a checkpoint file of this version: {e}")))
}

impl<E: PixelEnvs> Trainer<E> {
    /// The (store, optimiser, file name) of every trained network.
    fn parts(&mut self) -> Vec<(&ParamStore, Option<&mut dyn Optimizer>, &'static str)> {
        let agent = &mut self.agent;
        let mut parts: Vec<(&ParamStore, Option<&mut dyn Optimizer>, &'static str)> = vec![
            (&agent.stores.encoder, Some(&mut agent.encoder_optimizer), "encoder.safetensors"),
            (&agent.stores.actor, Some(&mut agent.actor_optimizer), "actor.safetensors"),
            (&agent.stores.critic, Some(&mut agent.critic_optimizer), "critic.safetensors"),
            (&agent.stores.target, None, "critic_target.safetensors"),
        ];
        if let Some(d) = self.discriminator.as_mut() {
            parts.push((&d.ensemble.store, Some(&mut d.ensemble.optimizer), "ensemble.safetensors"));
        }
        parts
    }

    /// Writes the checkpoint folder `dir`; the run goes on as if none was taken.
    pub fn save(&mut self, dir: &Path) -> RlResult<()> {
        let partial = start_partial_folder(dir)?;
        let state = LoopState {
            counters: self.counters,
            streams: self.streams,
            metrics: self.metrics,
            open_episodes: self.open_episodes()?,
        };
        write_json(&partial.join("state.json"), &state)?;
        self.replay.state()?.write(&partial.join(REPLAY_STATE))?;
        for (store, optimizer, name) in self.parts() {
            save_checkpoint(&partial.join(name), store, optimizer.map(|o| &*o), FileDType::F32, &Default::default())?;
        }
        swap_in_folder(dir)?;
        self.replay.protect(&dir.join(UNDO_LOG))?;
        self.last_checkpoint = Some(dir.to_owned());
        Ok(())
    }

    /// Loads the checkpoint folder `dir` written by [`Trainer::save`], playing the envs' running
    /// episodes again to where they were.
    pub fn load(&mut self, dir: &Path) -> RlResult<()> {
        let state: LoopState = read_json(&dir.join("state.json"))?;
        let replay = ReplayState::read(&dir.join(REPLAY_STATE))?;
        for (store, optimizer, name) in self.parts() {
            load_checkpoint(&dir.join(name), store, optimizer)?;
        }
        self.replay.restore(replay, &dir.join(UNDO_LOG))?;
        self.counters = state.counters;
        self.streams = state.streams;
        self.metrics = state.metrics;
        self.last_checkpoint = Some(dir.to_owned());
        if state.open_episodes.is_empty() {
            self.reset_envs()
        } else {
            self.resimulate(&state.open_episodes)
        }
    }
}
