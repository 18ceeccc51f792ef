//! Attention-map editing on the GPU, one kernel pass per edited call: prompt-to-prompt's cross
//! replacement with reweighting and self-attention injection, Directed Diffusion, and LocalBlend's
//! map sums and latent blend. The arguments are in [`super::edit_args`], the plain-Rust twins in
//! [`crate::reference::attention_edit`].

use super::edit_args::{BlendDims, CrossEdit, ProbsDims};
use super::params::Params;
use crate::gpu::{Grid, Kernel, Shader};
use crate::{DType, Error, Result, Tensor};

const EDIT_CROSS: Kernel = Kernel::new(Shader::AttentionEdit, "edit_cross");
const INJECT_SELF: Kernel = Kernel::new(Shader::AttentionEdit, "inject_self");
const BLEND_ACCUMULATE: Kernel = Kernel::new(Shader::AttentionEdit, "blend_accumulate");
const LOCAL_BLEND: Kernel = Kernel::new(Shader::AttentionEdit, "local_blend");

/// The dims of probabilities [B, H, Lq, Lk] with at least one row after `cond_start`.
pub fn probs_dims(op: &'static str, probs: &Tensor, cond_start: usize) -> Result<ProbsDims> {
    probs.expect_dtype(op, DType::F32)?;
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
    let mut params = Params::new()
        .counts(&[dims.batch, dims.heads, dims.lq, lk, cond_start])?
        .counts(&[edit.mapper.is_some() as usize, edit.directed.is_some() as usize])?;
    params = match &edit.directed {
        Some(d) => {
            if d.map_width == 0 || dims.lq % d.map_width != 0 {
                return Err(Error::InvalidArgument {
                    op: OP,
                    why: format!("a map width of {} does not divide Lq = {}", d.map_width, dims.lq),
                });
            }
            expect_len(OP, d.gauss, (d.cells.height * d.cells.width).max(1), "the Gaussian over the box")?;
            let c = d.cells;
            params.counts(&[d.map_width, c.top, c.left, c.height, c.width])?.float(d.strength).float(d.weaken)
        }
        None => params.counts(&[1, 0, 0, 0, 0])?.float(1.0).float(1.0),
    };
    let out = Tensor::empty(probs.gpu(), probs.dims(), DType::F32)?;
    // Tables an edit does not use are bound but never read: the token table stands in for them.
    let mapper = edit.mapper.unwrap_or(edit.tokens);
    let gauss = edit.directed.as_ref().map_or(edit.tokens, |d| d.gauss);
    let bindings =
        [(1, out.buffer()), (2, probs.buffer()), (3, mapper.buffer()), (4, edit.tokens.buffer()), (5, gauss.buffer())];
    probs.gpu().dispatch(EDIT_CROSS, &[], params.words(), &bindings, Grid::covering(dims.numel() as u64, 256))?;
    Ok(out)
}

/// Self-attention probabilities [B, H, Lq, Lk] whose target rows are copies of the source row.
pub fn inject_self(probs: &Tensor, cond_start: usize) -> Result<Tensor> {
    let dims = probs_dims("inject_self", probs, cond_start)?;
    let out = Tensor::empty(probs.gpu(), probs.dims(), DType::F32)?;
    let params = Params::new().counts(&[dims.batch, dims.heads * dims.lq * dims.lk, cond_start])?;
    let bindings = [(1, out.buffer()), (2, probs.buffer())];
    probs.gpu().dispatch(INJECT_SELF, &[], params.words(), &bindings, Grid::covering(dims.numel() as u64, 256))?;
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
    let out = Tensor::empty(probs.gpu(), sums.dims(), DType::F32)?;
    let params = Params::new().counts(&[dims.batch, dims.heads, dims.lq, dims.lk, cond_start])?;
    let bindings = [(1, out.buffer()), (2, probs.buffer()), (4, weights.buffer()), (6, sums.buffer())];
    probs.gpu().dispatch(
        BLEND_ACCUMULATE,
        &[],
        params.words(),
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
    latents.expect_dtype(OP, DType::F32)?;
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
    let out = Tensor::empty(latents.gpu(), latents.dims(), DType::F32)?;
    let params = Params::new()
        .counts(&[dims.prompts, dims.channels, dims.latent.0, dims.latent.1, map.0, map.1])?
        .float(threshold);
    let bindings = [(1, out.buffer()), (6, sums.buffer()), (7, latents.buffer())];
    latents.gpu().dispatch(
        LOCAL_BLEND,
        &[],
        params.words(),
        &bindings,
        Grid::Dims([u32::try_from(dims.prompts).unwrap_or(u32::MAX), 1, 1]),
    )?;
    Ok(out)
}
