//! Fused optimiser updates that write a parameter and its state in place: one kernel per
//! parameter per step. They are not recorded (run them outside any graph).

use bytemuck::{Pod, Zeroable};

use super::params::count;
use crate::gpu::{Grid, Kernel, Shader};
use crate::{DType, Error, Result, Tensor};

const ADAM_STEP: Kernel = Kernel::new(Shader::Optim, "adam_step");
const SGD_STEP: Kernel = Kernel::new(Shader::Optim, "sgd_step");

/// `adam_step`'s parameters, mirrored by `AdamParams` in optim.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct AdamParams {
    count: u32,
    lr: f32,
    beta1: f32,
    beta2: f32,
    eps: f32,
    weight_decay: f32,
    /// lr / (1 - beta1^t).
    step_size: f32,
    /// sqrt(1 - beta2^t).
    root_correction2: f32,
}

/// `sgd_step`'s parameters, mirrored by `SgdParams` in optim.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct SgdParams {
    count: u32,
    lr: f32,
    momentum: f32,
    dampening: f32,
    weight_decay: f32,
    /// 1 on the first step, else 0.
    first: u32,
}

/// optim.wgsl's buffer bindings.
mod slot {
    pub(super) const PARAM: u32 = 1;
    pub(super) const GRAD: u32 = 2;
    pub(super) const FIRST_MOMENT: u32 = 3;
    pub(super) const SECOND_MOMENT: u32 = 4;
}

/// One Adam or AdamW step's constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamStep {
    /// Learning rate.
    pub lr: f32,
    /// Decay of the first moment.
    pub beta1: f32,
    /// Decay of the second moment.
    pub beta2: f32,
    /// Added to the denominator.
    pub eps: f32,
    /// Weight decay: decoupled (AdamW) or added to the gradient (Adam).
    pub weight_decay: f32,
    /// AdamW when true.
    pub decoupled: bool,
    /// The step number, from 1 (for bias correction).
    pub step: u64,
}

fn check_same(op: &'static str, param: &Tensor, others: &[&Tensor]) -> Result<()> {
    param.expect_dtype(op, DType::F32)?;
    for t in others {
        t.expect_dtype(op, DType::F32)?;
        if t.numel() != param.numel() {
            return Err(Error::ShapeMismatch {
                op,
                lhs: param.shape().clone(),
                rhs: t.shape().clone(),
                why: "gradient and state need the parameter's element count".into(),
            });
        }
    }
    Ok(())
}

/// Updates `param`, `exp_avg` and `exp_avg_sq` in place by one Adam/AdamW step with `grad`.
pub fn adam_update(
    param: &Tensor,
    grad: &Tensor,
    exp_avg: &Tensor,
    exp_avg_sq: &Tensor,
    step: &AdamStep,
) -> Result<()> {
    check_same("adam_update", param, &[grad, exp_avg, exp_avg_sq])?;
    if step.step == 0 {
        return Err(Error::InvalidArgument { op: "adam_update", why: "steps count from 1".into() });
    }
    // Bias corrections in f64, as PyTorch computes them with Python floats.
    let t = step.step as i32;
    let correction1 = 1.0 - (step.beta1 as f64).powi(t);
    let correction2 = 1.0 - (step.beta2 as f64).powi(t);
    let params = AdamParams {
        count: count(param.numel())?,
        lr: step.lr,
        beta1: step.beta1,
        beta2: step.beta2,
        eps: step.eps,
        weight_decay: step.weight_decay,
        step_size: (step.lr as f64 / correction1) as f32,
        root_correction2: correction2.sqrt() as f32,
    };
    let bindings = [
        (slot::PARAM, param.buffer()),
        (slot::GRAD, grad.buffer()),
        (slot::FIRST_MOMENT, exp_avg.buffer()),
        (slot::SECOND_MOMENT, exp_avg_sq.buffer()),
    ];
    param.gpu().dispatch(
        ADAM_STEP,
        &[("DECOUPLED", if step.decoupled { 1.0 } else { 0.0 })],
        &params,
        &bindings,
        Grid::covering(param.numel() as u64, 256),
    )
}

/// One SGD step's constants (PyTorch's SGD without Nesterov).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SgdStep {
    /// Learning rate.
    pub lr: f32,
    /// Momentum factor (0: plain SGD).
    pub momentum: f32,
    /// Dampening of the momentum.
    pub dampening: f32,
    /// L2 term added to the gradient.
    pub weight_decay: f32,
    /// Whether this is the first step (the momentum buffer starts as the gradient).
    pub first: bool,
}

/// Updates `param` (and the momentum buffer, when momentum is on) in place by one SGD step.
pub fn sgd_update(param: &Tensor, grad: &Tensor, momentum_buffer: &Tensor, step: &SgdStep) -> Result<()> {
    check_same("sgd_update", param, &[grad, momentum_buffer])?;
    let params = SgdParams {
        count: count(param.numel())?,
        lr: step.lr,
        momentum: step.momentum,
        dampening: step.dampening,
        weight_decay: step.weight_decay,
        first: step.first as u32,
    };
    let bindings =
        [(slot::PARAM, param.buffer()), (slot::GRAD, grad.buffer()), (slot::FIRST_MOMENT, momentum_buffer.buffer())];
    param.gpu().dispatch(SGD_STEP, &[], &params, &bindings, Grid::covering(param.numel() as u64, 256))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ops::shader_layout::assert_params_mirror;

    #[test]
    fn params_mirror_the_shader() {
        assert_params_mirror!(
            AdamParams,
            [ADAM_STEP],
            [count, lr, beta1, beta2, eps, weight_decay, step_size, root_correction2]
        );
        assert_params_mirror!(SgdParams, [SGD_STEP], [count, lr, momentum, dampening, weight_decay, first]);
    }
}
