//! Frames to image files: a PNG per frame, an animated GIF per episode.

use std::path::Path;

use super::atomic::write_atomically;
use super::rgb::RgbImage;
use crate::error::EnvError;
use crate::render::{interleave, Frames};

/// GIF frame delay, hundredths of a second (one 20 Hz control step: 5).
const GIF_DELAY: u16 = 5;
/// NeuQuant speed for GIF palettes (1 best, 30 fastest).
const GIF_QUANTISER_SPEED: i32 = 10;

fn encode_error(path: &Path) -> impl Fn(String) -> EnvError + '_ {
    move |message| EnvError::Encode { path: path.to_owned(), message }
}

/// Writes frame `i` of `frames` as an RGB PNG.
pub fn write_png(path: &Path, frames: &Frames, i: usize) -> Result<(), EnvError> {
    let (h, w) = (frames.shape[2], frames.shape[3]);
    RgbImage::from_planar(frames.frame(i), w, h).write_png(path)
}

/// Writes a sequence of channel-planar [3, `size`, `size`] frames as a looping GIF.
pub fn write_gif<'a>(path: &Path, episode: impl IntoIterator<Item = &'a [u8]>, size: usize) -> Result<(), EnvError> {
    let fail = encode_error(path);
    let side = u16::try_from(size).map_err(|_| fail(format!("{size} pixels is too large for a GIF")))?;
    write_atomically(path, |out| {
        let mut encoder = gif::Encoder::new(out, side, side, &[]).map_err(|e| fail(e.to_string()))?;
        encoder.set_repeat(gif::Repeat::Infinite).map_err(|e| fail(e.to_string()))?;
        for planar in episode {
            let rgb = interleave(planar);
            let mut frame = gif::Frame::from_rgb_speed(side, side, &rgb, GIF_QUANTISER_SPEED);
            frame.delay = GIF_DELAY;
            encoder.write_frame(&frame).map_err(|e| fail(e.to_string()))?;
        }
        Ok(())
    })
}
