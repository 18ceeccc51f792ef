//! The frames a checkpoint still needs, kept before the live run overwrites them.
//!
//! A checkpoint saves the buffer's bookkeeping but leaves the frames in their mapped file, which
//! the run goes on writing. Once the ring has wrapped, new episodes land on slots the checkpoint's
//! oldest episodes occupy; a run resumed from that checkpoint would read frames from its future.
//! So, until the next checkpoint, each such slot's frame is appended to an undo log (and made
//! durable) before it is overwritten, and a resume writes the logged frames back first.
//!
//! The log lives in the checkpoint's folder, so it is replaced with the checkpoint by the same
//! rename. Layout: the magic `LFVUNDO1` and the frame length as u64, then records of a u64 slot
//! and the frame's bytes, little-endian.

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use super::io_at;
use super::storage::FrameStore;
use crate::rl::error::RlError;

const MAGIC: &[u8; 8] = b"LFVUNDO1";

/// An open undo log and the slots it still has to save.
pub(crate) struct UndoLog {
    file: File,
    path: PathBuf,
    /// Per slot: the checkpoint references it and its frame is not logged yet.
    pending: Vec<bool>,
}

impl UndoLog {
    /// A fresh, empty log at `path` guarding `slots` (of `capacity`).
    pub(crate) fn create(
        path: &Path,
        capacity: usize,
        slots: impl Iterator<Item = usize>,
        frame_len: usize,
    ) -> Result<Self, RlError> {
        let mut file = File::create(path).map_err(io_at(path))?;
        file.write_all(MAGIC).map_err(io_at(path))?;
        file.write_all(&(frame_len as u64).to_le_bytes()).map_err(io_at(path))?;
        file.sync_data().map_err(io_at(path))?;
        let mut pending = vec![false; capacity];
        slots.for_each(|s| pending[s] = true);
        Ok(Self { file, path: path.to_owned(), pending })
    }

    /// Logs the frames of the guarded slots among `start..start + len` (as they are now, before
    /// `frames` overwrites them), durably.
    pub(crate) fn save(
        &mut self,
        start: usize,
        len: usize,
        frames: &FrameStore,
        frame_len: usize,
    ) -> Result<(), RlError> {
        let mut wrote = false;
        for slot in start..start + len {
            if std::mem::take(&mut self.pending[slot]) {
                self.file.write_all(&(slot as u64).to_le_bytes()).map_err(io_at(&self.path))?;
                self.file.write_all(frames.frame(slot, frame_len)).map_err(io_at(&self.path))?;
                wrote = true;
            }
        }
        if wrote {
            self.file.sync_data().map_err(io_at(&self.path))?;
        }
        Ok(())
    }
}

/// Writes the frames logged at `path` back into `frames`; a missing log is an empty one.
pub(crate) fn apply(path: &Path, frames: &mut FrameStore, frame_len: usize) -> Result<(), RlError> {
    let mut bytes = Vec::new();
    match OpenOptions::new().read(true).open(path) {
        Ok(mut file) => file.read_to_end(&mut bytes).map_err(io_at(path))?,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(io_at(path)(e)),
    };
    let damaged = |why: &'static str| RlError::ReplayDamaged { path: path.to_owned(), why };
    let body = bytes.strip_prefix(MAGIC.as_slice()).ok_or_else(|| damaged("no undo-log header"))?;
    let (logged_len, records) = body.split_at_checked(8).ok_or_else(|| damaged("no frame length"))?;
    if u64::from_le_bytes(logged_len.try_into().expect("8 bytes")) != frame_len as u64 {
        return Err(damaged("it was written for frames of another size"));
    }
    let record = 8 + frame_len;
    // A crash while appending leaves a partial last record, whose slot was not yet overwritten.
    for chunk in records.chunks_exact(record) {
        let slot = u64::from_le_bytes(chunk[..8].try_into().expect("8 bytes")) as usize;
        if (slot + 1) * frame_len > frames.byte_len() {
            return Err(damaged("it names a slot past the buffer's end"));
        }
        frames.write(slot, &chunk[8..], frame_len);
    }
    frames.flush()
}
