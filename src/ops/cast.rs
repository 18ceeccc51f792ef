//! Conversion between float precisions: f32 master copies to f16 working copies and back.

use bytemuck::{Pod, Zeroable};

use super::params::count;
use crate::autograd::record;
use crate::gpu::{Grid, Kernel, Shader};
use crate::{DType, Error, Result, Tensor};

const TO_HALF: Kernel = Kernel::new(Shader::Cast, "to_half");
const TO_SINGLE: Kernel = Kernel::new(Shader::Cast, "to_single");

/// `to_half`'s and `to_single`'s parameters, mirrored by `CastParams` in cast.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct CastParams {
    count: u32,
}

/// cast.wgsl's buffer bindings.
mod slot {
    pub(super) const DST: u32 = 1;
    pub(super) const SRC: u32 = 2;
}

fn cast_kernel(x: &Tensor, dtype: DType) -> Result<Tensor> {
    let from = x.expect_float("to_dtype")?;
    if from == dtype {
        return Ok(x.detach());
    }
    let kernel = match dtype {
        DType::F16 => TO_HALF,
        DType::F32 => TO_SINGLE,
        DType::U32 => {
            return Err(Error::InvalidArgument {
                op: "to_dtype",
                why: "only conversions between f32 and f16 exist; ids are made as u32".into(),
            })
        }
    };
    let gpu = x.gpu();
    if !gpu.features().contains(wgpu::Features::SHADER_F16) {
        return Err(Error::InvalidArgument {
            op: "to_dtype",
            why: format!("the adapter {} has no SHADER_F16; run at f32 (`--dtype f32`)", gpu.adapter_info().name),
        });
    }
    let out = Tensor::empty(gpu, x.shape().clone(), dtype)?;
    let params = CastParams { count: count(x.numel())? };
    gpu.dispatch(
        kernel.at(DType::F16),
        &[],
        &params,
        &[(slot::DST, out.buffer()), (slot::SRC, x.buffer())],
        Grid::covering(x.numel() as u64, 256),
    )?;
    Ok(out)
}

impl Tensor {
    /// The same values as `dtype` (f32 ↔ f16); the gradient flows back converted to the input's
    /// type, so f32 master weights can feed an f16 computation. A tensor already of `dtype` is
    /// returned as is.
    pub fn to_dtype(&self, dtype: DType) -> Result<Tensor> {
        if self.dtype() == dtype {
            return Ok(self.clone());
        }
        let from = self.dtype();
        record("to_dtype", &[self], || cast_kernel(self, dtype), move |s| Ok(vec![Some(cast_kernel(s.grad, from)?)]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ops::shader_layout::assert_params_mirror;

    #[test]
    fn params_mirror_the_shader() {
        assert_params_mirror!(CastParams, [TO_HALF.at(DType::F16), TO_SINGLE.at(DType::F16)], [count]);
    }
}
