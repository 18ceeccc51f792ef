"""Writes one DreamBooth training step of a diffusers folder as fixtures, in two cases: the U-Net
alone (OUT_DIR/step.json and step.safetensors) and the U-Net with the text encoder trained too
(OUT_DIR/text_encoder_step.json and text_encoder_step.safetensors), and both again in mixed
precision as diffusers' train_dreambooth.py --mixed_precision fp16 runs them (OUT_DIR/autocast_step.*
and autocast_text_encoder_step.*: float32 master weights, the forward and backward under
torch.autocast float16, the loss scaled by torch.amp's GradScaler from 2^16, unscaled before the
clipping; a frozen text encoder is cast to float16). The step follows the recipe
written down in issue 9: instance and class examples in one batch, noisy latents by the DDPM
forward process, loss = MSE on the instance half + prior_weight * MSE on the class half,
gradient clipping at global norm 1.0, one AdamW step; with the text encoder trained (diffusers'
train_dreambooth.py --train_text_encoder) the prompts are encoded with gradient, and clipping and
AdamW run over the parameters of both models. Latents, noise and timesteps are given (drawn here
from a seeded generator, the same in both cases), so the step is reproducible without the VAE.
Each fixture holds the inputs, the loss, the norm before clipping, a few whole updated tensors and
the L2 norm of every tensor's update (text-encoder keys as "text_encoder." + transformers' name
without "text_model.").
Usage: python tools/reference/make_dreambooth_golden.py FOLDER OUT_DIR"""

import argparse
import itertools
import pathlib

import torch
from diffusers import DDPMScheduler, UNet2DConditionModel
from transformers import CLIPTextModel, CLIPTokenizer

from fixture_io import write_json, write_safetensors

INSTANCE_PROMPT = "a photo of sks cube"
CLASS_PROMPT = "a photo of a cube"
PRIOR_WEIGHT = 1.0
# Large enough that one AdamW step moves every weight by far more than float32 rounding.
LEARNING_RATE = 1e-3
WEIGHT_DECAY = 1e-2
MAX_GRAD_NORM = 1.0
# GradScaler's default first scale, which lfvoid's loss scaler starts from too.
INITIAL_LOSS_SCALE = 2.0**16
# Whole updated tensors kept in the fixture: one of each kind of layer.
KEPT = [
    "conv_in.weight",
    "time_embedding.linear_1.weight",
    "down_blocks.0.resnets.0.conv1.weight",
    "down_blocks.0.attentions.0.transformer_blocks.0.attn2.to_k.weight",
    "mid_block.attentions.0.transformer_blocks.0.ff.net.0.proj.weight",
    "up_blocks.1.attentions.0.proj_out.weight",
    "conv_norm_out.weight",
    "conv_out.weight",
    "conv_out.bias",
]
# The text encoder's whole updated tensors kept (the token table is kept only as its update norm:
# it is the size of the vocabulary).
KEPT_TEXT_ENCODER = [
    "embeddings.position_embedding.weight",
    "encoder.layers.0.layer_norm1.weight",
    "encoder.layers.0.self_attn.q_proj.weight",
    "encoder.layers.0.self_attn.out_proj.bias",
    "encoder.layers.1.mlp.fc1.weight",
    "encoder.layers.1.mlp.fc2.weight",
    "final_layer_norm.bias",
]
# Text-encoder parameters in the fixture: this prefix + transformers' name without "text_model.".
TEXT_ENCODER_PREFIX = "text_encoder."


def text_encoder_key(name):
    """The fixture's key of a CLIPTextModel parameter."""
    return TEXT_ENCODER_PREFIX + name.removeprefix("text_model.")


def train_step(unet, text_encoder, ids, scheduler, latents, noise, timesteps, train_text_encoder, mixed=False):
    """One DreamBooth step in place, in float32 or (`mixed`) under float16 autocast with loss
    scaling; returns the losses, the norm before clipping and the trained parameters before and
    after by fixture key."""
    named = {name: p for name, p in unet.named_parameters()}
    if train_text_encoder:
        named.update({text_encoder_key(name): p for name, p in text_encoder.named_parameters()})
    before = {name: p.detach().clone() for name, p in named.items()}
    params = list(unet.parameters())
    if train_text_encoder:
        params = list(itertools.chain(unet.parameters(), text_encoder.parameters()))
    optimizer = torch.optim.AdamW(
        params, lr=LEARNING_RATE, betas=(0.9, 0.999), weight_decay=WEIGHT_DECAY, eps=1e-8, foreach=False
    )
    scaler = torch.amp.GradScaler("cpu", init_scale=INITIAL_LOSS_SCALE, enabled=mixed)
    with torch.autocast("cpu", dtype=torch.float16, enabled=mixed):
        if train_text_encoder:
            context = text_encoder(ids)[0]
        else:
            with torch.no_grad():
                context = text_encoder(ids)[0]
        noisy = scheduler.add_noise(latents, noise, timesteps)
        prediction = unet(noisy, timesteps, context).sample
    if scheduler.config.prediction_type == "v_prediction":
        target = scheduler.get_velocity(latents, noise, timesteps)
    else:
        target = noise
    instance_pred, class_pred = prediction.float().chunk(2)
    instance_target, class_target = target.float().chunk(2)
    instance_loss = torch.nn.functional.mse_loss(instance_pred, instance_target)
    prior_loss = torch.nn.functional.mse_loss(class_pred, class_target)
    loss = instance_loss + PRIOR_WEIGHT * prior_loss
    scaler.scale(loss).backward()
    scaler.unscale_(optimizer)
    grad_norm = torch.nn.utils.clip_grad_norm_(params, MAX_GRAD_NORM)
    scale = scaler.get_scale()
    scaler.step(optimizer)
    scaler.update()
    after = {name: p.detach().clone() for name, p in named.items()}
    results = {
        "mixed_precision": mixed,
        "loss": float(loss.detach()),
        "instance_loss": float(instance_loss.detach()),
        "prior_loss": float(prior_loss.detach()),
        "grad_norm": float(grad_norm),
    }
    if mixed:
        assert scaler.get_scale() == scale, "the first mixed step overflowed: no update to compare"
        results["loss_scale"] = scale
    return results, before, after


def load(folder):
    """The folder's U-Net (training mode), text encoder and DDPM scheduler, in float32."""
    unet = UNet2DConditionModel.from_pretrained(folder / "unet").float()
    text_encoder = CLIPTextModel.from_pretrained(folder / "text_encoder").float()
    scheduler = DDPMScheduler.from_pretrained(folder / "scheduler")
    unet.train()
    return unet, text_encoder, scheduler


def write_case(out_dir, stem, inputs, timesteps, kept, results, before, after):
    """Writes one case's fixture: OUT_DIR/STEM.safetensors and OUT_DIR/STEM.json."""
    update_norms = {name: float((after[name] - before[name]).double().norm()) for name in after}
    tensors = dict(inputs)
    tensors.update({f"updated.{name}": after[name] for name in kept})
    write_safetensors(out_dir / f"{stem}.safetensors", tensors)
    write_json(
        out_dir / f"{stem}.json",
        {
            "instance_prompt": INSTANCE_PROMPT,
            "class_prompt": CLASS_PROMPT,
            "prior_weight": PRIOR_WEIGHT,
            "lr": LEARNING_RATE,
            "weight_decay": WEIGHT_DECAY,
            "max_grad_norm": MAX_GRAD_NORM,
            "timesteps": timesteps.tolist(),
            **results,
            "update_norms": update_norms,
            "torch": torch.__version__,
        },
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=pathlib.Path)
    parser.add_argument("out_dir", type=pathlib.Path)
    args = parser.parse_args()
    torch.manual_seed(0)
    unet, _, scheduler = load(args.folder)
    tokenizer = CLIPTokenizer.from_pretrained(args.folder / "tokenizer")

    size = unet.config.sample_size
    generator = torch.Generator().manual_seed(9)
    latents = torch.randn((2, unet.config.in_channels, size, size), generator=generator)
    noise = torch.randn(latents.shape, generator=generator)
    timesteps = torch.randint(0, scheduler.config.num_train_timesteps, (2,), generator=generator)
    inputs = {"latents": latents, "noise": noise}

    ids = tokenizer(
        [INSTANCE_PROMPT, CLASS_PROMPT],
        padding="max_length",
        max_length=tokenizer.model_max_length,
        truncation=True,
        return_tensors="pt",
    ).input_ids

    kept_with_encoder = KEPT + [TEXT_ENCODER_PREFIX + name for name in KEPT_TEXT_ENCODER]
    for prefix, mixed in [("", False), ("autocast_", True)]:
        unet, text_encoder, scheduler = load(args.folder)
        if mixed:
            # diffusers keeps a frozen text encoder in the training precision.
            text_encoder.half()
        text_encoder.requires_grad_(False)
        results, before, after = train_step(unet, text_encoder, ids, scheduler, latents, noise, timesteps, False, mixed)
        write_case(args.out_dir, f"{prefix}step", inputs, timesteps, KEPT, results, before, after)

        unet, text_encoder, scheduler = load(args.folder)
        text_encoder.train()
        results, before, after = train_step(unet, text_encoder, ids, scheduler, latents, noise, timesteps, True, mixed)
        write_case(args.out_dir, f"{prefix}text_encoder_step", inputs, timesteps, kept_with_encoder, results, before, after)


if __name__ == "__main__":
    main()
