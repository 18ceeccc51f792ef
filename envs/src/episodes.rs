//! Running whole episodes of a policy over a batch of envs in lock-step, physics in parallel.

use rayon::prelude::*;
use serde::Serialize;

use crate::env::{Env, EnvConfig};
use crate::error::EnvError;
use crate::policy::{Policy, PolicyKind};

/// How one episode went.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EpisodeMetrics {
    /// The episode's seed.
    pub seed: u64,
    /// Control steps taken.
    pub steps: u32,
    /// Sum of the true rewards.
    pub episode_return: f64,
    /// Whether the task was solved before the horizon.
    pub success: bool,
    /// Markers wiped (Wipe's metric; 0 elsewhere).
    pub markers_wiped: u32,
}

/// Runs one episode per seed with `policy`, all envs stepped together (physics spread over the
/// cores). `observe` sees the envs after the reset and after every step, with which of them are
/// still running; an env that ended stays frozen in its final state.
pub fn run_episodes(
    config: EnvConfig,
    seeds: &[u64],
    policy: PolicyKind,
    mut observe: impl FnMut(&[Env], &[bool]) -> Result<(), EnvError>,
) -> Result<Vec<EpisodeMetrics>, EnvError> {
    let mut envs: Vec<Env> = seeds.par_iter().map(|&seed| Env::new(config, seed)).collect();
    let mut policies: Vec<Policy> = seeds.iter().map(|&seed| Policy::new(policy, seed)).collect();
    let mut metrics: Vec<EpisodeMetrics> = seeds
        .iter()
        .map(|&seed| EpisodeMetrics { seed, steps: 0, episode_return: 0.0, success: false, markers_wiped: 0 })
        .collect();
    let mut running = vec![true; seeds.len()];
    observe(&envs, &running)?;
    while running.iter().any(|r| *r) {
        let actions: Vec<Vec<f32>> = envs.iter().zip(&mut policies).map(|(env, p)| p.act(env)).collect();
        let outcomes: Vec<_> = envs
            .par_iter_mut()
            .zip(&actions)
            .zip(&running)
            .enumerate()
            .map(|(i, ((env, action), &run))| if run { env.step(action, i).map(Some) } else { Ok(None) })
            .collect::<Result<_, _>>()?;
        for ((outcome, m), run) in outcomes.into_iter().zip(&mut metrics).zip(&mut running) {
            let Some(t) = outcome else { continue };
            m.steps = t.info.episode_steps;
            m.episode_return += f64::from(t.reward);
            m.success |= t.info.success;
            m.markers_wiped = t.info.markers_wiped;
            *run = !(t.terminated || t.truncated);
        }
        observe(&envs, &running)?;
    }
    Ok(metrics)
}
