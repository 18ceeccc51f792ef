//! Checked conversions into the parameter structs that kernels read from binding 0.

use crate::{Error, Result};

/// The most dimensions a broadcasting or strided-copy kernel handles.
pub const MAX_RANK: usize = 8;

/// A count or index as the kernels' u32; errors when it does not fit their 32-bit indexing.
pub(crate) fn count(value: usize) -> Result<u32> {
    u32::try_from(value).map_err(|_| Error::InvalidArgument {
        op: "kernel parameters",
        why: format!("{value} does not fit the kernels' 32-bit indexing; split the work"),
    })
}

/// A stride, padding or dilation as the kernels' i32; errors when it does not fit.
pub(crate) fn signed(value: usize) -> Result<i32> {
    i32::try_from(value).map_err(|_| Error::InvalidArgument {
        op: "kernel parameters",
        why: format!("{value} does not fit the kernels' 32-bit signed arithmetic; use a smaller value"),
    })
}

/// Counts in order, each checked as [`count`].
pub(crate) fn counts<const N: usize>(values: [usize; N]) -> Result<[u32; N]> {
    let mut words = [0; N];
    for (word, value) in words.iter_mut().zip(values) {
        *word = count(value)?;
    }
    Ok(words)
}

/// `values` (at most [`MAX_RANK`], see [`check_rank`]) padded with zeros to [`MAX_RANK`] counts.
pub(crate) fn padded(values: &[usize]) -> Result<[u32; MAX_RANK]> {
    let mut words = [0usize; MAX_RANK];
    words[..values.len()].copy_from_slice(values);
    counts(words)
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_past_u32_name_the_fix() {
        let err = count(u32::MAX as usize + 1).unwrap_err().to_string();
        assert!(err.contains("32-bit indexing"), "{err}");
        assert_eq!(counts([1, 2, 3]).unwrap(), [1, 2, 3]);
        assert_eq!(padded(&[4, 5]).unwrap(), [4, 5, 0, 0, 0, 0, 0, 0]);
    }
}
