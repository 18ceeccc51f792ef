//! Writing files whole or not at all: into a temporary file in the same folder, then renamed.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::EnvError;

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> EnvError + '_ {
    move |source| EnvError::Io { path: path.to_owned(), source }
}

/// The temporary name `path` is written under before the rename.
fn temporary(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    path.with_file_name(name)
}

/// Writes what `fill` produces to `path`, so that `path` either holds all of it or is untouched
/// and no temporary file is left behind: the bytes go to a temporary file beside `path`, are
/// synced to disk, and the file is renamed over `path`; on any failure the temporary is removed.
/// A `path` naming a folder is an [`std::io::ErrorKind::IsADirectory`] error before anything is
/// written. This is the one implementation; each crate wraps its error with the path in its own
/// error type ([`write_atomically`] for this crate).
pub fn write_file(path: &Path, fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> std::io::Result<()> {
    if path.is_dir() {
        return Err(std::io::Error::new(std::io::ErrorKind::IsADirectory, "the path names a folder"));
    }
    let tmp = temporary(path);
    let file = fs::File::create(&tmp)?;
    let mut writer = std::io::BufWriter::new(file);
    let written = fill(&mut writer).and_then(|()| {
        let file = writer.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()
    });
    match written.and_then(|()| fs::rename(&tmp, path)) {
        Ok(()) => Ok(()),
        Err(e) => {
            let _ = fs::remove_file(&tmp);
            Err(e)
        }
    }
}

/// [`write_file`] with this crate's errors: `fill`'s own error comes back as it was, the writer's
/// I/O failures as [`EnvError::Io`] with the path, a folder as [`EnvError::OutputIsFolder`].
pub fn write_atomically(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> Result<(), EnvError>,
) -> Result<(), EnvError> {
    write_file(path, |w| fill(w).map_err(std::io::Error::other)).map_err(|e| match e.downcast::<EnvError>() {
        Ok(fill_error) => fill_error,
        Err(e) if e.kind() == std::io::ErrorKind::IsADirectory && path.is_dir() => {
            EnvError::OutputIsFolder(path.to_owned())
        }
        Err(source) => EnvError::Io { path: path.to_owned(), source },
    })
}

/// Writes `bytes` to `path` whole or not at all ([`write_atomically`]).
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), EnvError> {
    write_atomically(path, |w| w.write_all(bytes).map_err(|source| EnvError::Io { path: path.to_owned(), source }))
}

/// Creates the folder `path` will be written into, and its parents, if missing.
pub fn create_parent(path: &Path) -> Result<(), EnvError> {
    match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => create_dir(parent),
        _ => Ok(()),
    }
}

/// Creates `dir` and its parents if missing.
pub fn create_dir(dir: &Path) -> Result<(), EnvError> {
    fs::create_dir_all(dir).map_err(io_error(dir))
}

/// Writes `value` as pretty JSON to `path`, atomically.
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<(), EnvError> {
    write_atomically(path, |w| {
        serde_json::to_writer_pretty(&mut *w, value)
            .map_err(|e| EnvError::Encode { path: path.to_owned(), source: e.into() })?;
        w.write_all(b"\n").map_err(io_error(path))
    })
}
