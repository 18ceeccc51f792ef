"""Build one tiny random Stable Diffusion 1.x folder in diffusers format.

The weights are re-initialised from a fixed seed with larger spreads than
PyTorch's defaults (see `scale_up`), so that every stage (text encoder,
cross-attention, U-Net, VAE) changes the outputs measurably. The folder is
written by StableDiffusionPipeline.save_pretrained, its tokenizer/ holds the
CLIP tokenizer files of tests/fixtures/tokenizer, and it is loaded back with
from_pretrained and compared weight by weight before it replaces OUT_DIR.

Usage: make_tiny_sd.py NAME OUT_DIR --tokenizer TOKENIZER_DIR
"""

import argparse
import math
import shutil
import tempfile
from pathlib import Path

import torch
from diffusers import AutoencoderKL, DDIMScheduler, StableDiffusionPipeline, UNet2DConditionModel
from transformers import CLIPTextConfig, CLIPTextModel, CLIPTokenizer

from tiny_configs import SCHEDULER, config

TOKENIZER_FILES = ["vocab.json", "merges.txt", "tokenizer_config.json", "special_tokens_map.json"]

# Spreads of the re-initialised weights. A gain of 1 keeps a layer's output
# variance equal to its input's; above 1 layers amplify, which together with the
# norm layers keeps activations O(1) while making every layer's effect large.
WEIGHT_GAIN = 1.2
# Sharper attention maps, so attention depends on its inputs; larger gains make the
# 10-step CFG run chaotic (3.0 amplifies a relative change of the initial latents
# about 100-fold in the final latents, 1.5 about 5-fold).
ATTENTION_QK_GAIN = 1.5
BIAS_STD = 0.2
NORM_STD = 0.2
EMBEDDING_STD = 1.0


def scale_up(model, generator):
    """Re-initialise every parameter with spreads well above PyTorch's defaults."""
    for module_name, module in model.named_modules():
        if isinstance(module, (torch.nn.Linear, torch.nn.Conv2d)):
            fan_in = module.weight[0].numel()
            gain = ATTENTION_QK_GAIN if module_name.endswith(("to_q", "to_k", "q_proj", "k_proj")) else WEIGHT_GAIN
            normal_(module.weight, gain / math.sqrt(fan_in), generator)
            if module.bias is not None:
                normal_(module.bias, BIAS_STD, generator)
        elif isinstance(module, (torch.nn.GroupNorm, torch.nn.LayerNorm)):
            normal_(module.weight, NORM_STD, generator, mean=1.0)
            normal_(module.bias, NORM_STD, generator)
        elif isinstance(module, torch.nn.Embedding):
            normal_(module.weight, EMBEDDING_STD, generator)


def normal_(tensor, std, generator, mean=0.0):
    """Fill tensor in place from N(mean, std^2) drawn from generator."""
    with torch.no_grad():
        tensor.copy_(torch.randn(tensor.shape, generator=generator) * std + mean)


def build_pipeline(cfg, tokenizer_dir):
    """A StableDiffusionPipeline with freshly scaled-up random weights."""
    generator = torch.Generator().manual_seed(cfg["seed"])
    text_encoder = CLIPTextModel(CLIPTextConfig(**cfg["text_encoder"]))
    unet = UNet2DConditionModel(**cfg["unet"])
    vae = AutoencoderKL(**cfg["vae"])
    for model in (text_encoder, unet, vae):
        scale_up(model, generator)
        if cfg["dtype"] == "float16":
            round_to_half(model)
    return StableDiffusionPipeline(
        vae=vae,
        text_encoder=text_encoder,
        tokenizer=CLIPTokenizer.from_pretrained(tokenizer_dir),
        unet=unet,
        scheduler=DDIMScheduler(**SCHEDULER),
        safety_checker=None,
        feature_extractor=None,
        requires_safety_checker=False,
    )


def round_to_half(model):
    """Round weights to float16 values, so float32 goldens use exactly the stored weights."""
    with torch.no_grad():
        for parameter in model.parameters():
            parameter.copy_(parameter.half().float())


def save(pipe, cfg, out_dir, tokenizer_dir):
    """Write the folder next to out_dir, check it, then move it into place."""
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=out_dir.parent, prefix=f".{out_dir.name}."))
    try:
        dtype = getattr(torch, cfg["dtype"])
        for model in (pipe.text_encoder, pipe.unet, pipe.vae):
            model.to(dtype)
        pipe.save_pretrained(staging, safe_serialization=True)
        for model in (pipe.text_encoder, pipe.unet, pipe.vae):
            model.to(torch.float32)
        use_tokenizer_files(staging / "tokenizer", tokenizer_dir)
        check_loads_back(pipe, staging)
        if out_dir.exists():
            shutil.rmtree(out_dir)
        staging.rename(out_dir)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def use_tokenizer_files(folder, tokenizer_dir):
    """Give the folder the SD 1.x tokenizer files (vocab.json + merges.txt, no tokenizer.json)."""
    shutil.rmtree(folder)
    folder.mkdir()
    for name in TOKENIZER_FILES:
        shutil.copyfile(tokenizer_dir / name, folder / name)


def check_loads_back(pipe, folder):
    """Load folder with from_pretrained and require every weight to match the built pipeline."""
    loaded = StableDiffusionPipeline.from_pretrained(folder, torch_dtype=torch.float32)
    for part in ("text_encoder", "unet", "vae"):
        built, back = getattr(pipe, part).state_dict(), getattr(loaded, part).state_dict()
        if built.keys() != back.keys():
            raise SystemExit(f"{folder}/{part}: keys differ after loading back")
        for key, value in built.items():
            if not torch.equal(value, back[key]):
                raise SystemExit(f"{folder}/{part}: {key} differs after loading back")
    if loaded.tokenizer("a photo").input_ids != [49406, 320, 1125, 49407]:
        raise SystemExit(f"{folder}/tokenizer: does not load back as CLIP's tokenizer")
    print(f"{folder}: loads back, all weights identical")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("name")
    parser.add_argument("out_dir", type=Path)
    parser.add_argument("--tokenizer", type=Path, required=True)
    args = parser.parse_args()
    cfg = config(args.name)
    torch.use_deterministic_algorithms(True)
    pipe = build_pipeline(cfg, args.tokenizer)
    save(pipe, cfg, args.out_dir, args.tokenizer)


if __name__ == "__main__":
    main()
