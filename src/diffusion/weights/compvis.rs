//! The name map from an original CompVis single-file checkpoint (e.g. v1-5-pruned-emaonly) to
//! diffusers' per-component parameter names.
//!
//! CompVis numbers the U-Net's layers flatly (`input_blocks.N.M`, `middle_block.N`,
//! `output_blocks.N.M`) where diffusers nests them (`down_blocks.B.resnets.L`); the VAE's decoder
//! levels run in the opposite order; the text encoder is transformers' CLIPTextModel under
//! `cond_stage_model.transformer.`.

use super::Component;
use crate::nn::{join_key, Route};

/// Top-level keys of the latent-diffusion wrapper that are the training noise schedule, not
/// weights (the scheduler config carries the schedule).
const SCHEDULE_BUFFERS: &[&str] = &[
    "alphas_cumprod",
    "alphas_cumprod_prev",
    "betas",
    "log_one_minus_alphas_cumprod",
    "posterior_log_variance_clipped",
    "posterior_mean_coef1",
    "posterior_mean_coef2",
    "posterior_variance",
    "sqrt_alphas_cumprod",
    "sqrt_one_minus_alphas_cumprod",
    "sqrt_recip_alphas_cumprod",
    "sqrt_recipm1_alphas_cumprod",
];

/// The key prefix of each component in a CompVis checkpoint.
pub(crate) const COMPONENT_PREFIXES: [(Component, &str); 3] =
    [(Component::Unet, UNET_PREFIX), (Component::Vae, VAE_PREFIX), (Component::TextEncoder, TEXT_ENCODER_PREFIX)];
const UNET_PREFIX: &str = "model.diffusion_model.";
const VAE_PREFIX: &str = "first_stage_model.";
const TEXT_ENCODER_PREFIX: &str = "cond_stage_model.transformer.";

/// What the map needs from the configs: the flat U-Net numbering repeats every
/// `layers_per_block + 1` entries, and the decoder's level order is reversed over `vae_levels`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CheckpointLayout {
    /// The U-Net's `layers_per_block`.
    pub unet_layers_per_block: usize,
    /// The VAE's number of levels (`block_out_channels.len()`).
    pub vae_levels: usize,
}

/// Routes one CompVis key to its component and diffusers name.
pub(crate) fn route(key: &str, shape: &[usize], layout: CheckpointLayout) -> Route<(Component, String)> {
    if SCHEDULE_BUFFERS.contains(&key) || key.starts_with("model_ema.") {
        // EMA copies in full checkpoints; the emaonly ones already hold EMA weights in place.
        return Route::Skip;
    }
    let keep = |component, name: String, shape: Vec<usize>| Route::Keep { to: (component, name), shape };
    if let Some(rest) = key.strip_prefix(UNET_PREFIX) {
        return match unet_name(rest, layout.unet_layers_per_block) {
            Some(name) => keep(Component::Unet, name, shape.to_vec()),
            None => Route::Unknown,
        };
    }
    if let Some(rest) = key.strip_prefix(VAE_PREFIX) {
        return match vae_name(rest, layout.vae_levels) {
            Some((name, true)) => keep(Component::Vae, name, conv1x1_as_linear(shape)),
            Some((name, false)) => keep(Component::Vae, name, shape.to_vec()),
            None => Route::Unknown,
        };
    }
    if let Some(rest) = key.strip_prefix(TEXT_ENCODER_PREFIX) {
        let name = rest.strip_prefix("text_model.").unwrap_or(rest);
        return if name == super::POSITION_IDS {
            Route::Skip
        } else {
            keep(Component::TextEncoder, name.to_string(), shape.to_vec())
        };
    }
    Route::Unknown
}

/// `[C_out, C_in, 1, 1]` → `[C_out, C_in]`: the VAE attention's 1×1 convolutions become the
/// linear layers diffusers uses (same data, row-major).
fn conv1x1_as_linear(shape: &[usize]) -> Vec<usize> {
    match shape {
        [out, inp, 1, 1] => vec![*out, *inp],
        _ => shape.to_vec(),
    }
}

/// Splits `"N.rest"` into `(N, "rest")`.
fn index(key: &str) -> Option<(usize, &str)> {
    let (n, rest) = key.split_once('.')?;
    Some((n.parse().ok()?, rest))
}

/// Replaces the first match of `pairs` at the start of `rest`.
fn rename_prefix(rest: &str, pairs: &[(&str, &str)]) -> Option<String> {
    pairs.iter().find_map(|(from, to)| rest.strip_prefix(from).map(|tail| format!("{to}{tail}")))
}

/// CompVis `ResBlock` inner names → diffusers `ResnetBlock2D`.
fn unet_resnet(rest: &str) -> Option<String> {
    rename_prefix(
        rest,
        &[
            ("in_layers.0.", "norm1."),
            ("in_layers.2.", "conv1."),
            ("emb_layers.1.", "time_emb_proj."),
            ("out_layers.0.", "norm2."),
            ("out_layers.3.", "conv2."),
            ("skip_connection.", "conv_shortcut."),
        ],
    )
}

/// A U-Net key without the `model.diffusion_model.` prefix → its diffusers name. Attention layers
/// (`SpatialTransformer`) already use diffusers' inner names.
fn unet_name(key: &str, layers_per_block: usize) -> Option<String> {
    let fixed = [
        ("time_embed.0.", "time_embedding.linear_1."),
        ("time_embed.2.", "time_embedding.linear_2."),
        ("input_blocks.0.0.", "conv_in."),
        ("out.0.", "conv_norm_out."),
        ("out.2.", "conv_out."),
    ];
    if let Some(name) = rename_prefix(key, &fixed) {
        return Some(name);
    }
    let per_level = layers_per_block + 1;
    if let Some(rest) = key.strip_prefix("input_blocks.") {
        let (i, rest) = index(rest)?;
        let (j, rest) = index(rest)?;
        let (block, layer) = (i.checked_sub(1)? / per_level, (i.checked_sub(1)?) % per_level);
        return match (j, layer == layers_per_block) {
            (0, false) => Some(format!("down_blocks.{block}.resnets.{layer}.{}", unet_resnet(rest)?)),
            (0, true) => rest.strip_prefix("op.").map(|p| format!("down_blocks.{block}.downsamplers.0.conv.{p}")),
            (1, false) => Some(format!("down_blocks.{block}.attentions.{layer}.{rest}")),
            _ => None,
        };
    }
    if let Some(rest) = key.strip_prefix("middle_block.") {
        let (i, rest) = index(rest)?;
        return match i {
            0 => Some(format!("mid_block.resnets.0.{}", unet_resnet(rest)?)),
            1 => Some(format!("mid_block.attentions.0.{rest}")),
            2 => Some(format!("mid_block.resnets.1.{}", unet_resnet(rest)?)),
            _ => None,
        };
    }
    if let Some(rest) = key.strip_prefix("output_blocks.") {
        let (i, rest) = index(rest)?;
        let (j, rest) = index(rest)?;
        let (block, layer) = (i / per_level, i % per_level);
        return match j {
            0 => Some(format!("up_blocks.{block}.resnets.{layer}.{}", unet_resnet(rest)?)),
            // The upsampler follows the ResNet directly in blocks without attention.
            1 | 2 if rest.starts_with("conv.") => Some(format!("up_blocks.{block}.upsamplers.0.{rest}")),
            1 => Some(format!("up_blocks.{block}.attentions.{layer}.{rest}")),
            _ => None,
        };
    }
    None
}

/// CompVis VAE `ResnetBlock` inner names → diffusers `ResnetBlock2D`.
fn vae_resnet(rest: &str) -> Option<String> {
    rename_prefix(
        rest,
        &[
            ("norm1.", "norm1."),
            ("conv1.", "conv1."),
            ("norm2.", "norm2."),
            ("conv2.", "conv2."),
            ("nin_shortcut.", "conv_shortcut."),
        ],
    )
}

/// A VAE key without the `first_stage_model.` prefix → its diffusers name, and whether it is a
/// mid-block attention weight stored as a 1×1 convolution.
fn vae_name(key: &str, levels: usize) -> Option<(String, bool)> {
    if let Some(name) = rename_prefix(key, &[("quant_conv.", "quant_conv."), ("post_quant_conv.", "post_quant_conv.")])
    {
        return Some((name, false));
    }
    let (side, rest) = key.split_once('.')?;
    if side != "encoder" && side != "decoder" {
        return None;
    }
    let plain = |name: String| Some((join_key(side, &name), false));
    if let Some(name) =
        rename_prefix(rest, &[("conv_in.", "conv_in."), ("conv_out.", "conv_out."), ("norm_out.", "conv_norm_out.")])
    {
        return plain(name);
    }
    if let Some(tail) = rest.strip_prefix("mid.block_1.") {
        return plain(format!("mid_block.resnets.0.{}", vae_resnet(tail)?));
    }
    if let Some(tail) = rest.strip_prefix("mid.block_2.") {
        return plain(format!("mid_block.resnets.1.{}", vae_resnet(tail)?));
    }
    if let Some(tail) = rest.strip_prefix("mid.attn_1.") {
        let name = rename_prefix(
            tail,
            &[("norm.", "group_norm."), ("q.", "to_q."), ("k.", "to_k."), ("v.", "to_v."), ("proj_out.", "to_out.0.")],
        )?;
        let is_projection = !tail.starts_with("norm.") && tail.ends_with(".weight");
        return Some((format!("{side}.mid_block.attentions.0.{name}"), is_projection));
    }
    let (level_word, resample, block_word) = if side == "encoder" {
        ("down.", "downsample.conv.", "down_blocks")
    } else {
        ("up.", "upsample.conv.", "up_blocks")
    };
    let (level, tail) = index(rest.strip_prefix(level_word)?)?;
    if level >= levels {
        return None;
    }
    // The decoder's CompVis levels count from the highest resolution, diffusers' from the lowest.
    let block = if side == "encoder" { level } else { levels - 1 - level };
    if let Some(p) = tail.strip_prefix(resample) {
        let sampler = if side == "encoder" { "downsamplers" } else { "upsamplers" };
        return plain(format!("{block_word}.{block}.{sampler}.0.conv.{p}"));
    }
    let (layer, inner) = index(tail.strip_prefix("block.")?)?;
    plain(format!("{block_word}.{block}.resnets.{layer}.{}", vae_resnet(inner)?))
}
