//! Tensor shapes: the checks that can fail (axes, broadcasting), on the [`Shape`] of
//! [`crate::tensor_meta`].

pub use crate::tensor_meta::Shape;
use crate::{Error, Result};

impl Shape {
    /// Resolves a possibly negative axis (`-1` = last) against this rank.
    pub fn axis(&self, op: &'static str, axis: isize) -> Result<usize> {
        let rank = self.rank() as isize;
        let resolved = if axis < 0 { axis + rank } else { axis };
        if resolved < 0 || resolved >= rank {
            return Err(Error::InvalidArgument {
                op,
                why: format!("axis {axis} is out of range for shape {self} (rank {rank})"),
            });
        }
        Ok(resolved as usize)
    }

    /// The shape both operands broadcast to (numpy rules), or a mismatch error naming both.
    pub fn broadcast(op: &'static str, lhs: &Shape, rhs: &Shape) -> Result<Shape> {
        let rank = lhs.rank().max(rhs.rank());
        let mut dims = vec![0; rank];
        for (i, dim) in dims.iter_mut().enumerate() {
            let l = lhs.dim_from_end(rank - 1 - i);
            let r = rhs.dim_from_end(rank - 1 - i);
            *dim = match (l, r) {
                (a, b) if a == b => a,
                (1, b) => b,
                (a, 1) => a,
                _ => {
                    return Err(Error::ShapeMismatch {
                        op,
                        lhs: lhs.clone(),
                        rhs: rhs.clone(),
                        why: format!("dimension {i} of the broadcast is {l} against {r}"),
                    })
                }
            };
        }
        Ok(Shape::new(dims))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn broadcasting_follows_numpy() {
        let a = Shape::new([2, 1, 4]);
        let b = Shape::new([3, 1]);
        assert_eq!(Shape::broadcast("t", &a, &b).unwrap(), Shape::new([2, 3, 4]));
        assert_eq!(a.broadcast_strides(&Shape::new([2, 3, 4])), vec![4, 0, 1]);
        assert_eq!(b.broadcast_strides(&Shape::new([2, 3, 4])), vec![0, 1, 0]);
        let err = Shape::broadcast("add", &Shape::new([2, 3]), &Shape::new([4])).unwrap_err();
        let text = err.to_string();
        assert!(text.contains("[2, 3]") && text.contains("[4]"), "{text}");
    }

    #[test]
    fn strides_and_axes() {
        let s = Shape::new([2, 3, 5]);
        assert_eq!(s.strides(), vec![15, 5, 1]);
        assert_eq!(s.axis("t", -1).unwrap(), 2);
        assert!(s.axis("t", 3).is_err());
        assert_eq!(Shape::new([]).numel(), 1);
    }
}
