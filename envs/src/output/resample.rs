//! Resizing [`RgbImage`]s: area averaging (goal sets, DreamBooth's training images, contact
//! sheets) and bilinear interpolation (goal folders read by the RL trainer).
//!
//! Both are written out here rather than taken from `image::imageops`: its box filter
//! (`thumbnail`) drops the partly covered edge pixels that the area average weighs, and its
//! `Triangle` filter widens with the scale when shrinking, where the bilinear resize samples the
//! four nearest pixels; either would change the pixels of existing goal sets and runs. CLIP's
//! PIL-exact bicubic resize lives with its preprocessing in the root crate.

use super::rgb::RgbImage;

impl RgbImage {
    /// The image resampled to `width` × `height` by area averaging (each output pixel the mean
    /// of the source area it covers, with fractional edge weights): exact for equal sizes,
    /// alias-free when shrinking, nearest-neighbour when growing.
    pub fn resize(&self, width: usize, height: usize) -> RgbImage {
        if (width, height) == (self.width, self.height) {
            return self.clone();
        }
        let spans = |from: usize, to: usize| -> Vec<Vec<(usize, f32)>> {
            let scale = from as f32 / to as f32;
            (0..to)
                .map(|o| {
                    let (start, end) = (o as f32 * scale, (o + 1) as f32 * scale);
                    let (first, last) = (start.floor() as usize, (end.ceil() as usize).min(from));
                    (first..last.max(first + 1))
                        .map(|i| {
                            let covered = (end.min(i as f32 + 1.0) - start.max(i as f32)).max(0.0);
                            (i.min(from - 1), if scale < 1.0 { 1.0 } else { covered })
                        })
                        .collect()
                })
                .collect()
        };
        let (xs, ys) = (spans(self.width, width), spans(self.height, height));
        let mut pixels = Vec::with_capacity(width * height * 3);
        for y_span in &ys {
            for x_span in &xs {
                let mut sum = [0.0f32; 3];
                let mut total = 0.0;
                for &(y, wy) in y_span {
                    for &(x, wx) in x_span {
                        let at = (y * self.width + x) * 3;
                        for (s, &p) in sum.iter_mut().zip(&self.pixels[at..at + 3]) {
                            *s += wy * wx * f32::from(p);
                        }
                        total += wy * wx;
                    }
                }
                pixels.extend(sum.map(|v| (v / total).round().clamp(0.0, 255.0) as u8));
            }
        }
        RgbImage { width, height, pixels }
    }

    /// The image resampled to `width` × `height` bilinearly, pixel centres aligned (torch's
    /// `interpolate(mode="bilinear", align_corners=False)` without antialiasing): each output
    /// pixel interpolates the four source pixels around its centre, edges clamped, rounded.
    pub fn resize_bilinear(&self, width: usize, height: usize) -> RgbImage {
        let (w, h) = (self.width, self.height);
        // Per output position: the two source samples and the weight of the second.
        let taps = |from: usize, to: usize| -> Vec<(usize, usize, f32)> {
            (0..to)
                .map(|o| {
                    let s = ((o as f32 + 0.5) * from as f32 / to as f32 - 0.5).clamp(0.0, (from - 1) as f32);
                    let first = s.floor() as usize;
                    (first, (first + 1).min(from - 1), s.fract())
                })
                .collect()
        };
        let (xs, ys) = (taps(w, width), taps(h, height));
        let pixel = |x: usize, y: usize, c: usize| f32::from(self.pixels[(y * w + x) * 3 + c]);
        let mut pixels = Vec::with_capacity(width * height * 3);
        for &(y0, y1, fy) in &ys {
            for &(x0, x1, fx) in &xs {
                for c in 0..3 {
                    let top = pixel(x0, y0, c) * (1.0 - fx) + pixel(x1, y0, c) * fx;
                    let bottom = pixel(x0, y1, c) * (1.0 - fx) + pixel(x1, y1, c) * fx;
                    pixels.push((top * (1.0 - fy) + bottom * fy).round() as u8);
                }
            }
        }
        RgbImage { width, height, pixels }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(width: usize, height: usize) -> RgbImage {
        let pixels =
            (0..height).flat_map(|y| (0..width).flat_map(move |x| [(x * 10) as u8, (y * 10) as u8, 7])).collect();
        RgbImage { width, height, pixels }
    }

    #[test]
    fn equal_sizes_are_unchanged() {
        let image = ramp(5, 4);
        assert_eq!(image.resize(5, 4), image);
        assert_eq!(image.resize_bilinear(5, 4), image);
    }

    #[test]
    fn halving_averages_pixel_pairs() {
        let small = ramp(4, 2).resize(2, 1);
        assert_eq!(small.pixels, [5, 5, 7, 25, 5, 7]);
        let small = ramp(4, 2).resize_bilinear(2, 1);
        assert_eq!(small.pixels, [5, 5, 7, 25, 5, 7]);
    }

    #[test]
    fn shrinking_bilinearly_samples_only_the_nearest_pixels() {
        // From 6 to 2: output centres at source 1 and 4, read exactly; the area average takes
        // the means of pixels 0..3 and 3..6 instead.
        let row = [0u8, 30, 0, 0, 60, 0];
        let image = RgbImage { width: 6, height: 1, pixels: row.iter().flat_map(|&v| [v, v, v]).collect() };
        assert_eq!(image.resize_bilinear(2, 1).pixels, [30, 30, 30, 60, 60, 60]);
        assert_eq!(image.resize(2, 1).pixels, [10, 10, 10, 20, 20, 20]);
    }
}
