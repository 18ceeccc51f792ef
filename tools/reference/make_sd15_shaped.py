"""Build a randomly initialised Stable Diffusion folder with SD-1.5's shapes.

Every size is SD-1.5's (U-Net 320-640-1280-1280 with 8 heads and a 768-wide
context, the 49,408-token CLIP text encoder, the 128-512 VAE), the weights are
PyTorch's default initialisation from a fixed seed, saved in float16 as the hub's
fp16 folders are. It lets `lfvoid generate`, `invert` and `edit` run the model
the paper uses where its weights cannot be downloaded, and times diffusers' own
U-Net call on the same shapes for comparison, on the CPU or a CUDA device, in
float32 and/or float16.

Usage: make_sd15_shaped.py OUT_DIR --tokenizer TOKENIZER_DIR [--time PIXELS] [--threads N]
           [--device cpu|cuda] [--dtype f32 [f16]] [--repeats N] [--json FILE]
"""

import argparse
import json
import shutil
import statistics
import time
from pathlib import Path

import torch
from diffusers import AutoencoderKL, DDIMScheduler, StableDiffusionPipeline, UNet2DConditionModel
from transformers import CLIPTextConfig, CLIPTextModel, CLIPTokenizer

TOKENIZER_FILES = ["vocab.json", "merges.txt", "tokenizer_config.json", "special_tokens_map.json"]
DTYPES = {"f32": torch.float32, "f16": torch.float16}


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


def time_unet_cfg(unet, pixels, repeats=3, device=torch.device("cpu"), dtype=torch.float32):
    """Seconds of one classifier-free-guided U-Net call (batch 2) at `pixels` with `unet` already
    on `device` in `dtype`: {"mean", "best"} of `repeats` calls after one untimed call, the device
    synchronised before each clock reading."""
    generator = torch.Generator().manual_seed(1)
    latents = torch.randn(2, 4, pixels // 8, pixels // 8, generator=generator).to(device, dtype)
    context = torch.randn(2, 77, 768, generator=generator).to(device, dtype)
    t = torch.tensor([500, 500], device=device)

    def synchronize():
        if device.type == "cuda":
            torch.cuda.synchronize(device)

    times = []
    with torch.no_grad():
        unet(latents, t, encoder_hidden_states=context)
        for _ in range(repeats):
            synchronize()
            start = time.perf_counter()
            unet(latents, t, encoder_hidden_states=context)
            synchronize()
            times.append(time.perf_counter() - start)
    return {"mean": statistics.fmean(times), "best": min(times)}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out_dir", type=Path)
    parser.add_argument("--tokenizer", type=Path, required=True, help="a folder with CLIP's vocab.json and merges.txt")
    parser.add_argument("--time", type=int, default=0, help="also time diffusers' CFG U-Net call at this size")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--device", default="cpu", help="where --time runs: cpu (default), cuda, cuda:1, ...")
    parser.add_argument("--dtype", nargs="+", choices=DTYPES, default=["f32"], help="precisions --time runs in")
    parser.add_argument("--repeats", type=int, default=3, help="timed calls per precision")
    parser.add_argument("--json", type=Path, help="also write --time's figures to this file")
    args = parser.parse_args()
    torch.manual_seed(0)
    torch.set_num_threads(args.threads)
    unet, vae, text_encoder = sd15_unet(), sd15_vae(), sd15_text_encoder()
    if args.time:
        device = torch.device(args.device)
        where = torch.cuda.get_device_name(device) if device.type == "cuda" else f"{args.threads} threads"
        timings = {"torch": torch.__version__, "device": where, "pixels": args.time, "repeats": args.repeats,
                   "seconds": {}}
        for name in args.dtype:
            seconds = time_unet_cfg(unet.to(device, DTYPES[name]), args.time, args.repeats, device, DTYPES[name])
            timings["seconds"][name] = seconds
            print(f"diffusers U-Net CFG call at {args.time} px, {where}, {name}: {seconds['best']:.3f} s "
                  f"(best of {args.repeats}; mean {seconds['mean']:.3f} s)")
        # Back to the CPU in f32 for saving: after an f16 run the values are f16's, which the f16
        # files below store exactly, so the folder is the same whatever ran.
        unet.to("cpu", torch.float32)
        if args.json:
            args.json.write_text(json.dumps(timings, indent=1))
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
