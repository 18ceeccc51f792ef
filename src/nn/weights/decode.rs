//! Stored float bytes as float32, for every loader: little-endian F32, F16 and BF16 (the dtypes
//! checkpoints ship), the halves widened with `half`'s slice conversions.

use std::borrow::Cow;

use half::slice::{HalfBitsSliceExt, HalfFloatSliceExt};
use half::{bf16, f16};
use safetensors::Dtype;

/// `bytes` stored as `dtype`, as float32; None for a dtype that is not one of the three floats.
pub(crate) fn to_f32(dtype: Dtype, bytes: &[u8]) -> Option<Vec<f32>> {
    Some(match dtype {
        Dtype::F32 => {
            words(bytes, |b| u32::from_le_bytes([b[0], b[1], b[2], b[3]])).iter().map(|&w| f32::from_bits(w)).collect()
        }
        Dtype::F16 => words(bytes, |b| u16::from_le_bytes([b[0], b[1]])).reinterpret_cast::<f16>().to_f32_vec(),
        Dtype::BF16 => words(bytes, |b| u16::from_le_bytes([b[0], b[1]])).reinterpret_cast::<bf16>().to_f32_vec(),
        _ => return None,
    })
}

/// The little-endian words of `bytes`: borrowed in place where the host is little-endian and
/// the bytes are aligned (a mapped file's tensors usually are), else decoded with `from_le`.
fn words<W: bytemuck::Pod>(bytes: &[u8], from_le: fn(&[u8]) -> W) -> Cow<'_, [W]> {
    match bytemuck::try_cast_slice(bytes) {
        Ok(words) if cfg!(target_endian = "little") => Cow::Borrowed(words),
        _ => Cow::Owned(bytes.chunks_exact(std::mem::size_of::<W>()).map(from_le).collect()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const VALUES: [f32; 4] = [1.5, -2.25, 0.0, 1024.0];

    #[test]
    fn every_float_dtype_widens_exactly_aligned_or_not() {
        let f32_bytes: Vec<u8> = VALUES.iter().flat_map(|v| v.to_le_bytes()).collect();
        let f16_bytes: Vec<u8> = VALUES.iter().flat_map(|v| f16::from_f32(*v).to_le_bytes()).collect();
        let bf16_bytes: Vec<u8> = VALUES.iter().flat_map(|v| bf16::from_f32(*v).to_le_bytes()).collect();
        for (dtype, bytes) in [(Dtype::F32, f32_bytes), (Dtype::F16, f16_bytes), (Dtype::BF16, bf16_bytes)] {
            assert_eq!(to_f32(dtype, &bytes).unwrap(), VALUES, "{dtype:?}");
            // One byte in: the words no longer sit on their alignment.
            let shifted = [&[0u8][..], &bytes].concat();
            assert_eq!(to_f32(dtype, &shifted[1..]).unwrap(), VALUES, "{dtype:?} unaligned");
        }
    }

    #[test]
    fn other_dtypes_are_not_decoded() {
        assert_eq!(to_f32(Dtype::I64, &[0; 8]), None);
    }
}
