//! Frames to image files: a PNG per frame, an animated GIF per episode.

use std::path::Path;

use super::atomic::write_atomically;
use super::rgb::RgbImage;
use crate::error::{Cause, EnvError};
use crate::render::{interleave, Frames};

/// GIF frame delay, hundredths of a second (one 20 Hz control step: 5).
const GIF_DELAY: u16 = 5;
/// NeuQuant speed for GIF palettes (1 best, 30 fastest).
const GIF_QUANTISER_SPEED: i32 = 10;

fn encode_error<E: Into<Cause>>(path: &Path) -> impl Fn(E) -> EnvError + '_ {
    move |source| EnvError::Encode { path: path.to_owned(), source: source.into() }
}

/// Writes frame `i` of `frames` as an RGB PNG.
pub fn write_png(path: &Path, frames: &Frames, i: usize) -> Result<(), EnvError> {
    let (h, w) = (frames.shape[2], frames.shape[3]);
    RgbImage::from_planar(frames.frame(i), w, h).write_png(path)
}

/// Writes a sequence of channel-planar [3, `size`, `size`] frames as a looping GIF.
pub fn write_gif<'a>(path: &Path, episode: impl IntoIterator<Item = &'a [u8]>, size: usize) -> Result<(), EnvError> {
    let side = u16::try_from(size).map_err(|_| EnvError::Encode {
        path: path.to_owned(),
        source: format!("{size} pixels is too large for a GIF").into(),
    })?;
    write_atomically(path, |out| {
        let fail = encode_error(path);
        let mut encoder = gif::Encoder::new(out, side, side, &[]).map_err(&fail)?;
        encoder.set_repeat(gif::Repeat::Infinite).map_err(&fail)?;
        for planar in episode {
            let rgb = interleave(planar);
            let mut frame = gif::Frame::from_rgb_speed(side, side, &rgb, GIF_QUANTISER_SPEED);
            frame.delay = GIF_DELAY;
            encoder.write_frame(&frame).map_err(&fail)?;
        }
        Ok(())
    })
}
