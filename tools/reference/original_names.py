"""Names of diffusers SD 1.x weights in the original CompVis (LDM) single-file layout.

A CompVis checkpoint holds the U-Net under `model.diffusion_model.`, the VAE
under `first_stage_model.` and the CLIP text encoder under
`cond_stage_model.transformer.text_model.`. The U-Net numbers its blocks
sequentially (input_blocks: conv_in, then per level the resnet/attention
pairs and a downsampler; output_blocks: per level layers_per_block + 1
resnet/attention pairs, the last one also holding the upsampler); the VAE
numbers its decoder levels in the opposite order to diffusers. The tables
below are derived from the folder's configs, so they hold for any SD 1.x
shape, not only the standard one.
"""

UNET_PREFIX = "model.diffusion_model."
VAE_PREFIX = "first_stage_model."
TEXT_PREFIX = "cond_stage_model.transformer.text_model."

# Inside a U-Net resnet block: diffusers name -> LDM ResBlock name.
UNET_RESNET_PARTS = {
    "norm1.": "in_layers.0.",
    "conv1.": "in_layers.2.",
    "time_emb_proj.": "emb_layers.1.",
    "norm2.": "out_layers.0.",
    "conv2.": "out_layers.3.",
    "conv_shortcut.": "skip_connection.",
}

# Inside a VAE resnet block and the VAE mid-block attention.
VAE_RESNET_PARTS = {"conv_shortcut.": "nin_shortcut."}
VAE_ATTENTION_PARTS = {"group_norm.": "norm.", "to_q.": "q.", "to_k.": "k.", "to_v.": "v.", "to_out.0.": "proj_out."}
# These VAE attention weights are 1x1 convolutions [C, C, 1, 1] in the original layout, Linear [C, C] in diffusers.
VAE_ATTENTION_CONV_WEIGHTS = ("q.weight", "k.weight", "v.weight", "proj_out.weight")


def unet_blocks(config):
    """(diffusers prefix, LDM prefix, inner renames) for every U-Net block."""
    layers = config["layers_per_block"]
    if not isinstance(layers, int):
        raise SystemExit("unet config: layers_per_block must be one int for an SD 1.x single file")
    levels = len(config["block_out_channels"])
    blocks = [
        ("time_embedding.linear_1.", "time_embed.0.", {}),
        ("time_embedding.linear_2.", "time_embed.2.", {}),
        ("conv_in.", "input_blocks.0.0.", {}),
        ("conv_norm_out.", "out.0.", {}),
        ("conv_out.", "out.2.", {}),
        ("mid_block.resnets.0.", "middle_block.0.", UNET_RESNET_PARTS),
        ("mid_block.attentions.0.", "middle_block.1.", {}),
        ("mid_block.resnets.1.", "middle_block.2.", UNET_RESNET_PARTS),
    ]
    for level, kind in enumerate(config["down_block_types"]):
        for layer in range(layers):
            index = 1 + level * (layers + 1) + layer
            blocks.append((f"down_blocks.{level}.resnets.{layer}.", f"input_blocks.{index}.0.", UNET_RESNET_PARTS))
            if kind == "CrossAttnDownBlock2D":
                blocks.append((f"down_blocks.{level}.attentions.{layer}.", f"input_blocks.{index}.1.", {}))
        if level < levels - 1:
            index = (level + 1) * (layers + 1)
            blocks.append((f"down_blocks.{level}.downsamplers.0.conv.", f"input_blocks.{index}.0.op.", {}))
    for level, kind in enumerate(config["up_block_types"]):
        has_attention = kind == "CrossAttnUpBlock2D"
        for layer in range(layers + 1):
            index = level * (layers + 1) + layer
            blocks.append((f"up_blocks.{level}.resnets.{layer}.", f"output_blocks.{index}.0.", UNET_RESNET_PARTS))
            if has_attention:
                blocks.append((f"up_blocks.{level}.attentions.{layer}.", f"output_blocks.{index}.1.", {}))
        if level < levels - 1:
            index = level * (layers + 1) + layers
            blocks.append((f"up_blocks.{level}.upsamplers.0.", f"output_blocks.{index}.{2 if has_attention else 1}.", {}))
    return blocks


def vae_blocks(config):
    """(diffusers prefix, LDM prefix, inner renames) for every VAE block."""
    levels = len(config["block_out_channels"])
    layers = config["layers_per_block"]
    blocks = [("quant_conv.", "quant_conv.", {}), ("post_quant_conv.", "post_quant_conv.", {})]
    for coder in ("encoder", "decoder"):
        blocks += [
            (f"{coder}.conv_in.", f"{coder}.conv_in.", {}),
            (f"{coder}.conv_out.", f"{coder}.conv_out.", {}),
            (f"{coder}.conv_norm_out.", f"{coder}.norm_out.", {}),
            (f"{coder}.mid_block.resnets.0.", f"{coder}.mid.block_1.", VAE_RESNET_PARTS),
            (f"{coder}.mid_block.attentions.0.", f"{coder}.mid.attn_1.", VAE_ATTENTION_PARTS),
            (f"{coder}.mid_block.resnets.1.", f"{coder}.mid.block_2.", VAE_RESNET_PARTS),
        ]
    for level in range(levels):
        for layer in range(layers):
            blocks.append((f"encoder.down_blocks.{level}.resnets.{layer}.", f"encoder.down.{level}.block.{layer}.", VAE_RESNET_PARTS))
        if level < levels - 1:
            blocks.append((f"encoder.down_blocks.{level}.downsamplers.0.", f"encoder.down.{level}.downsample.", {}))
        original_level = levels - 1 - level
        for layer in range(layers + 1):
            blocks.append((f"decoder.up_blocks.{level}.resnets.{layer}.", f"decoder.up.{original_level}.block.{layer}.", VAE_RESNET_PARTS))
        if level < levels - 1:
            blocks.append((f"decoder.up_blocks.{level}.upsamplers.0.", f"decoder.up.{original_level}.upsample.", {}))
    return blocks


def rename(key, blocks, component):
    """The original name of one diffusers key, by its (unique) block prefix."""
    matches = [(prefix, original, parts) for prefix, original, parts in blocks if key.startswith(prefix)]
    if len(matches) != 1:
        raise SystemExit(f"{component}: {key} matches {len(matches)} blocks of the original layout, expected 1")
    prefix, original, parts = matches[0]
    inner = key[len(prefix) :]
    for diffusers_part, original_part in parts.items():
        if inner.startswith(diffusers_part):
            inner = original_part + inner[len(diffusers_part) :]
            break
    return original + inner


def unet_name(key, config):
    """Original name of a U-Net weight."""
    return UNET_PREFIX + rename(key, unet_blocks(config), "unet")


def vae_name(key, config):
    """Original name of a VAE weight."""
    return VAE_PREFIX + rename(key, vae_blocks(config), "vae")


def text_name(key):
    """Original name of a CLIP text-encoder weight, whether or not the key carries `text_model.`."""
    return TEXT_PREFIX + key.removeprefix("text_model.")


def is_vae_attention_conv(original_name):
    """Whether an original VAE weight is a 1x1 conv whose diffusers twin is a Linear."""
    return original_name.startswith(VAE_PREFIX) and ".mid.attn_1." in original_name and original_name.endswith(VAE_ATTENTION_CONV_WEIGHTS)
