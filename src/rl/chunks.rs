//! How the discriminator's first layer is split along its input dimension so that each chunk's
//! weight [heads, width, hidden] and each chunk's mixed features [heads, rows, width] fit in one
//! storage buffer binding (128 MiB on the software adapter and many GPUs, while the whole layer is
//! 1.6 GB at 84x84).

use crate::{Error, Result};

/// Column chunks of an input of `in_dim` features: all `width` wide but the last.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ColumnChunks {
    /// Width of the whole input.
    pub in_dim: usize,
    /// Width of every chunk but the last (which holds the rest).
    pub width: usize,
}

impl ColumnChunks {
    /// The fewest chunks, of near-equal width, whose weight [heads, width, hidden] and mixed
    /// features [heads, rows, width] (f32) each take at most `limit` bytes; one chunk when the
    /// whole layer fits. Widths are multiples of 4 where the limit allows, so that the chunks'
    /// products and weight gradients take the matmul kernels' vec4 loads.
    pub fn fitting(limit: u64, heads: usize, hidden: usize, rows: usize, in_dim: usize) -> Result<Self> {
        let column_bytes = (heads * hidden.max(rows) * std::mem::size_of::<f32>()) as u64;
        let widest = (limit / column_bytes.max(1)) as usize;
        if widest == 0 {
            return Err(Error::TooLarge {
                what: format!("one input column of the discriminator ({heads} heads x {} wide)", hidden.max(rows)),
                bytes: column_bytes,
                limit,
            });
        }
        let align = if widest >= 4 { 4 } else { 1 };
        let widest = widest - widest % align;
        let count = in_dim.div_ceil(widest).max(1);
        Ok(Self::of_width(in_dim, in_dim.div_ceil(count).next_multiple_of(align)))
    }

    /// Chunks of `width` columns (at least one); the whole input when `width >= in_dim`.
    pub fn of_width(in_dim: usize, width: usize) -> Self {
        Self { in_dim, width: width.clamp(1, in_dim.max(1)) }
    }

    /// How many chunks there are.
    pub fn count(&self) -> usize {
        self.in_dim.div_ceil(self.width).max(1)
    }

    /// Each chunk's first column and width, in order.
    pub fn ranges(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        (0..self.count()).map(|c| {
            let start = c * self.width;
            (start, self.width.min(self.in_dim - start))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_84x84_layer_splits_under_128_mib_and_small_ones_stay_whole() {
        let limit = 128 << 20;
        let chunks = ColumnChunks::fitting(limit, 10, 1024, 256, 32 * 35 * 35).unwrap();
        assert!(chunks.count() > 1);
        assert!((10 * chunks.width * 1024 * 4) as u64 <= limit);
        assert_eq!(chunks.width % 4, 0, "vec4-aligned chunks: {chunks:?}");
        let covered: Vec<(usize, usize)> = chunks.ranges().collect();
        assert_eq!(covered.iter().map(|r| r.1).sum::<usize>(), 32 * 35 * 35);
        assert!(covered.windows(2).all(|w| w[0].0 + w[0].1 == w[1].0), "{covered:?}");
        assert_eq!(ColumnChunks::fitting(limit, 4, 64, 64, 1152).unwrap().count(), 1);
        assert!(ColumnChunks::fitting(1024, 10, 1024, 256, 10).is_err(), "one column over the limit");
    }
}
