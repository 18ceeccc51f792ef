//! The arguments of the attention-editing kernels ([`super::attention_edit`]) and of their
//! plain-Rust twins ([`crate::reference::attention_edit`]): a batch of probabilities [B, H, Lq, Lk]
//! whose rows after `cond_start`'s are the targets, the cross-attention rewrite, Directed
//! Diffusion's box and LocalBlend's shapes. `T` is `&Tensor` for the kernels and `&[f32]` for the
//! twins.

/// The shape of a batch of probabilities and where its conditional source row is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProbsDims {
    /// Rows of the batch (B).
    pub batch: usize,
    /// Heads (H).
    pub heads: usize,
    /// Queries (Lq = h·w).
    pub lq: usize,
    /// Keys (Lk: 77 text tokens on cross-attention).
    pub lk: usize,
    /// Batch index of the conditional source row; the rows after it are the targets.
    pub cond_start: usize,
}

impl ProbsDims {
    /// Target rows after the source.
    pub fn targets(&self) -> usize {
        self.batch - self.cond_start - 1
    }

    /// Elements of the batch.
    pub fn numel(&self) -> usize {
        self.batch * self.heads * self.lq * self.lk
    }
}

/// A box's cells on a map: rows top..top + height, columns left..left + width.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoxCells {
    /// First row.
    pub top: usize,
    /// First column.
    pub left: usize,
    /// Rows covered (0: none).
    pub height: usize,
    /// Columns covered (0: none).
    pub width: usize,
}

impl BoxCells {
    /// Whether cell (row, column) lies in the box.
    pub fn contains(&self, row: usize, column: usize) -> bool {
        (self.top..self.top + self.height).contains(&row) && (self.left..self.left + self.width).contains(&column)
    }
}

/// Directed Diffusion at one call: inside `cells`, strengthened tokens become A · strength + G;
/// every other entry becomes A · weaken.
#[derive(Debug, Clone, Copy)]
pub struct Directed<T> {
    /// Width of the map (queries are row-major over height × width).
    pub map_width: usize,
    /// The box on this map.
    pub cells: BoxCells,
    /// The Gaussian over the box's cells, row-major (at least one element).
    pub gauss: T,
    /// 0.5 · τ at this step.
    pub strength: f32,
    /// The weakening factor.
    pub weaken: f32,
}

/// The rewrite of the target rows of a cross-attention call, in order: mix (if `mapper`), the
/// per-token weight, then Directed Diffusion (if `directed`).
#[derive(Debug, Clone, Copy)]
pub struct CrossEdit<T> {
    /// [T, Lk, Lk]: `replaced[n] = Σ_w source[w] · mapper[t, w, n]`, blended with the target's own
    /// maps by alpha; None keeps the target's own maps.
    pub mapper: Option<T>,
    /// [T, 3, Lk]: per target token, alpha (1: mapped, 0: own), weight, and 1 where Directed
    /// Diffusion strengthens it.
    pub tokens: T,
    /// Directed Diffusion, if active.
    pub directed: Option<Directed<T>>,
}

/// Shape of LocalBlend's inputs: latents [P, C, H, W] and the summed maps [P, h, w].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BlendDims {
    /// Prompts: the source, then the targets.
    pub prompts: usize,
    /// Latent channels.
    pub channels: usize,
    /// Latent (height, width).
    pub latent: (usize, usize),
    /// Map (height, width).
    pub map: (usize, usize),
}
