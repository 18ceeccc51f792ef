"""Build a tiny random InstructPix2Pix folder and diffusers' output on it.

The folder takes the text encoder, tokenizer and VAE of an existing tiny SD folder (FOLDER,
tiny-a) and a fresh small U-Net with 8 input channels (the noisy latents and the source image's
latents), re-initialised from a fixed seed with make_tiny_sd's spreads. OUT_DIR receives only
what is new: model_index.json, unet/, scheduler/, a seeded 64x64 source PNG, and golden.*:
StableDiffusionInstructPix2PixPipeline's final latents (before VAE decoding) of a 10-step run
with text and image guidance from given initial latents, and the source's latents (the VAE
posterior's mode, unscaled). The Rust test assembles the whole folder from OUT_DIR and FOLDER.

Usage: make_ip2p_golden.py FOLDER OUT_DIR
"""

import argparse
import shutil
import tempfile
from pathlib import Path

import numpy as np
import torch
from diffusers import AutoencoderKL, DDIMScheduler, StableDiffusionInstructPix2PixPipeline, UNet2DConditionModel
from PIL import Image
from transformers import CLIPTextModel, CLIPTokenizer

from fixture_io import write_json, write_safetensors
from make_tiny_sd import scale_up
from tiny_configs import SCHEDULER, unet

SEED = 3003
INPUTS = {
    "instruction": "make the cube red",
    "num_inference_steps": 10,
    "guidance_scale": 7.5,
    "image_guidance_scale": 1.5,
    "eta": 0.0,
    "image_size": {"height": 64, "width": 64},
}
# The parts OUT_DIR holds; the others come from FOLDER.
OWN_PARTS = ["model_index.json", "unet", "scheduler"]
# The smallest change the test's 1e-3 tolerance must see, relative to the final latents' scale.
MIN_EFFECT = 1e-2


def source_image(generator, size):
    """A smooth random RGB image (coarse noise upsampled plus a little fine noise) as uint8."""
    h, w = size["height"], size["width"]
    coarse = torch.rand((1, 3, h // 8, w // 8), generator=generator)
    fine = torch.rand((1, 3, h, w), generator=generator)
    image = 0.8 * torch.nn.functional.interpolate(coarse, size=(h, w), mode="bilinear") + 0.2 * fine
    pixels = (image[0].permute(1, 2, 0).clamp(0, 1) * 255).round().to(torch.uint8).numpy()
    return Image.fromarray(np.ascontiguousarray(pixels), "RGB")


def build(folder, generator):
    """The pipeline: FOLDER's text encoder, tokenizer and VAE, a new 8-channel U-Net, DDIM."""
    config = unet([8, 16], 1, attention_head_dim=2, cross_attention_dim=16, norm_num_groups=4, use_linear_projection=False)
    config["in_channels"] = 8
    model = UNet2DConditionModel(**config)
    scale_up(model, generator)
    return StableDiffusionInstructPix2PixPipeline(
        vae=AutoencoderKL.from_pretrained(folder / "vae"),
        text_encoder=CLIPTextModel.from_pretrained(folder / "text_encoder"),
        tokenizer=CLIPTokenizer.from_pretrained(folder / "tokenizer"),
        unet=model,
        scheduler=DDIMScheduler(**SCHEDULER),
        safety_checker=None,
        feature_extractor=None,
        requires_safety_checker=False,
    )


def run(pipe, image, init, **overrides):
    """Final latents of diffusers' pipeline from init with INPUTS (and overrides)."""
    settings = {k: INPUTS[k] for k in ("num_inference_steps", "guidance_scale", "image_guidance_scale", "eta")} | overrides
    return pipe(prompt=INPUTS["instruction"], image=image, latents=init.clone(), output_type="latent", **settings).images


def check_effects(pipe, image, init, final):
    """Each guidance branch and the image itself must move the final latents measurably."""
    scale = final.abs().max()
    variants = {
        "image guidance 1": run(pipe, image, init, image_guidance_scale=1.0),
        "text guidance 1": run(pipe, image, init, guidance_scale=1.0),
        "a flipped source": run(pipe, image.transpose(Image.FLIP_LEFT_RIGHT), init),
    }
    for name, other in variants.items():
        effect = float((other - final).abs().max() / scale)
        print(f"{name}: relative change {effect:.3e}")
        if effect < MIN_EFFECT:
            raise SystemExit(f"{name} changes the final latents by only {effect:.1e}; the test could not see it")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("folder", type=Path)
    parser.add_argument("out_dir", type=Path)
    args = parser.parse_args()
    torch.use_deterministic_algorithms(True)
    torch.set_grad_enabled(False)
    generator = torch.Generator().manual_seed(SEED)
    pipe = build(args.folder, generator)
    image = source_image(generator, INPUTS["image_size"])

    args.out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as staging:
        staging = Path(staging)
        pipe.save_pretrained(staging, safe_serialization=True)
        pipe = StableDiffusionInstructPix2PixPipeline.from_pretrained(staging, dtype=torch.float32)
        pipe.set_progress_bar_config(disable=True)
        for part in OWN_PARTS:
            target = args.out_dir / part
            if target.is_dir():
                shutil.rmtree(target)
            (shutil.copytree if (staging / part).is_dir() else shutil.copyfile)(staging / part, target)
    image.save(args.out_dir / "source.png")
    image = Image.open(args.out_dir / "source.png").convert("RGB")

    latent_shape = (4, INPUTS["image_size"]["height"] // 8, INPUTS["image_size"]["width"] // 8)
    init = torch.randn((1, *latent_shape), generator=generator)
    final = run(pipe, image, init)
    if not torch.equal(final, run(pipe, image, init)):
        raise SystemExit("pipeline run is not reproducible: two runs from the same latents differ")
    check_effects(pipe, image, init, final)
    pixels = pipe.image_processor.preprocess(image)
    image_latents = pipe.vae.encode(pixels).latent_dist.mode()

    tensors = {"init_latents": init, "final_latents": final, "image_latents": image_latents}
    write_safetensors(args.out_dir / "golden.safetensors", {k: v.to(torch.float32) for k, v in tensors.items()})
    write_json(args.out_dir / "golden.json", INPUTS | {"source": "source.png", "seed": SEED, "shared_parts": ["text_encoder", "tokenizer", "vae"]})
    print(f"{args.out_dir}: wrote the folder's own parts, source.png and golden.* ({len(tensors)} tensors)")


if __name__ == "__main__":
    main()
