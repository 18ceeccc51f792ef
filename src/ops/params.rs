//! The u32 parameter words a kernel reads from binding 0.

use crate::{Error, Result};

/// The most dimensions a broadcasting or strided-copy kernel handles.
pub const MAX_RANK: usize = 8;

/// Parameter words in the order a kernel's header comment lists them.
#[derive(Default)]
pub(crate) struct Params(Vec<u32>);

impl Params {
    pub(crate) fn new() -> Self {
        Self::default()
    }

    /// Appends a count or index; errors when it does not fit the kernels' 32-bit indexing.
    pub(crate) fn count(mut self, value: usize) -> Result<Self> {
        let word = u32::try_from(value).map_err(|_| Error::InvalidArgument {
            op: "kernel parameters",
            why: format!("{value} does not fit the kernels' 32-bit indexing; split the work"),
        })?;
        self.0.push(word);
        Ok(self)
    }

    /// Appends counts in order.
    pub(crate) fn counts(self, values: &[usize]) -> Result<Self> {
        values.iter().try_fold(self, |params, &v| params.count(v))
    }

    /// Appends `values` padded with zeros to [`MAX_RANK`] words.
    pub(crate) fn padded(self, values: &[usize]) -> Result<Self> {
        let mut words = [0usize; MAX_RANK];
        words[..values.len()].copy_from_slice(values);
        self.counts(&words)
    }

    /// Appends an f32 as its bits.
    pub(crate) fn float(mut self, value: f32) -> Self {
        self.0.push(value.to_bits());
        self
    }

    /// Appends a raw word.
    pub(crate) fn word(mut self, value: u32) -> Self {
        self.0.push(value);
        self
    }

    pub(crate) fn words(&self) -> &[u32] {
        &self.0
    }
}

/// Errors when a tensor's rank exceeds what the strided kernels take.
pub(crate) fn check_rank(op: &'static str, rank: usize) -> Result<()> {
    if rank > MAX_RANK {
        return Err(Error::InvalidArgument {
            op,
            why: format!("rank {rank} exceeds the supported {MAX_RANK}; reshape to fewer dimensions"),
        });
    }
    Ok(())
}
