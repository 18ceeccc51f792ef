"""Magnitude checks that show every stage of a tiny SD model changes the result.

Each check prints a relative difference, max |a - b| / max |b|, and fails when
it is below MIN_EFFECT: a golden output that barely depends on an input could
not catch a wrong implementation of the stage that consumes that input.
"""

import torch

MIN_EFFECT = 0.1


def relative(a, b):
    """max |a - b| / max |b|."""
    return float((a - b).abs().max() / b.abs().max())


def report(name, value, minimum=MIN_EFFECT):
    """Print one magnitude and fail if it is below its minimum."""
    verdict = "ok" if value >= minimum else f"TOO SMALL (< {minimum})"
    print(f"  {name:<58} {value:10.4f}  {verdict}")
    if value < minimum:
        raise SystemExit(f"magnitude check failed: {name} = {value:.4g} < {minimum}")


def describe(name, tensor):
    """Print the spread of a tensor."""
    print(f"  {name:<30} std {tensor.std():9.4f}  max|x| {tensor.abs().max():9.4f}  shape {list(tensor.shape)}")


def check_magnitudes(pipe, t, inputs, run_pipeline):
    """Print and check the effect of text, timestep, U-Net, VAE and the whole pipeline."""
    print("magnitudes:")
    for name in ("text.last_hidden_state", "unet.out", "vae.latent_mean", "vae.latent_std", "vae.decode_out"):
        describe(name, t[name])
    describe("pipe.final_latents", t["pipe.final_latents"])
    hidden = t["text.last_hidden_state"]
    report("text: hidden(prompt 0) vs hidden(prompt 2)", relative(hidden[0], hidden[2]))

    unet = pipe.unet
    sample, timestep, out = t["unet.sample"], t["unet.timestep"].long(), t["unet.out"]
    null_context = hidden[[1, 1]]
    report("unet: eps(prompt) vs eps(null text)", relative(out, unet(sample, timestep, null_context).sample))
    other_time = torch.flip(timestep, [0])
    report("unet: eps(t) vs eps(swapped t)", relative(out, unet(sample, other_time, t["unet.encoder_hidden_states"]).sample))
    report("unet: eps vs sample", relative(out, sample))

    report("vae: decode_out spatial std / max|decode_out|", float(t["vae.decode_out"].std() / t["vae.decode_out"].abs().max()))
    report("vae: decode(latent) vs decode(latent / 2)", relative(t["vae.decode_out"], pipe.vae.decode(t["vae.decode_in"] / 2).sample))
    report("vae: latent_mean spatial std / max|latent_mean|", float(t["vae.latent_mean"].std() / t["vae.latent_mean"].abs().max()))

    report("ddim: step_prev vs step_sample", relative(t["ddim.step_prev"], t["ddim.step_sample"]))
    report("ddim: step_prev_eta vs step_prev", relative(t["ddim.step_prev_eta"], t["ddim.step_prev"]))

    init, final = t["pipe.init_latents"], t["pipe.final_latents"]
    report("pipe: final vs init latents", relative(final, init))
    report("pipe: final(prompt) vs final(other prompt)", relative(final, run_pipeline(inputs["pipe2_prompts"][0], inputs["negative_prompt"], init)))
    report("pipe: final(negative prompt) vs final(no negative)", relative(final, run_pipeline(inputs["prompt"], None, init)))
    report("pipe2: final vs init latents", relative(t["pipe2.final_latents"], t["pipe2.init_latents"]))

    perturbed = init + 1e-5 * init.abs().max() * torch.randn(init.shape, generator=torch.Generator().manual_seed(7))
    amplification = relative(run_pipeline(inputs["prompt"], inputs["negative_prompt"], perturbed), final) / 1e-5
    print(f"  pipe: sensitivity (relative change of final latents per relative change of init): {amplification:.2f}")
