//! The replay buffer's bookkeeping as a checkpoint keeps it: which slots hold which episodes, the
//! ring's head, and each slot's action and reward, in a small binary file (a million slots' actions
//! would be tens of megabytes of JSON text).
//!
//! Layout, little-endian: the magic `LFVREPLAY1`, then u64 counts (episodes, head, actions,
//! rewards), each episode as u64 start, u64 len, u8 end (0 terminated, 1 truncated), then the
//! actions and the rewards as f32.

use std::path::Path;

use super::{io_at, Episode, EpisodeEnd};
use crate::rl::error::RlError;

const MAGIC: &[u8; 10] = b"LFVREPLAY1";

/// What a checkpoint keeps of the buffer beside the frames file.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayState {
    pub(super) episodes: Vec<Episode>,
    pub(super) head: usize,
    pub(super) actions: Vec<f32>,
    pub(super) rewards: Vec<f32>,
}

fn corrupt(path: &Path, why: &'static str) -> RlError {
    RlError::ReplayDamaged { path: path.to_owned(), why }
}

impl ReplayState {
    /// The file's bytes.
    fn encode(&self) -> Vec<u8> {
        let mut out = MAGIC.to_vec();
        for count in [self.episodes.len(), self.head, self.actions.len(), self.rewards.len()] {
            out.extend((count as u64).to_le_bytes());
        }
        for e in &self.episodes {
            out.extend((e.start as u64).to_le_bytes());
            out.extend((e.len as u64).to_le_bytes());
            out.push(matches!(e.end, EpisodeEnd::Truncated) as u8);
        }
        out.extend(self.actions.iter().chain(&self.rewards).flat_map(|v| v.to_le_bytes()));
        out
    }

    /// Writes the state to `path`, whole or not at all.
    pub fn write(&self, path: &Path) -> Result<(), RlError> {
        let bytes = self.encode();
        lfvoid_envs::output::write_file(path, |w| w.write_all(&bytes)).map_err(io_at(path))
    }

    /// Reads a state written by [`ReplayState::write`].
    pub fn read(path: &Path) -> Result<Self, RlError> {
        let bytes = std::fs::read(path).map_err(io_at(path))?;
        let body = bytes.strip_prefix(MAGIC.as_slice()).ok_or_else(|| corrupt(path, "no replay header"))?;
        if body.len() < 32 {
            return Err(corrupt(path, "the file ends early"));
        }
        let mut cursor = Cursor(body);
        let [episodes, head, actions, rewards] = [cursor.word(), cursor.word(), cursor.word(), cursor.word()];
        let size = episodes.saturating_mul(17).saturating_add(actions.saturating_add(rewards).saturating_mul(4));
        if cursor.0.len() != size {
            return Err(corrupt(path, "its length does not match its counts"));
        }
        let episodes = (0..episodes)
            .map(|_| {
                let (start, len) = (cursor.word(), cursor.word());
                let end = if cursor.byte() == 0 { EpisodeEnd::Terminated } else { EpisodeEnd::Truncated };
                Episode { start, len, end }
            })
            .collect();
        Ok(Self { episodes, head, actions: cursor.floats(actions), rewards: cursor.floats(rewards) })
    }
}

/// Reads little-endian values off the front of a slice whose length was checked.
struct Cursor<'a>(&'a [u8]);

impl Cursor<'_> {
    fn bytes(&mut self, n: usize) -> &[u8] {
        let (head, tail) = self.0.split_at(n);
        self.0 = tail;
        head
    }

    fn word(&mut self) -> usize {
        u64::from_le_bytes(self.bytes(8).try_into().expect("8 bytes")) as usize
    }

    fn byte(&mut self) -> u8 {
        self.bytes(1)[0]
    }

    fn floats(&mut self, n: usize) -> Vec<f32> {
        self.bytes(4 * n).chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().expect("4 bytes"))).collect()
    }
}
