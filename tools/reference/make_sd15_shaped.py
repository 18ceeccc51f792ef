"""Build a randomly initialised Stable Diffusion folder with SD-1.5's shapes.

Every size is SD-1.5's (U-Net 320-640-1280-1280 with 8 heads and a 768-wide
context, the 49,408-token CLIP text encoder, the 128-512 VAE), the weights are
PyTorch's default initialisation from a fixed seed, saved in float16 as the hub's
fp16 folders are. It lets `lfvoid generate`, `invert` and `edit` run the model
the paper uses where its weights cannot be downloaded, and times diffusers' own
U-Net call on the same shapes for comparison.

Usage: make_sd15_shaped.py OUT_DIR --tokenizer TOKENIZER_DIR [--time PIXELS] [--threads N]
"""

import argparse
import shutil
import time
from pathlib import Path

import torch
from diffusers import AutoencoderKL, DDIMScheduler, StableDiffusionPipeline, UNet2DConditionModel
from transformers import CLIPTextConfig, CLIPTextModel, CLIPTokenizer

TOKENIZER_FILES = ["vocab.json", "merges.txt", "tokenizer_config.json", "special_tokens_map.json"]


def sd15_unet():
    return UNet2DConditionModel(
        sample_size=64,
        in_channels=4,
        out_channels=4,
        block_out_channels=(320, 640, 1280, 1280),
        layers_per_block=2,
        cross_attention_dim=768,
        attention_head_dim=8,
        down_block_types=("CrossAttnDownBlock2D",) * 3 + ("DownBlock2D",),
        up_block_types=("UpBlock2D",) + ("CrossAttnUpBlock2D",) * 3,
    )


def sd15_vae():
    return AutoencoderKL(
        in_channels=3,
        out_channels=3,
        latent_channels=4,
        block_out_channels=(128, 256, 512, 512),
        layers_per_block=2,
        down_block_types=("DownEncoderBlock2D",) * 4,
        up_block_types=("UpDecoderBlock2D",) * 4,
        sample_size=512,
    )


def sd15_text_encoder():
    return CLIPTextModel(
        CLIPTextConfig(
            vocab_size=49408,
            hidden_size=768,
            intermediate_size=3072,
            num_hidden_layers=12,
            num_attention_heads=12,
            max_position_embeddings=77,
            hidden_act="quick_gelu",
            projection_dim=768,
        )
    )


def sd15_scheduler():
    return DDIMScheduler(
        beta_start=0.00085,
        beta_end=0.012,
        beta_schedule="scaled_linear",
        num_train_timesteps=1000,
        clip_sample=False,
        set_alpha_to_one=False,
        steps_offset=1,
    )


def time_unet_cfg(unet, pixels, repeats=3):
    """Seconds of one classifier-free-guided U-Net call (batch 2) at `pixels`, best of `repeats`."""
    latents = torch.randn(2, 4, pixels // 8, pixels // 8)
    context = torch.randn(2, 77, 768)
    t = torch.tensor([500, 500])
    best = float("inf")
    with torch.no_grad():
        for _ in range(repeats):
            start = time.perf_counter()
            unet(latents, t, encoder_hidden_states=context)
            best = min(best, time.perf_counter() - start)
    return best


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out_dir", type=Path)
    parser.add_argument("--tokenizer", type=Path, required=True, help="a folder with CLIP's vocab.json and merges.txt")
    parser.add_argument("--time", type=int, default=0, help="also time diffusers' CFG U-Net call at this size")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.manual_seed(0)
    torch.set_num_threads(args.threads)
    unet, vae, text_encoder = sd15_unet(), sd15_vae(), sd15_text_encoder()
    if args.time:
        seconds = time_unet_cfg(unet, args.time)
        print(f"diffusers U-Net CFG call at {args.time} px, {args.threads} threads: {seconds:.2f} s")
    tokenizer_dir = args.out_dir.with_name(args.out_dir.name + ".tokenizer")
    tokenizer_dir.mkdir(parents=True, exist_ok=True)
    for name in TOKENIZER_FILES:
        shutil.copy(args.tokenizer / name, tokenizer_dir / name)
    pipe = StableDiffusionPipeline(
        unet=unet.half(),
        vae=vae.half(),
        text_encoder=text_encoder.half(),
        tokenizer=CLIPTokenizer.from_pretrained(tokenizer_dir),
        scheduler=sd15_scheduler(),
        safety_checker=None,
        feature_extractor=None,
        requires_safety_checker=False,
    )
    pipe.save_pretrained(args.out_dir, safe_serialization=True)
    shutil.rmtree(tokenizer_dir)
    print(f"wrote {args.out_dir}")


if __name__ == "__main__":
    main()
