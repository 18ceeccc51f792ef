//! Where the replay buffer's frames live: one u8 frame per slot, in memory or in a file mapped
//! into memory (so the capacity is bounded by disk, not RAM, and a resumed run finds its frames).

use std::fs::OpenOptions;
use std::path::{Path, PathBuf};

use memmap2::MmapMut;

use super::io_at;
use crate::rl::error::RlError;

/// Fixed-size frame slots.
pub(crate) enum FrameStore {
    /// A heap buffer, for tests and short runs.
    Memory(Vec<u8>),
    /// A file of `slots * frame_len` bytes mapped read-write.
    Mapped {
        /// The mapping.
        map: MmapMut,
        /// The file, for error messages.
        path: PathBuf,
    },
}

impl FrameStore {
    /// `slots` zeroed frames of `frame_len` bytes in memory.
    pub(crate) fn memory(slots: usize, frame_len: usize) -> Self {
        FrameStore::Memory(vec![0; slots * frame_len])
    }

    /// `slots` frames of `frame_len` bytes in the file at `path`, created (sparse) or reopened
    /// with its contents when it has that size already.
    pub(crate) fn mapped(path: &Path, slots: usize, frame_len: usize) -> Result<Self, RlError> {
        let io = io_at(path);
        let bytes = (slots as u64) * (frame_len as u64);
        let file = OpenOptions::new().read(true).write(true).create(true).truncate(false).open(path).map_err(&io)?;
        if file.metadata().map_err(&io)?.len() != bytes {
            file.set_len(bytes).map_err(&io)?;
        }
        // SAFETY: the file belongs to this run's folder and nothing else maps or truncates it
        // while the buffer lives; a concurrent writer would only garble frames, not memory.
        let map = unsafe { MmapMut::map_mut(&file) }.map_err(&io)?;
        Ok(FrameStore::Mapped { map, path: path.to_owned() })
    }

    fn bytes(&self) -> &[u8] {
        match self {
            FrameStore::Memory(v) => v,
            FrameStore::Mapped { map, .. } => map,
        }
    }

    /// Bytes of all slots together.
    pub(crate) fn byte_len(&self) -> usize {
        self.bytes().len()
    }

    /// The frame in `slot`.
    pub(crate) fn frame(&self, slot: usize, frame_len: usize) -> &[u8] {
        &self.bytes()[slot * frame_len..(slot + 1) * frame_len]
    }

    /// Writes `frames` (whole frames) from `slot` on.
    pub(crate) fn write(&mut self, slot: usize, frames: &[u8], frame_len: usize) {
        let bytes = match self {
            FrameStore::Memory(v) => &mut v[..],
            FrameStore::Mapped { map, .. } => &mut map[..],
        };
        bytes[slot * frame_len..slot * frame_len + frames.len()].copy_from_slice(frames);
    }

    /// Makes written frames durable (a no-op in memory).
    pub(crate) fn flush(&self) -> Result<(), RlError> {
        match self {
            FrameStore::Memory(_) => Ok(()),
            FrameStore::Mapped { map, path } => {
                map.flush().map_err(|source| RlError::ReplayIo { path: path.clone(), source })
            }
        }
    }
}
