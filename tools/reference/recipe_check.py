"""Re-derive the pipeline's final latents from its parts, as a spec for other implementations.

The loop below is the whole StableDiffusionPipeline recipe the golden `pipe.*`
outputs follow: text embeddings for [negative, prompt], the U-Net on the
doubled latents, classifier-free guidance, and a DDIM step written out from
its formula (not diffusers' scheduler). It must reproduce the pipeline's final
latents to float32 rounding, or the recipe documented in the README is wrong.
"""

import torch

MAX_RELATIVE_ERROR = 1e-5


def ddim_step(eps, timestep, sample, alphas_cumprod, step_ratio, eta=0.0, noise=None):
    """One DDIM step (epsilon prediction, set_alpha_to_one false) from its formula."""
    alpha = alphas_cumprod[timestep]
    prev_timestep = timestep - step_ratio
    alpha_prev = alphas_cumprod[prev_timestep] if prev_timestep >= 0 else alphas_cumprod[0]
    x0 = (sample - (1 - alpha).sqrt() * eps) / alpha.sqrt()
    sigma = eta * ((1 - alpha_prev) / (1 - alpha) * (1 - alpha / alpha_prev)).sqrt()
    prev = alpha_prev.sqrt() * x0 + (1 - alpha_prev - sigma**2).sqrt() * eps
    return prev if noise is None else prev + sigma * noise


def embed(pipe, prompts):
    """CLIP last hidden states of prompts padded to 77 tokens."""
    ids = pipe.tokenizer(prompts, padding="max_length", max_length=77, truncation=True, return_tensors="pt").input_ids
    return pipe.text_encoder(ids).last_hidden_state


def guided_run(pipe, prompts, negative_prompts, init, timesteps, guidance, step_ratio):
    """The CFG DDIM loop with eta 0: batch [uncond..., cond...], eps = u + g (c - u)."""
    context = torch.cat([embed(pipe, negative_prompts), embed(pipe, prompts)])
    latents = init.clone()
    for timestep in timesteps:
        eps_uncond, eps_cond = pipe.unet(torch.cat([latents, latents]), timestep, encoder_hidden_states=context).sample.chunk(2)
        eps = eps_uncond + guidance * (eps_cond - eps_uncond)
        latents = ddim_step(eps, timestep, latents, pipe.scheduler.alphas_cumprod, step_ratio)
    return latents


def check_recipe(pipe, tensors, golden):
    """Fail unless the written-out recipe reproduces the golden DDIM step and both pipeline runs."""
    ddim = golden["ddim"]
    step_ratio = pipe.scheduler.config.num_train_timesteps // ddim["num_inference_steps"]
    alphas = pipe.scheduler.alphas_cumprod
    checks = {
        "ddim.step_prev": ddim_step(tensors["ddim.step_eps"], ddim["step_timestep"], tensors["ddim.step_sample"], alphas, step_ratio),
        "ddim.step_prev_eta": ddim_step(
            tensors["ddim.step_eps"], ddim["step_timestep"], tensors["ddim.step_sample"], alphas, step_ratio,
            eta=ddim["eta_noisy"], noise=tensors["ddim.step_noise"],
        ),
    }
    for run in ("pipe", "pipe2"):
        spec = golden[run]
        prompts = [spec["prompt"]] if run == "pipe" else spec["prompts"]
        negative = [spec["negative_prompt"] or ""] * len(prompts)
        checks[f"{run}.final_latents"] = guided_run(
            pipe, prompts, negative, tensors[f"{run}.init_latents"], spec["timesteps"], spec["guidance_scale"], step_ratio
        )
    print("recipe check (written-out loop vs diffusers):")
    for name, ours in checks.items():
        error = float((ours - tensors[name]).abs().max() / tensors[name].abs().max())
        print(f"  {name:<22} relative max error {error:.2e}")
        if error > MAX_RELATIVE_ERROR:
            raise SystemExit(f"recipe check failed for {name}: {error:.3g} > {MAX_RELATIVE_ERROR}")
