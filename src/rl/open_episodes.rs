//! The envs' running episodes across a checkpoint, kept by deterministic re-simulation: the
//! checkpoint holds each env's episode seed, the agent actions taken and the rewards stored so
//! far, and a hash of the frames seen; a resume resets every env from its seed, replays the
//! actions (each env's physics is its own rapier world, deterministic for one build), and checks
//! that the frames hash the same. So taking a checkpoint neither ends nor changes an episode.

use serde::{Deserialize, Serialize};

use super::env::{FrameStacks, PixelEnvs};
use super::error::{RlError, RlResult};
use super::trainer::Trainer;

/// One env's running episode in a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OpenEpisodeState {
    /// The seed its env was reset with.
    pub seed: u64,
    /// Agent actions taken, [steps * A].
    pub actions: Vec<f32>,
    /// Rewards stored with them (learned labels of their time, which a later ensemble would not
    /// give), [steps].
    pub rewards: Vec<f32>,
    /// FNV-1a hash of its frames, the first one included.
    pub frames_hash: u64,
}

/// FNV-1a, 64 bits: a stable hash of frame bytes (std's hasher may change between releases).
fn frames_hash(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

fn resimulation_error(env: usize, step: usize, why: impl Into<String>) -> RlError {
    RlError::Resimulation { env, step, why: why.into() }
}

impl<E: PixelEnvs> Trainer<E> {
    /// Every env's running episode, as a checkpoint keeps it.
    pub fn open_episodes(&self) -> RlResult<Vec<OpenEpisodeState>> {
        let seeds = self.envs.episode_seeds();
        (0..self.envs.num_envs())
            .map(|i| {
                let episode = self.replay.open_episode(i).ok_or(resimulation_error(i, 0, "has no running episode"))?;
                Ok(OpenEpisodeState {
                    seed: seeds[i],
                    actions: episode.actions.to_vec(),
                    rewards: episode.rewards.to_vec(),
                    frames_hash: frames_hash(episode.frames),
                })
            })
            .collect()
    }

    /// Plays `episodes` again from their seeds into the envs, the frame stacks and the buffer's
    /// open episodes, failing if an env ends an episode or sees other frames than it saw.
    pub fn resimulate(&mut self, episodes: &[OpenEpisodeState]) -> RlResult<()> {
        let (n, a) = (self.envs.num_envs(), self.envs.action_dim());
        if episodes.len() != n {
            return Err(resimulation_error(0, 0, format!("is one of {} saved for {n} envs", episodes.len())));
        }
        if let Some(i) = episodes.iter().position(|e| e.actions.len() != e.rewards.len() * a) {
            return Err(resimulation_error(i, 0, format!("does not hold {a} action components per reward")));
        }
        let seeds: Vec<u64> = episodes.iter().map(|e| e.seed).collect();
        let first = self.envs.reset(&seeds)?;
        let frame_len = self.frame_len();
        self.stacks = FrameStacks::new(&first, n, frame_len, self.settings.frame_stack);
        for (i, frame) in first.chunks(frame_len).enumerate() {
            self.replay.begin(i, frame)?;
        }
        let steps = episodes.iter().map(|e| e.rewards.len()).max().unwrap_or(0);
        for step in 0..steps {
            let active: Vec<bool> = episodes.iter().map(|e| step < e.rewards.len()).collect();
            let actions: Vec<f32> = episodes
                .iter()
                .zip(&active)
                .flat_map(|(e, &on)| if on { e.actions[step * a..(step + 1) * a].to_vec() } else { vec![0.0; a] })
                .collect();
            let result = self.envs.step_masked(&actions, &active)?;
            for i in (0..n).filter(|&i| active[i]) {
                if result.terminated[i] || result.truncated[i] {
                    return Err(resimulation_error(i, step, "ended its episode where the saved one went on"));
                }
                let frame = &result.obs[i * frame_len..(i + 1) * frame_len];
                self.stacks.push(i, frame, false);
                self.replay.push(i, &actions[i * a..(i + 1) * a], episodes[i].rewards[step], frame, None)?;
            }
        }
        for (i, episode) in episodes.iter().enumerate() {
            let frames = self.replay.open_episode(i).map(|e| frames_hash(e.frames));
            if frames != Some(episode.frames_hash) {
                return Err(resimulation_error(i, episode.rewards.len(), "saw other frames than the saved episode"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::frames_hash;

    #[test]
    fn the_frames_hash_is_fnv_1a() {
        // The published FNV-1a 64 test vectors.
        assert_eq!(frames_hash(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(frames_hash(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(frames_hash(b"foobar"), 0x8594_4171_f739_67e8);
    }
}
