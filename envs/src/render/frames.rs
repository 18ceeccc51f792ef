//! Rendered observations: u8 images laid out [N, 3, H, W] in one contiguous buffer.

/// A batch of rendered frames.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Frames {
    /// Channel-planar pixels: frame, then channel (R, G, B), then row, then column.
    pub pixels: Vec<u8>,
    /// [N, 3, H, W].
    pub shape: [usize; 4],
}

impl Frames {
    /// `count` black frames of `size`×`size`.
    pub fn zeros(count: usize, size: usize) -> Self {
        Self { pixels: vec![0; count * 3 * size * size], shape: [count, 3, size, size] }
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.shape[0]
    }

    /// Whether there are no frames.
    pub fn is_empty(&self) -> bool {
        self.shape[0] == 0
    }

    /// Bytes of one frame.
    pub fn frame_len(&self) -> usize {
        self.shape[1] * self.shape[2] * self.shape[3]
    }

    /// Frame `i`, [3, H, W].
    pub fn frame(&self, i: usize) -> &[u8] {
        let n = self.frame_len();
        &self.pixels[i * n..(i + 1) * n]
    }

    /// The RGB value of frame `i` at (`col`, `row`).
    pub fn pixel(&self, i: usize, col: usize, row: usize) -> [u8; 3] {
        let (h, w) = (self.shape[2], self.shape[3]);
        let f = self.frame(i);
        [0, 1, 2].map(|c| f[(c * h + row) * w + col])
    }
}

/// A channel-planar [3, H, W] frame as rows of RGB triples.
pub fn interleave(planar: &[u8]) -> Vec<u8> {
    let plane = planar.len() / 3;
    (0..plane).flat_map(|p| [planar[p], planar[plane + p], planar[2 * plane + p]]).collect()
}
