"""How far float16 moves null-text inversion in PyTorch itself: the first source of
make_inversion_golden.py inverted (DDIM, then null-text) and reconstructed with a folder's U-Net in
float32, then again with the U-Net under float16 autocast (weights and activations rounded to
float16 per op, norms and softmax in float32), printing the relative max error of the inverted
latents, the null embeddings and the reconstruction against float32. The yardstick for lfvoid's
own f16 round trip (`cargo test --test diffusion_half`). Not a fixture.

Usage: half_round_trip.py FOLDER [FOLDER ...]
"""

import argparse
from pathlib import Path

import torch
from diffusers import StableDiffusionPipeline

from magnitudes import relative
from make_inversion_golden import STEPS, Schedule, invert, source_images


def under_half_autocast(unet):
    """Wraps `unet`'s forward in float16 autocast, its output widened back to float32."""
    forward = unet.forward

    def half_forward(*args, **kwargs):
        with torch.autocast("cpu", dtype=torch.float16):
            out = forward(*args, **kwargs)
        return type(out)(sample=out.sample.float())

    unet.forward = half_forward


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", type=Path, nargs="+")
    args = parser.parse_args()
    for folder in args.folders:
        pipe = StableDiffusionPipeline.from_pretrained(folder, safety_checker=None, dtype=torch.float32)
        for model in (pipe.unet, pipe.text_encoder, pipe.vae):
            model.requires_grad_(False)
        size = pipe.unet.config.sample_size * pipe.vae_scale_factor
        image = source_images(size, size)[0]
        full, _, _ = invert(pipe, Schedule(pipe.scheduler, STEPS), image)
        under_half_autocast(pipe.unet)
        half, _, _ = invert(pipe, Schedule(pipe.scheduler, STEPS), image)
        errors = {
            "inverted latents": relative(half["ddim_latents"][-1], full["ddim_latents"][-1]),
            "null embeddings": relative(half["null_embeddings"], full["null_embeddings"]),
            "round trip": relative(half["reconstruction"], full["reconstruction"]),
        }
        print(f"{folder.name}: float16 autocast against float32, " + ", ".join(f"{k} {v:.2e}" for k, v in errors.items()))


if __name__ == "__main__":
    main()
