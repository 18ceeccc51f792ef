//! A goal set's folder as `lfvoid goals` writes it (tests/rl_discriminator.rs, tests/cli_train.rs).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use lfvoid::diffusion::image::RgbImage;
use lfvoid::jobs::goals::manifest::{GoalEntry, Manifest, MANIFEST};

/// A goal set's folder as `lfvoid goals` writes it: `ok` sources with a full-size goal and one at
/// the agent's size (`84/`, a different colour so the test sees which one was read), `failed`
/// sources with only an error; returns the manifest's path.
pub fn goal_set(dir: &Path, ok: &[[u8; 3]], failed: usize) -> PathBuf {
    let png = |path: &Path, side: usize, colour: [u8; 3]| {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        let image = RgbImage { width: side, height: side, pixels: colour.repeat(side * side) };
        image.write_png(path).unwrap();
    };
    let mut images = BTreeMap::new();
    for (i, colour) in ok.iter().enumerate() {
        let (goal, small) = (format!("s{i}.png"), format!("84/s{i}.png"));
        png(&dir.join(&goal), 40, [255 - colour[0], 255 - colour[1], 255 - colour[2]]);
        png(&dir.join(&small), 84, *colour);
        let entry = GoalEntry {
            source: goal.clone(),
            goal: Some(goal.clone()),
            goal_small: Some(small),
            inversion: None,
            seconds: 1.0,
            error: None,
        };
        images.insert(goal, entry);
    }
    for i in 0..failed {
        let source = format!("f{i}.png");
        let error = Some("the inversion diverged".to_string());
        let entry =
            GoalEntry { source: source.clone(), goal: None, goal_small: None, inversion: None, seconds: 1.0, error };
        images.insert(source, entry);
    }
    let manifest = Manifest {
        preset: "push".into(),
        parameters: serde_json::json!({}),
        model: "tiny".into(),
        unet_fingerprint: "0".into(),
        images,
    };
    let path = dir.join(MANIFEST);
    manifest.write(&path).unwrap();
    path
}
