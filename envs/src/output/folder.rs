//! Writing folders whole or not at all: a folder is built as TARGET.partial beside its
//! destination, then swapped in by renames, so a crash leaves either the last whole folder or
//! none at TARGET (checkpoints of RL runs, DreamBooth's diffusers output).

use std::fs;
use std::path::{Path, PathBuf};

use crate::error::EnvError;

/// `target` with `.suffix` added to its name, in the same folder.
fn sibling(target: &Path, suffix: &str) -> PathBuf {
    let mut name = target.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".{suffix}"));
    target.with_file_name(name)
}

fn folder_error<'a>(doing: &'static str, path: &'a Path) -> impl FnOnce(std::io::Error) -> EnvError + 'a {
    move |source| EnvError::Folder { doing, path: path.to_owned(), source }
}

fn remove_if_present(path: &Path) -> Result<(), EnvError> {
    if path.exists() {
        fs::remove_dir_all(path).map_err(folder_error("remove", path))?;
    }
    Ok(())
}

/// Where the folder that will replace `target` is built: TARGET.partial beside it.
pub fn partial_folder(target: &Path) -> PathBuf {
    sibling(target, "partial")
}

/// Creates an empty [`partial_folder`] of `target`, removing what an interrupted write left
/// there, and returns it.
pub fn start_partial_folder(target: &Path) -> Result<PathBuf, EnvError> {
    let partial = partial_folder(target);
    remove_if_present(&partial)?;
    fs::create_dir_all(&partial).map_err(folder_error("create", &partial))?;
    Ok(partial)
}

/// Moves the finished [`partial_folder`] of `target` to `target`. A folder already at `target`
/// is first renamed to TARGET.old (replacing a TARGET.old that an interrupted swap left) and
/// removed once the new one is in place, so at no moment is a half-written folder at `target`.
/// With no folder at `target`, TARGET.old is not touched: it is not this swap's.
pub fn swap_in_folder(target: &Path) -> Result<(), EnvError> {
    let partial = partial_folder(target);
    if !target.exists() {
        return fs::rename(&partial, target).map_err(folder_error("move into place", &partial));
    }
    let old = sibling(target, "old");
    remove_if_present(&old)?;
    fs::rename(target, &old).map_err(folder_error("move aside", target))?;
    fs::rename(&partial, target).map_err(folder_error("move into place", &partial))?;
    remove_if_present(&old)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_swap_replaces_the_folder_and_leaves_nothing_beside_it() {
        let root = std::env::temp_dir().join(format!("lfvoid-folder-{}", std::process::id()));
        let target = root.join("checkpoint");
        for generation in ["first", "second"] {
            let partial = start_partial_folder(&target).unwrap();
            assert_eq!(partial, root.join("checkpoint.partial"));
            fs::write(partial.join(generation), b"").unwrap();
            swap_in_folder(&target).unwrap();
            let names: Vec<_> = fs::read_dir(&target).unwrap().map(|e| e.unwrap().file_name()).collect();
            assert_eq!(names, [generation]);
        }
        let left: Vec<_> = fs::read_dir(&root).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(left, ["checkpoint"]);
        fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn a_fresh_start_clears_an_interrupted_partial_folder_but_no_folder_of_another() {
        let root = std::env::temp_dir().join(format!("lfvoid-folder-stale-{}", std::process::id()));
        let target = root.join("out");
        fs::create_dir_all(root.join("out.partial")).unwrap();
        fs::write(root.join("out.partial").join("stale"), b"").unwrap();
        fs::create_dir_all(root.join("out.old")).unwrap();
        let partial = start_partial_folder(&target).unwrap();
        assert_eq!(fs::read_dir(&partial).unwrap().count(), 0);
        swap_in_folder(&target).unwrap();
        assert!(target.is_dir() && !partial.exists());
        assert!(root.join("out.old").is_dir(), "with no folder at the target, TARGET.old is left alone");
        fs::remove_dir_all(&root).unwrap();
    }
}
