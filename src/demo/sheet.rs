//! The demo's one-page summary: rows of sources, real goals and generated goals, then the
//! attention maps and the reward curve, each under a label.

use std::path::Path;

use lfvoid_envs::EnvError;
use plotters::prelude::*;

use super::{read_png, source_stems, DemoError, DemoLayout, DemoOptions, DemoResult, RewardCurveSummary};
use crate::diffusion::image::RgbImage;
use crate::report::font::register_font;

/// Side of one thumbnail.
const THUMB: usize = 128;
/// Gap between thumbnails and around the sheet.
const GAP: usize = 8;
/// Height of a label line.
const LABEL: usize = 24;
/// Height the two figures are fitted into.
const FIGURE_HEIGHT: usize = 520;
/// Narrowest sheet, so the figures stay readable with few sources.
const MIN_WIDTH: usize = 960;

/// One labelled block of the sheet: a row of thumbnails or one figure.
struct Block {
    label: String,
    images: Vec<RgbImage>,
}

/// `image` scaled to fit `width` × `height`, keeping its aspect (area averaging when shrinking).
fn fit(image: &RgbImage, width: usize, height: usize) -> RgbImage {
    let scale = (width as f64 / image.width as f64).min(height as f64 / image.height as f64);
    let (w, h) = ((image.width as f64 * scale).round().max(1.0), (image.height as f64 * scale).round().max(1.0));
    image.resize(w as usize, h as usize)
}

fn blit(sheet: &mut RgbImage, image: &RgbImage, x0: usize, y0: usize) {
    for y in 0..image.height.min(sheet.height.saturating_sub(y0)) {
        let w = image.width.min(sheet.width.saturating_sub(x0));
        let dst = ((y0 + y) * sheet.width + x0) * 3;
        sheet.pixels[dst..dst + w * 3].copy_from_slice(&image.pixels[y * image.width * 3..(y * image.width + w) * 3]);
    }
}

/// The sheet of `blocks` under `title`, as 8-bit RGB.
/// `out` is the PNG it is for, named in drawing errors.
fn render(title: &str, blocks: &[Block], out: &Path) -> Result<RgbImage, EnvError> {
    let row_width = |b: &Block| b.images.iter().map(|i| i.width + GAP).sum::<usize>() + GAP;
    let width = blocks.iter().map(row_width).max().unwrap_or(0).max(MIN_WIDTH);
    let row_height = |b: &Block| b.images.iter().map(|i| i.height).max().unwrap_or(0);
    let height = LABEL + GAP + blocks.iter().map(|b| LABEL + row_height(b) + GAP).sum::<usize>();
    let mut sheet = RgbImage { width, height, pixels: vec![255; width * height * 3] };
    let mut labels = vec![(title.to_string(), (GAP, GAP / 2), 18)];
    let mut y = LABEL + GAP;
    for block in blocks {
        labels.push((block.label.clone(), (GAP, y + 4), 14));
        y += LABEL;
        let mut x = GAP;
        for image in &block.images {
            blit(&mut sheet, image, x, y);
            x += image.width + GAP;
        }
        y += row_height(block) + GAP;
    }
    register_font()?;
    {
        let failed = |e: DrawingAreaErrorKind<_>| EnvError::Draw { path: out.to_path_buf(), source: e.into() };
        let root = BitMapBackend::with_buffer(&mut sheet.pixels, (width as u32, height as u32)).into_drawing_area();
        for (text, (x, y), size) in labels {
            let font = ("sans-serif", size).into_font().color(&BLACK);
            root.draw_text(&text, &font, (x as i32, y as i32)).map_err(failed)?;
        }
        root.present().map_err(failed)?;
    }
    Ok(sheet)
}

/// Writes `layout.summary` from the files the stages wrote.
pub fn write_summary(options: &DemoOptions, layout: &DemoLayout, curve: &RewardCurveSummary) -> DemoResult<()> {
    let stems = source_stems(options.task, options.sources);
    let row = |dir: &Path| -> DemoResult<Vec<RgbImage>> {
        stems.iter().map(|s| Ok(fit(&read_png(&dir.join(format!("{s}.png")))?, THUMB, THUMB))).collect()
    };
    let model =
        if options.model.is_none() { "the built-in random model: noise by construction" } else { "the given model" };
    let figure_width = (stems.len() * (THUMB + GAP)).max(MIN_WIDTH) - 3 * GAP;
    let blocks = [
        Block {
            label: format!("start observations ({} px, seeds 0-{})", super::SOURCE_SIZE, stems.len() - 1),
            images: row(&layout.sources)?,
        },
        Block { label: "real goals: the same states solved".into(), images: row(&layout.real_goals)? },
        Block {
            label: format!(
                "generated goals ({} px, preset {}, {})",
                options.model_size,
                super::preset_of(options.task),
                model
            ),
            images: row(&layout.goals)?,
        },
        Block {
            label: format!(
                "left: {}'s cross-attention maps by step and word; right: the learned reward of {} scripted \
                 trajectories (real goals vs random-policy frames, AUC {:.2})",
                stems[0], curve.trajectories, curve.auc
            ),
            images: vec![
                fit(&read_png(&layout.attention_maps)?, figure_width / 2, FIGURE_HEIGHT),
                fit(&read_png(&curve.plot)?, figure_width / 2, FIGURE_HEIGHT),
            ],
        },
    ];
    let title = format!("lfvoid demo: {} task", options.task);
    let sheet = render(&title, &blocks, &layout.summary).map_err(DemoError::write(&layout.summary))?;
    sheet.write_png(&layout.summary)?;
    Ok(())
}
