"""The tiny Stable Diffusion 1.x configurations the fixtures are built from.

Both keep every SD 1.x code path (cross-attention down/up blocks, plain
down/up blocks, the cross-attention mid block, GEGLU transformer blocks, a
4-level VAE with mid-block attention, so latents are 1/8 of the image size)
and differ in depth, group count, head count and widths. tiny-b also uses a
per-block attention_head_dim list, linear projections and float16 storage,
and a non-square image.
"""

SCHEDULER = {
    "beta_start": 0.00085,
    "beta_end": 0.012,
    "beta_schedule": "scaled_linear",
    "num_train_timesteps": 1000,
    "clip_sample": False,
    "set_alpha_to_one": False,
    "steps_offset": 1,
    "prediction_type": "epsilon",
    "timestep_spacing": "leading",
}

def text_encoder(hidden_size, layers, heads):
    """A CLIP text-encoder config with the real 49,408-token vocabulary and 77 positions."""
    return {
        "vocab_size": 49408,
        "hidden_size": hidden_size,
        "intermediate_size": 2 * hidden_size,
        "num_hidden_layers": layers,
        "num_attention_heads": heads,
        "max_position_embeddings": 77,
        "hidden_act": "quick_gelu",
        "layer_norm_eps": 1e-5,
        "projection_dim": hidden_size,
        "bos_token_id": 49406,
        "eos_token_id": 49407,
        "pad_token_id": 49407,
    }


def vae(block_out_channels, layers_per_block, norm_num_groups):
    """An AutoencoderKL config with SD 1.x's four levels (latents are 1/8 of the image)."""
    return {
        "in_channels": 3,
        "out_channels": 3,
        "latent_channels": 4,
        "block_out_channels": block_out_channels,
        "layers_per_block": layers_per_block,
        "down_block_types": ["DownEncoderBlock2D"] * 4,
        "up_block_types": ["UpDecoderBlock2D"] * 4,
        "norm_num_groups": norm_num_groups,
        "sample_size": 64,
        "scaling_factor": 0.18215,
    }


def unet(block_out_channels, layers_per_block, attention_head_dim, cross_attention_dim, norm_num_groups, use_linear_projection):
    """A UNet2DConditionModel config: cross-attention levels first, one plain level last, as in SD 1.x."""
    levels = len(block_out_channels)
    return {
        "sample_size": 8,
        "in_channels": 4,
        "out_channels": 4,
        "block_out_channels": block_out_channels,
        "layers_per_block": layers_per_block,
        "down_block_types": ["CrossAttnDownBlock2D"] * (levels - 1) + ["DownBlock2D"],
        "up_block_types": ["UpBlock2D"] + ["CrossAttnUpBlock2D"] * (levels - 1),
        "attention_head_dim": attention_head_dim,
        "cross_attention_dim": cross_attention_dim,
        "norm_num_groups": norm_num_groups,
        "use_linear_projection": use_linear_projection,
    }


CONFIGS = {
    "tiny-a": {
        "seed": 1001,
        "dtype": "float32",
        "image_size": {"height": 64, "width": 64},
        "text_encoder": text_encoder(hidden_size=16, layers=2, heads=2),
        "unet": unet([24, 48], 1, attention_head_dim=2, cross_attention_dim=16, norm_num_groups=8, use_linear_projection=False),
        "vae": vae([8, 16, 16, 16], layers_per_block=1, norm_num_groups=4),
    },
    "tiny-b": {
        "seed": 2002,
        "dtype": "float16",
        "image_size": {"height": 64, "width": 96},
        "text_encoder": text_encoder(hidden_size=24, layers=3, heads=3),
        "unet": unet([32, 48, 48], 2, attention_head_dim=[2, 4, 4], cross_attention_dim=24, norm_num_groups=16, use_linear_projection=True),
        "vae": vae([16, 16, 32, 32], layers_per_block=2, norm_num_groups=8),
    },
}


def config(name):
    """The named configuration, or a clear error listing the known names."""
    if name not in CONFIGS:
        raise SystemExit(f"unknown tiny config {name!r}: choose one of {', '.join(CONFIGS)}")
    return CONFIGS[name]
