//! A grid of cross-attention maps: one row per sampling step, one column per word of the prompt,
//! each map normalised to its own maximum and coloured from dark (no attention) to bright, with the
//! words above and the steps on the left, as in the paper's attention figures.

use std::path::Path;

use plotters::prelude::*;

use lfvoid_envs::EnvError;

use super::font::register_font;

/// Side of one map tile in pixels.
const TILE: usize = 72;
/// Width of the step labels on the left.
const LEFT: usize = 64;
/// Height of the word labels on top.
const TOP: usize = 28;
/// Gap between tiles.
const GAP: usize = 4;

/// The maps to draw.
#[derive(Debug, Clone, PartialEq)]
pub struct AttentionGrid {
    /// Column labels: the prompt's words.
    pub words: Vec<String>,
    /// Row labels: the sampling steps shown.
    pub steps: Vec<usize>,
    /// Map resolution (height, width).
    pub res: (usize, usize),
    /// maps[row][column]: h·w values, rows of the map top to bottom.
    pub maps: Vec<Vec<Vec<f32>>>,
}

/// Dark purple through red and orange to pale yellow for v in [0, 1].
fn heat(v: f32) -> [u8; 3] {
    const STOPS: [[f32; 3]; 5] =
        [[0.0, 0.0, 4.0], [87.0, 16.0, 110.0], [188.0, 55.0, 84.0], [249.0, 142.0, 9.0], [252.0, 255.0, 164.0]];
    let x = v.clamp(0.0, 1.0) * (STOPS.len() - 1) as f32;
    let (i, t) = ((x.floor() as usize).min(STOPS.len() - 2), x - x.floor().min((STOPS.len() - 2) as f32));
    let mix = |c: usize| (STOPS[i][c] + (STOPS[i + 1][c] - STOPS[i][c]) * t).round() as u8;
    [mix(0), mix(1), mix(2)]
}

/// The figure for the PNG `out` as 8-bit RGB pixels (width, height, pixels).
pub fn render(grid: &AttentionGrid, out: &Path) -> Result<(usize, usize, Vec<u8>), EnvError> {
    let (rows, cols) = (grid.steps.len(), grid.words.len());
    if grid.maps.len() != rows || grid.maps.iter().any(|r| r.len() != cols) {
        let why = format!("{} rows of maps for {rows} steps and {cols} words", grid.maps.len());
        return Err(EnvError::Draw { path: out.to_path_buf(), source: why.into() });
    }
    let (h, w) = grid.res;
    let width = LEFT + cols * (TILE + GAP);
    let height = TOP + rows * (TILE + GAP);
    let mut pixels = vec![255u8; width * height * 3];
    for (r, row) in grid.maps.iter().enumerate() {
        for (c, map) in row.iter().enumerate() {
            if map.len() != h * w {
                let why = format!("map of {} values at {h}x{w}", map.len());
                return Err(EnvError::Draw { path: out.to_path_buf(), source: why.into() });
            }
            let peak = map.iter().fold(0f32, |m, v| m.max(*v));
            let (x0, y0) = (LEFT + c * (TILE + GAP), TOP + r * (TILE + GAP));
            for y in 0..TILE {
                for x in 0..TILE {
                    let v = map[(y * h / TILE) * w + x * w / TILE];
                    let colour = heat(if peak > 0.0 { v / peak } else { 0.0 });
                    let at = ((y0 + y) * width + x0 + x) * 3;
                    pixels[at..at + 3].copy_from_slice(&colour);
                }
            }
        }
    }
    register_font()?;
    {
        let failed = |e: DrawingAreaErrorKind<_>| EnvError::Draw { path: out.to_path_buf(), source: e.into() };
        let root = BitMapBackend::with_buffer(&mut pixels, (width as u32, height as u32)).into_drawing_area();
        let font = ("sans-serif", 13).into_font().color(&BLACK);
        let draw =
            |text: &str, at: (usize, usize)| root.draw_text(text, &font, (at.0 as i32, at.1 as i32)).map_err(failed);
        for (c, word) in grid.words.iter().enumerate() {
            let shown: String = word.chars().take(9).collect();
            draw(&shown, (LEFT + c * (TILE + GAP) + 2, 8))?;
        }
        for (r, step) in grid.steps.iter().enumerate() {
            draw(&format!("step {step}"), (4, TOP + r * (TILE + GAP) + TILE / 2 - 6))?;
        }
        root.present().map_err(failed)?;
    }
    Ok((width, height, pixels))
}

/// Renders `grid` and writes it to the PNG `out`, whole or not at all.
pub fn write(grid: &AttentionGrid, out: &Path) -> Result<(), EnvError> {
    let (width, height, pixels) = render(grid, out)?;
    crate::diffusion::image::RgbImage { width, height, pixels }.write_png(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_colour_scale_runs_from_dark_to_bright() {
        let brightness = |v: f32| heat(v).iter().map(|&c| u32::from(c)).sum::<u32>();
        assert_eq!(heat(0.0), [0, 0, 4]);
        assert_eq!(heat(1.0), [252, 255, 164]);
        assert!((1..=10).all(|i| brightness(i as f32 / 10.0) > brightness((i - 1) as f32 / 10.0)));
    }
}
