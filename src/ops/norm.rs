//! Group norm and layer norm with an optional per-channel affine, group norm also with a fused
//! activation.

use bytemuck::{Pod, Zeroable};

use super::activation::Activation;
use super::params::count;
use super::reduce::{reduce, ReduceOp};
use crate::autograd::{is_tracking, record};
use crate::gpu::{Grid, Kernel, Shader};
use crate::{Error, Result, Shape, Tensor};

const NORMALIZE_GROUPS: Kernel = Kernel::new(Shader::Norm, "normalize_groups");

/// `normalize_groups`' parameters, mirrored by `NormParams` in norm.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct NormParams {
    groups: u32,
    channels_per_group: u32,
    spatial: u32,
    groups_per_sample: u32,
    eps: f32,
}

/// norm.wgsl's buffer bindings.
mod slot {
    pub(super) const DST: u32 = 1;
    pub(super) const SRC: u32 = 2;
    pub(super) const GAMMA: u32 = 3;
    pub(super) const BETA: u32 = 4;
}

/// The per-channel scale (gamma) and shift (beta).
#[derive(Debug, Clone, Copy)]
pub struct Affine<'a> {
    /// Scale, one per channel.
    pub weight: &'a Tensor,
    /// Shift, one per channel.
    pub bias: &'a Tensor,
}

fn check_affine(op: &'static str, affine: Option<Affine<'_>>, channels: usize) -> Result<()> {
    if let Some(affine) = affine {
        for t in [affine.weight, affine.bias] {
            if t.numel() != channels {
                return Err(Error::ShapeMismatch {
                    op,
                    lhs: t.shape().clone(),
                    rhs: Shape::new([channels]),
                    why: "the affine parameters need one value per channel".into(),
                });
            }
        }
    }
    Ok(())
}

#[derive(Clone, Copy)]
struct Groups {
    count: usize,
    channels_per_group: usize,
    spatial: usize,
    groups_per_sample: usize,
}

/// Normalises, then applies `activation` in the same dispatch. While recording, the activation
/// runs as its own op so that its backward sees the normalised values.
fn normalize(
    x: &Tensor,
    groups: Groups,
    eps: f32,
    affine: Option<Affine<'_>>,
    activation: Activation,
) -> Result<Tensor> {
    let mut inputs = vec![x];
    if let Some(a) = affine {
        inputs.extend([a.weight, a.bias]);
    }
    if !is_tracking(&inputs) {
        return normalize_kernel(x, groups, eps, affine, activation);
    }
    let normalized = record(
        "normalize",
        &inputs,
        || normalize_kernel(x, groups, eps, affine, Activation::Identity),
        move |s| normalize_backward(s.grad, &s.inputs[0], s.inputs.get(1), groups, eps),
    )?;
    match activation {
        Activation::Identity => Ok(normalized),
        activation => normalized.activate(activation),
    }
}

/// Gradients of x, gamma and beta, recomputing the normalised input: with x̂ = (x - mean) rstd
/// and dx̂ = g gamma, dx = rstd (dx̂ - mean(dx̂) - x̂ mean(dx̂ x̂)) over each group.
fn normalize_backward(
    g: &Tensor,
    x: &Tensor,
    gamma: Option<&Tensor>,
    groups: Groups,
    eps: f32,
) -> Result<Vec<Option<Tensor>>> {
    let flat = [groups.count, groups.channels_per_group * groups.spatial];
    let samples = groups.count / groups.groups_per_sample;
    let channels = groups.channels_per_group * groups.groups_per_sample;
    let by_channel = [samples, channels, groups.spatial];
    let xf = x.reshape(flat)?;
    let mean = reduce(&xf, ReduceOp::Mean, 1, true)?;
    let variance = reduce(&xf, ReduceOp::Variance { correction: 0.0 }, 1, true)?;
    let rstd = variance.affine(1.0, eps)?.sqrt()?.recip()?;
    let x_hat = xf.sub(&mean)?.mul(&rstd)?;
    let d_hat = match gamma {
        Some(gamma) => g.reshape(by_channel)?.mul(&gamma.reshape([channels, 1])?)?.reshape(flat)?,
        None => g.reshape(flat)?,
    };
    let mean_d = reduce(&d_hat, ReduceOp::Mean, 1, true)?;
    let mean_dx = reduce(&d_hat.mul(&x_hat)?, ReduceOp::Mean, 1, true)?;
    let dx = d_hat.sub(&mean_d)?.sub(&x_hat.mul(&mean_dx)?)?.mul(&rstd)?.reshape(x.shape().clone())?;
    let per_channel = |t: &Tensor| t.reshape(by_channel)?.sum(2, false)?.sum(0, false);
    let (d_gamma, d_beta) = match gamma {
        Some(_) => (Some(per_channel(&g.reshape(flat)?.mul(&x_hat)?)?), Some(per_channel(g)?)),
        None => (None, None),
    };
    Ok(vec![Some(dx), d_gamma, d_beta])
}

fn normalize_kernel(
    x: &Tensor,
    groups: Groups,
    eps: f32,
    affine: Option<Affine<'_>>,
    activation: Activation,
) -> Result<Tensor> {
    let dtype = x.expect_float("normalize")?;
    if let Some(a) = affine {
        a.weight.expect_dtype("normalize", dtype)?;
        a.bias.expect_dtype("normalize", dtype)?;
    }
    let out = Tensor::empty(x.gpu(), x.shape().clone(), dtype)?;
    let params = NormParams {
        groups: count(groups.count)?,
        channels_per_group: count(groups.channels_per_group)?,
        spatial: count(groups.spatial)?,
        groups_per_sample: count(groups.groups_per_sample)?,
        eps,
    };
    // Without AFFINE the kernel never reads gamma and beta, but its layout still has the slots.
    let (weight, bias) = affine.map_or((x, x), |a| (a.weight, a.bias));
    let bindings = [
        (slot::DST, out.buffer()),
        (slot::SRC, x.buffer()),
        (slot::GAMMA, weight.buffer()),
        (slot::BETA, bias.buffer()),
    ];
    x.gpu().dispatch(
        NORMALIZE_GROUPS.at(dtype),
        &[("AFFINE", if affine.is_some() { 1.0 } else { 0.0 }), ("ACT", activation.code() as f64)],
        &params,
        &bindings,
        Grid::Linear(groups.count as u64),
    )?;
    Ok(out)
}

/// Group norm of x [N, C, ...] with `groups` groups of channels (torch.nn.GroupNorm).
pub fn group_norm(x: &Tensor, groups: usize, eps: f32, affine: Option<Affine<'_>>) -> Result<Tensor> {
    group_norm_activated(x, groups, eps, affine, Activation::Identity)
}

/// [`group_norm`] then `activation` in one dispatch, e.g. the U-Net's GroupNorm + SiLU; its
/// backward is the two ops' own.
pub fn group_norm_activated(
    x: &Tensor,
    groups: usize,
    eps: f32,
    affine: Option<Affine<'_>>,
    activation: Activation,
) -> Result<Tensor> {
    x.expect_float("group_norm")?;
    if x.rank() < 2 || groups == 0 || !x.dims()[1].is_multiple_of(groups) {
        return Err(Error::InvalidArgument {
            op: "group_norm",
            why: format!("needs [N, C, ...] with C divisible by {groups} groups, got {}", x.shape()),
        });
    }
    let channels = x.dims()[1];
    check_affine("group_norm", affine, channels)?;
    let spatial: usize = x.dims()[2..].iter().product();
    let groups = Groups {
        count: x.dims()[0] * groups,
        channels_per_group: channels / groups,
        spatial,
        groups_per_sample: groups,
    };
    normalize(x, groups, eps, affine, activation)
}

/// Layer norm over the last axis (torch.nn.LayerNorm with one normalised dimension).
pub fn layer_norm(x: &Tensor, eps: f32, affine: Option<Affine<'_>>) -> Result<Tensor> {
    x.expect_float("layer_norm")?;
    let width = *x
        .dims()
        .last()
        .ok_or(Error::InvalidArgument { op: "layer_norm", why: "a scalar has no last axis to normalise".into() })?;
    check_affine("layer_norm", affine, width)?;
    let rows = x.numel() / width.max(1);
    let groups = Groups { count: rows, channels_per_group: width, spatial: 1, groups_per_sample: 1 };
    normalize(x, groups, eps, affine, Activation::Identity)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ops::shader_layout::assert_params_mirror;

    #[test]
    fn params_mirror_the_shader() {
        assert_params_mirror!(
            NormParams,
            [NORMALIZE_GROUPS],
            [groups, channels_per_group, spatial, groups_per_sample, eps]
        );
    }
}
