//! `OUT/manifest.json` of a goal set: the preset and every parameter it was made with, the model,
//! and one entry per source image (its goal, inversion, time and any error). A shard writes its
//! own `manifest.shard-K-of-N.json`; an unsharded rerun gathers them all into `manifest.json`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::diffusion::{DiffusionError, Result};

/// The manifest of all shards together.
pub const MANIFEST: &str = "manifest.json";

/// One source image's record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GoalEntry {
    /// The source PNG's file name.
    pub source: String,
    /// The goal PNG at the source's size, relative to the output folder (None on error).
    pub goal: Option<String>,
    /// The goal at the agent's observation size, relative to the output folder.
    pub goal_small: Option<String>,
    /// The inversion file, relative to the output folder.
    pub inversion: Option<String>,
    /// Seconds spent on this image (its share of the batch inversion plus its edit).
    pub seconds: f64,
    /// Why the image has no goal, when it failed.
    pub error: Option<String>,
}

/// A goal set's manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The preset's name.
    pub preset: String,
    /// Every setting of the run (inversion and edit), as JSON.
    pub parameters: serde_json::Value,
    /// The model folder.
    pub model: String,
    /// The U-Net weights' fingerprint.
    pub unet_fingerprint: String,
    /// One entry per source image, by source name.
    pub images: BTreeMap<String, GoalEntry>,
}

impl Manifest {
    /// The file name of shard `k` of `n` (`manifest.json` when unsharded).
    pub fn file_name(shard: (usize, usize)) -> String {
        match shard {
            (_, 1) => MANIFEST.to_string(),
            (k, n) => format!("manifest.shard-{k}-of-{n}.json"),
        }
    }

    /// Every manifest in `dir` (the full one and each shard's), oldest knowledge first.
    pub fn read_all(dir: &Path) -> Result<Vec<(PathBuf, Manifest)>> {
        let mut paths: Vec<PathBuf> = match std::fs::read_dir(dir) {
            Ok(entries) => entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    let name = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                    name == MANIFEST || (name.starts_with("manifest.shard-") && name.ends_with(".json"))
                })
                .collect(),
            Err(_) => return Ok(Vec::new()),
        };
        paths.sort();
        paths
            .into_iter()
            .map(|path| {
                let text = std::fs::read_to_string(&path).map_err(|e| DiffusionError::Request {
                    what: "--out",
                    message: format!("{}: {e}", path.display()),
                })?;
                let manifest = serde_json::from_str(&text).map_err(|e| DiffusionError::Request {
                    what: "--out",
                    message: format!("{} is not a goal manifest ({e}); give another --out", path.display()),
                })?;
                Ok((path, manifest))
            })
            .collect()
    }

    /// Writes the manifest to `path` whole or not at all.
    pub fn write(&self, path: &Path) -> Result<()> {
        lfvoid_envs::output::write_json(path, self).map_err(DiffusionError::write(path))
    }
}
