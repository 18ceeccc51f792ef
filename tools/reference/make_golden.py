"""Compute golden outputs of one tiny SD folder with diffusers and transformers.

Writes FOLDER/golden.safetensors (float32 tensors, int32 token ids) and
FOLDER/golden.json (every non-tensor input), all computed in float32 on the
CPU from the folder as StableDiffusionPipeline.from_pretrained loads it. The
tensor names and shapes are those of tools/reference/README.md. Also prints
the magnitudes that show every stage matters, and fails if one does not.

Usage: make_golden.py NAME FOLDER
"""

import argparse
from pathlib import Path

import torch
from diffusers import StableDiffusionPipeline

from fixture_io import write_json, write_safetensors
from magnitudes import check_magnitudes
from recipe_check import check_recipe
from tiny_configs import config

INPUTS = {
    "seed": 1234,
    "text_prompts": [
        "A photo of a sks cube and a gripper on a white table",
        "",
        "A red cylinder on a white table",
        "a very long prompt " + ", ".join(f"a {c} cube" for c in ["red", "green", "blue", "white"] * 6),
    ],
    "unet_timesteps": [901, 351],
    "unet_prompt_indices": [0, 2],
    "ddim_steps": 10,
    "ddim_step_index": 5,
    "ddim_eta": 0.5,
    "prompt": "A photo of a sks cube and a gripper on a white table",
    "negative_prompt": "blurry, low quality",
    "guidance_scale": 7.5,
    "pipe2_prompts": ["A red cylinder on a white table", "A green cylinder on a white table"],
}


def text_outputs(pipe, prompts):
    """Token ids and last hidden states (after the final layer norm) for prompts."""
    ids = pipe.tokenizer(prompts, padding="max_length", max_length=77, truncation=True, return_tensors="pt").input_ids
    hidden = pipe.text_encoder(ids).last_hidden_state
    return {"text.input_ids": ids.to(torch.int32), "text.last_hidden_state": hidden}


def unet_outputs(pipe, inputs, hidden, latent_shape, generator):
    """U-Net epsilon for two noisy samples at two timesteps with two prompts."""
    sample = torch.randn((2, *latent_shape), generator=generator)
    timestep = torch.tensor(inputs["unet_timesteps"], dtype=torch.float32)
    context = hidden[inputs["unet_prompt_indices"]]
    out = pipe.unet(sample, timestep.long(), encoder_hidden_states=context).sample
    return {"unet.sample": sample, "unet.timestep": timestep, "unet.encoder_hidden_states": context, "unet.out": out}


def vae_outputs(pipe, image_shape, latent_shape, generator):
    """VAE posterior of a random image, and a decode of random latents (passed as is, unscaled)."""
    coarse = torch.rand((1, 3, image_shape[0] // 8, image_shape[1] // 8), generator=generator) * 2 - 1
    fine = torch.rand((1, 3, *image_shape), generator=generator) * 2 - 1
    image = (0.8 * torch.nn.functional.interpolate(coarse, size=image_shape, mode="bilinear") + 0.2 * fine).clamp(-1, 1)
    posterior = pipe.vae.encode(image).latent_dist
    decode_in = torch.randn((1, *latent_shape), generator=generator)
    decode_out = pipe.vae.decode(decode_in).sample
    return {
        "vae.image": image,
        "vae.latent_mean": posterior.mean,
        "vae.latent_std": posterior.std,
        "vae.decode_in": decode_in,
        "vae.decode_out": decode_out,
    }


def ddim_outputs(pipe, inputs, latent_shape, generator):
    """The 10-step schedule and one scheduler step at a middle timestep, with eta 0 and eta > 0."""
    scheduler = pipe.scheduler
    scheduler.set_timesteps(inputs["ddim_steps"])
    timestep = scheduler.timesteps[inputs["ddim_step_index"]]
    sample, eps, noise = (torch.randn((1, *latent_shape), generator=generator) for _ in range(3))
    prev = scheduler.step(eps, timestep, sample, eta=0.0).prev_sample
    prev_eta = scheduler.step(eps, timestep, sample, eta=inputs["ddim_eta"], variance_noise=noise).prev_sample
    return {
        "ddim.timesteps": scheduler.timesteps.to(torch.float32),
        "ddim.alphas_cumprod": scheduler.alphas_cumprod.to(torch.float32),
        "ddim.step_sample": sample,
        "ddim.step_eps": eps,
        "ddim.step_prev": prev,
        "ddim.step_prev_eta": prev_eta,
        "ddim.step_noise": noise,
    }


def run_pipeline(pipe, prompts, negative_prompt, init_latents, inputs, image_shape):
    """Final latents (before VAE decode) of a CFG DDIM run from the given initial latents."""
    return pipe(
        prompt=prompts,
        negative_prompt=negative_prompt,
        height=image_shape[0],
        width=image_shape[1],
        num_inference_steps=inputs["ddim_steps"],
        guidance_scale=inputs["guidance_scale"],
        eta=0.0,
        latents=init_latents.clone(),
        output_type="latent",
    ).images


def pipe_outputs(pipe, inputs, image_shape, latent_shape, generator):
    """The batch-1 run with a negative prompt and the batch-2 run without one."""
    init = torch.randn((1, *latent_shape), generator=generator)
    init2 = torch.randn((2, *latent_shape), generator=generator)
    final = run_pipeline(pipe, inputs["prompt"], inputs["negative_prompt"], init, inputs, image_shape)
    again = run_pipeline(pipe, inputs["prompt"], inputs["negative_prompt"], init, inputs, image_shape)
    if not torch.equal(final, again):
        raise SystemExit("pipeline run is not reproducible: two runs from the same latents differ")
    final2 = run_pipeline(pipe, inputs["pipe2_prompts"], None, init2, inputs, image_shape)
    return {
        "pipe.init_latents": init,
        "pipe.final_latents": final,
        "pipe2.init_latents": init2,
        "pipe2.final_latents": final2,
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("name")
    parser.add_argument("folder", type=Path)
    args = parser.parse_args()
    size = config(args.name)["image_size"]

    torch.use_deterministic_algorithms(True)
    torch.set_grad_enabled(False)
    pipe = StableDiffusionPipeline.from_pretrained(args.folder, dtype=torch.float32)
    pipe.set_progress_bar_config(disable=True)
    image_shape = (size["height"], size["width"])
    latent_shape = (pipe.unet.config.in_channels, image_shape[0] // pipe.vae_scale_factor, image_shape[1] // pipe.vae_scale_factor)
    generator = torch.Generator().manual_seed(INPUTS["seed"])

    tensors = text_outputs(pipe, INPUTS["text_prompts"])
    tensors |= unet_outputs(pipe, INPUTS, tensors["text.last_hidden_state"], latent_shape, generator)
    tensors |= vae_outputs(pipe, image_shape, latent_shape, generator)
    tensors |= ddim_outputs(pipe, INPUTS, latent_shape, generator)
    tensors |= pipe_outputs(pipe, INPUTS, image_shape, latent_shape, generator)
    tensors = {name: t if t.dtype == torch.int32 else t.to(torch.float32) for name, t in tensors.items()}
    check_magnitudes(pipe, tensors, INPUTS, lambda p, n, i: run_pipeline(pipe, p, n, i, INPUTS, image_shape))

    golden = golden_json(pipe, tensors, image_shape)
    check_recipe(pipe, tensors, golden)

    write_safetensors(args.folder / "golden.safetensors", tensors)
    write_json(args.folder / "golden.json", golden)
    print(f"{args.folder}: wrote golden.safetensors ({len(tensors)} tensors) and golden.json")


def golden_json(pipe, tensors, image_shape):
    """Every non-tensor input of the golden outputs."""
    ddim_timesteps = [int(t) for t in tensors["ddim.timesteps"].tolist()]
    step_timestep = ddim_timesteps[INPUTS["ddim_step_index"]]
    return {
        "seed": INPUTS["seed"],
        "image_size": {"height": image_shape[0], "width": image_shape[1]},
        "latent_size": {"height": image_shape[0] // pipe.vae_scale_factor, "width": image_shape[1] // pipe.vae_scale_factor},
        "vae_scale_factor": pipe.vae_scale_factor,
        "text": {"prompts": INPUTS["text_prompts"], "max_length": 77},
        "unet": {"timesteps": INPUTS["unet_timesteps"], "prompt_indices": INPUTS["unet_prompt_indices"]},
        "vae": {"decode_in_scaling": "none: vae.decode_in is passed to the decoder as is"},
        "ddim": {
            "num_inference_steps": INPUTS["ddim_steps"],
            "timesteps": ddim_timesteps,
            "step_index": INPUTS["ddim_step_index"],
            "step_timestep": step_timestep,
            "step_prev_timestep": step_timestep - pipe.scheduler.config.num_train_timesteps // INPUTS["ddim_steps"],
            "eta": 0.0,
            "eta_noisy": INPUTS["ddim_eta"],
        },
        "pipe": {
            "prompt": INPUTS["prompt"],
            "negative_prompt": INPUTS["negative_prompt"],
            "guidance_scale": INPUTS["guidance_scale"],
            "num_inference_steps": INPUTS["ddim_steps"],
            "timesteps": ddim_timesteps,
            "eta": 0.0,
            "batch_size": 1,
        },
        "pipe2": {
            "prompts": INPUTS["pipe2_prompts"],
            "negative_prompt": None,
            "guidance_scale": INPUTS["guidance_scale"],
            "num_inference_steps": INPUTS["ddim_steps"],
            "timesteps": ddim_timesteps,
            "eta": 0.0,
            "batch_size": 2,
        },
    }


if __name__ == "__main__":
    main()
