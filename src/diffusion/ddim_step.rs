//! The DDIM step on the GPU: [`StepCoefficients`] from the CPU schedule applied to whole tensors,
//! the same arithmetic as the plain-slice reference [`crate::diffusion::ddim::DdimScheduler::step`].

use crate::diffusion::ddim::StepCoefficients;
use crate::ops::elementwise::{unary, UnaryOp};
use crate::{Error, Result, Tensor};

/// x_prev from the sample `x`, the model output `m` and, when the step adds noise (η > 0), a
/// standard-normal `noise` of the sample's shape.
pub fn ddim_step(
    c: &StepCoefficients,
    model_output: &Tensor,
    sample: &Tensor,
    noise: Option<&Tensor>,
) -> Result<Tensor> {
    let weighted = |a: f32, x: &Tensor, b: f32, m: &Tensor| -> Result<Tensor> { x.scale(a)?.add(&m.scale(b)?) };
    let mut x0 = weighted(c.x0_from_sample, sample, c.x0_from_output, model_output)?;
    if let Some(range) = c.clip_sample {
        x0 = unary(&x0, UnaryOp::Clamp { min: -range, max: range })?;
    }
    let eps = weighted(c.eps_from_sample, sample, c.eps_from_output, model_output)?;
    let prev = weighted(c.sqrt_alpha_prev, &x0, c.direction, &eps)?;
    match noise {
        Some(noise) => prev.add(&noise.scale(c.noise_std)?),
        None if c.noise_std == 0.0 => Ok(prev),
        None => Err(Error::InvalidArgument {
            op: "DDIM step",
            why: "this step adds noise (eta > 0) but no noise was given".into(),
        }),
    }
}
