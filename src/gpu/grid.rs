//! Workgroup grids within the 65,535-per-dimension limit.

use crate::{Error, Result};

/// The most workgroups WebGPU allows along one dimension.
pub const MAX_WORKGROUPS_PER_DIMENSION: u32 = 65_535;

/// How many workgroups a kernel launches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Grid {
    /// A flat count. Split into x and y when it exceeds the limit; kernels read their flat index
    /// as `wid.x + wid.y * nwg.x` and skip the overhang.
    Linear(u64),
    /// An explicit 3-D grid for tiled kernels; each dimension must fit the limit.
    Dims([u32; 3]),
}

impl Grid {
    /// A flat grid covering `items` with `per_workgroup` items each.
    pub fn covering(items: u64, per_workgroup: u64) -> Self {
        Grid::Linear(items.div_ceil(per_workgroup))
    }

    /// The `[x, y, z]` workgroup counts to dispatch.
    pub fn dims(self) -> Result<[u32; 3]> {
        let max = MAX_WORKGROUPS_PER_DIMENSION as u64;
        match self {
            Grid::Linear(0) => Ok([0, 1, 1]),
            Grid::Linear(n) if n <= max => Ok([n as u32, 1, 1]),
            Grid::Linear(n) => {
                let y = n.div_ceil(max);
                if y > max {
                    return Err(Error::InvalidArgument {
                        op: "dispatch",
                        why: format!("{n} workgroups exceed {max}x{max}; split the work"),
                    });
                }
                Ok([n.div_ceil(y) as u32, y as u32, 1])
            }
            Grid::Dims(dims) => {
                if dims.iter().any(|&d| d > MAX_WORKGROUPS_PER_DIMENSION) {
                    return Err(Error::InvalidArgument {
                        op: "dispatch",
                        why: format!("grid {dims:?} exceeds {max} workgroups in a dimension"),
                    });
                }
                Ok(dims)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn large_linear_grids_split_and_cover() {
        for n in [1u64, 65_535, 65_536, 200_000, 4_000_000_000] {
            let [x, y, z] = Grid::Linear(n).dims().unwrap();
            assert!(x <= MAX_WORKGROUPS_PER_DIMENSION && y <= MAX_WORKGROUPS_PER_DIMENSION);
            assert_eq!(z, 1);
            assert!(x as u64 * y as u64 >= n, "{n}: {x}x{y}");
        }
        assert!(Grid::Linear(u64::MAX / 2).dims().is_err());
        assert!(Grid::Dims([70_000, 1, 1]).dims().is_err());
    }
}
