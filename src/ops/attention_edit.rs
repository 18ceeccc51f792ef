//! Attention-map editing on the GPU, one kernel pass per edited call: prompt-to-prompt's cross
//! replacement with reweighting and self-attention injection, Directed Diffusion, and LocalBlend's
//! map sums and latent blend. The arguments are in [`super::edit_args`], the plain-Rust twins in
//! [`crate::reference::attention_edit`].

use bytemuck::{Pod, Zeroable};

use super::edit_args::{BlendDims, CrossEdit, ProbsDims};
use super::params::count;
use crate::gpu::{Grid, Kernel, Shader};
use crate::{Error, Result, Tensor};

const EDIT_CROSS: Kernel = Kernel::new(Shader::AttentionEdit, "edit_cross");
const INJECT_SELF: Kernel = Kernel::new(Shader::AttentionEdit, "inject_self");
const BLEND_ACCUMULATE: Kernel = Kernel::new(Shader::AttentionEdit, "blend_accumulate");
const LOCAL_BLEND: Kernel = Kernel::new(Shader::AttentionEdit, "local_blend");

/// Probabilities' dims and source row as the kernels read them, mirrored by `Probs` in
/// attention_edit.wgsl; `blend_accumulate`'s parameters.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Probs {
    batch: u32,
    heads: u32,
    lq: u32,
    lk: u32,
    cond_start: u32,
}

impl Probs {
    fn new(dims: &ProbsDims) -> Result<Self> {
        Ok(Self {
            batch: count(dims.batch)?,
            heads: count(dims.heads)?,
            lq: count(dims.lq)?,
            lk: count(dims.lk)?,
            cond_start: count(dims.cond_start)?,
        })
    }
}

/// `edit_cross`'s parameters, mirrored by `CrossParams` in attention_edit.wgsl: `mix` and
/// `directed` are 1 where the edit has a mapper or a Directed Diffusion box, else 0.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct CrossParams {
    probs: Probs,
    mix: u32,
    directed: u32,
    map_width: u32,
    top: u32,
    left: u32,
    height: u32,
    width: u32,
    strength: f32,
    weaken: f32,
}

/// `inject_self`'s parameters, mirrored by `InjectParams` in attention_edit.wgsl: `plane` is the
/// elements of one batch row, H·Lq·Lk.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct InjectParams {
    batch: u32,
    plane: u32,
    cond_start: u32,
}

/// `local_blend`'s parameters, mirrored by `LocalBlendParams` in attention_edit.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct LocalBlendParams {
    prompts: u32,
    channels: u32,
    height: u32,
    width: u32,
    map_height: u32,
    map_width: u32,
    threshold: f32,
}

/// attention_edit.wgsl's buffer bindings.
mod slot {
    pub(super) const DST: u32 = 1;
    pub(super) const PROBS: u32 = 2;
    pub(super) const MAPPER: u32 = 3;
    pub(super) const TOKENS: u32 = 4;
    pub(super) const GAUSS: u32 = 5;
    pub(super) const SUMS: u32 = 6;
    pub(super) const LATENTS: u32 = 7;
}

/// The dims of probabilities [B, H, Lq, Lk] with at least one row after `cond_start`.
pub fn probs_dims(op: &'static str, probs: &Tensor, cond_start: usize) -> Result<ProbsDims> {
    probs.expect_float(op)?;
    match *probs.dims() {
        [batch, heads, lq, lk] if cond_start < batch => Ok(ProbsDims { batch, heads, lq, lk, cond_start }),
        _ => Err(Error::InvalidArgument {
            op,
            why: format!(
                "needs probabilities [B, H, Lq, Lk] with rows after the source row {cond_start}, got {}",
                probs.shape()
            ),
        }),
    }
}

/// Errors unless `table` holds exactly `want` elements (`what` names its layout).
fn expect_len(op: &'static str, table: &Tensor, want: usize, what: &str) -> Result<()> {
    if table.numel() == want {
        return Ok(());
    }
    Err(Error::InvalidArgument { op, why: format!("{what} must hold {want} values, got {}", table.shape()) })
}

/// The cross-attention probabilities [B, H, Lq, Lk] with their target rows (after `cond_start`)
/// rewritten by `edit`.
pub fn edit_cross(probs: &Tensor, cond_start: usize, edit: &CrossEdit<&Tensor>) -> Result<Tensor> {
    const OP: &str = "edit_cross";
    let dims = probs_dims(OP, probs, cond_start)?;
    let (targets, lk) = (dims.targets(), dims.lk);
    expect_len(OP, edit.tokens, targets * 3 * lk, "the token table [T, 3, Lk]")?;
    if let Some(mapper) = edit.mapper {
        expect_len(OP, mapper, targets * lk * lk, "the mapper [T, Lk, Lk]")?;
    }
    let undirected = CrossParams {
        probs: Probs::new(&dims)?,
        mix: edit.mapper.is_some() as u32,
        directed: 0,
        map_width: 1,
        top: 0,
        left: 0,
        height: 0,
        width: 0,
        strength: 1.0,
        weaken: 1.0,
    };
    let params = match &edit.directed {
        Some(d) => {
            if d.map_width == 0 || dims.lq % d.map_width != 0 {
                return Err(Error::InvalidArgument {
                    op: OP,
                    why: format!("a map width of {} does not divide Lq = {}", d.map_width, dims.lq),
                });
            }
            expect_len(OP, d.gauss, (d.cells.height * d.cells.width).max(1), "the Gaussian over the box")?;
            let c = d.cells;
            CrossParams {
                directed: 1,
                map_width: count(d.map_width)?,
                top: count(c.top)?,
                left: count(c.left)?,
                height: count(c.height)?,
                width: count(c.width)?,
                strength: d.strength,
                weaken: d.weaken,
                ..undirected
            }
        }
        None => undirected,
    };
    let dtype = probs.dtype();
    let out = Tensor::empty(probs.gpu(), probs.dims(), dtype)?;
    // Tables an edit does not use are bound but never read: the token table stands in for them.
    // The tables are small, so they meet the probabilities at their precision.
    let tokens = edit.tokens.to_dtype(dtype)?;
    let mapper = edit.mapper.map(|m| m.to_dtype(dtype)).transpose()?.unwrap_or_else(|| tokens.clone());
    let gauss = edit.directed.as_ref().map(|d| d.gauss.to_dtype(dtype)).transpose()?.unwrap_or_else(|| tokens.clone());
    let bindings = [
        (slot::DST, out.buffer()),
        (slot::PROBS, probs.buffer()),
        (slot::MAPPER, mapper.buffer()),
        (slot::TOKENS, tokens.buffer()),
        (slot::GAUSS, gauss.buffer()),
    ];
    probs.gpu().dispatch(EDIT_CROSS.at(dtype), &[], &params, &bindings, Grid::covering(dims.numel() as u64, 256))?;
    Ok(out)
}

/// Self-attention probabilities [B, H, Lq, Lk] whose target rows are copies of the source row.
pub fn inject_self(probs: &Tensor, cond_start: usize) -> Result<Tensor> {
    let dims = probs_dims("inject_self", probs, cond_start)?;
    let out = Tensor::empty(probs.gpu(), probs.dims(), probs.dtype())?;
    let params = InjectParams {
        batch: count(dims.batch)?,
        plane: count(dims.heads * dims.lq * dims.lk)?,
        cond_start: count(cond_start)?,
    };
    let bindings = [(slot::DST, out.buffer()), (slot::PROBS, probs.buffer())];
    probs.gpu().dispatch(
        INJECT_SELF.at(probs.dtype()),
        &[],
        &params,
        &bindings,
        Grid::covering(dims.numel() as u64, 256),
    )?;
    Ok(out)
}

/// LocalBlend's running sums [P, Lq] (P = B − cond_start conditional prompts) plus this call's
/// Σ_heads Σ_n weights[p, n] · probs[cond_start + p, h, q, n]; `weights` is [P, Lk].
pub fn blend_accumulate(sums: &Tensor, probs: &Tensor, cond_start: usize, weights: &Tensor) -> Result<Tensor> {
    const OP: &str = "blend_accumulate";
    let dims = probs_dims(OP, probs, cond_start)?;
    let prompts = dims.batch - cond_start;
    expect_len(OP, weights, prompts * dims.lk, "the token weights [P, Lk]")?;
    expect_len(OP, sums, prompts * dims.lq, "the running sums [P, Lq]")?;
    let dtype = probs.dtype();
    let (weights, sums) = (weights.to_dtype(dtype)?, sums.to_dtype(dtype)?);
    let out = Tensor::empty(probs.gpu(), sums.dims(), dtype)?;
    let params = Probs::new(&dims)?;
    let bindings = [
        (slot::DST, out.buffer()),
        (slot::PROBS, probs.buffer()),
        (slot::TOKENS, weights.buffer()),
        (slot::SUMS, sums.buffer()),
    ];
    probs.gpu().dispatch(
        BLEND_ACCUMULATE.at(dtype),
        &[],
        &params,
        &bindings,
        Grid::covering((prompts * dims.lq) as u64, 256),
    )?;
    Ok(out)
}

/// LocalBlend's latent blend: latents [P, C, H, W] (source first) and the summed maps [P, h, w]
/// give latents whose targets are x_src + mask · (x_t − x_src), the mask being the union of the
/// source's and the target's pooled / max(pooled) > `threshold`.
pub fn local_blend(latents: &Tensor, sums: &Tensor, map: (usize, usize), threshold: f32) -> Result<Tensor> {
    const OP: &str = "local_blend";
    let dtype = latents.expect_float(OP)?;
    let dims = match *latents.dims() {
        [prompts, channels, h, w] if prompts > 0 && h > 0 && w > 0 => {
            BlendDims { prompts, channels, latent: (h, w), map }
        }
        _ => {
            return Err(Error::InvalidArgument {
                op: OP,
                why: format!("needs non-empty latents [P, C, H, W], got {}", latents.shape()),
            })
        }
    };
    if map.0 == 0 || map.1 == 0 {
        return Err(Error::InvalidArgument { op: OP, why: format!("the maps must be non-empty, got {map:?}") });
    }
    expect_len(OP, sums, dims.prompts * map.0 * map.1, "the summed maps [P, h, w]")?;
    let sums = sums.to_dtype(dtype)?;
    let out = Tensor::empty(latents.gpu(), latents.dims(), dtype)?;
    let params = LocalBlendParams {
        prompts: count(dims.prompts)?,
        channels: count(dims.channels)?,
        height: count(dims.latent.0)?,
        width: count(dims.latent.1)?,
        map_height: count(map.0)?,
        map_width: count(map.1)?,
        threshold,
    };
    let bindings = [(slot::DST, out.buffer()), (slot::SUMS, sums.buffer()), (slot::LATENTS, latents.buffer())];
    latents.gpu().dispatch(
        LOCAL_BLEND.at(dtype),
        &[],
        &params,
        &bindings,
        Grid::Dims([u32::try_from(dims.prompts).unwrap_or(u32::MAX), 1, 1]),
    )?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ops::shader_layout::assert_params_mirror;

    #[test]
    fn params_mirror_the_shader() {
        assert_params_mirror!(
            CrossParams,
            [EDIT_CROSS],
            [probs, mix, directed, map_width, top, left, height, width, strength, weaken]
        );
        assert_params_mirror!(InjectParams, [INJECT_SELF], [batch, plane, cond_start]);
        assert_params_mirror!(Probs, [BLEND_ACCUMULATE], [batch, heads, lq, lk, cond_start]);
        assert_params_mirror!(
            LocalBlendParams,
            [LOCAL_BLEND],
            [prompts, channels, height, width, map_height, map_width, threshold]
        );
    }
}
