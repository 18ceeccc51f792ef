"""Write a diffusers SD 1.x folder as one CompVis-format .safetensors checkpoint.

Also writes a JSON object mapping every original key to its diffusers key as
`component/name` (component is unet, vae or text_encoder), so a loader of
single files can be tested name by name. The checkpoint is checked by loading
it with diffusers' own single-file loader (given the folder's configs) and
comparing every weight with the folder's.

Usage: make_single_file.py FOLDER OUT_SAFETENSORS OUT_KEYS_JSON
"""

import argparse
import json
from pathlib import Path

import torch
from safetensors.torch import load_file

from fixture_io import write_json, write_safetensors
from original_names import is_vae_attention_conv, text_name, unet_name, vae_name

WEIGHT_FILES = {
    "unet": "unet/diffusion_pytorch_model.safetensors",
    "vae": "vae/diffusion_pytorch_model.safetensors",
    "text_encoder": "text_encoder/model.safetensors",
}


def original_checkpoint(folder):
    """(original name -> tensor, original name -> 'component/diffusers name')."""
    configs = {part: json.loads((folder / part / "config.json").read_text()) for part in ("unet", "vae")}
    namers = {
        "unet": lambda key: unet_name(key, configs["unet"]),
        "vae": lambda key: vae_name(key, configs["vae"]),
        "text_encoder": text_name,
    }
    tensors, keys = {}, {}
    for component, file in WEIGHT_FILES.items():
        for key, tensor in load_file(folder / file).items():
            name = namers[component](key)
            if name in tensors:
                raise SystemExit(f"{component}/{key} and {keys[name]} both map to {name}")
            tensors[name] = tensor[:, :, None, None] if is_vae_attention_conv(name) else tensor
            keys[name] = f"{component}/{key}"
    return tensors, dict(sorted(keys.items()))


def check_with_diffusers(folder, checkpoint):
    """Load the checkpoint with diffusers' single-file loader and require identical weights."""
    from diffusers import StableDiffusionPipeline

    single = StableDiffusionPipeline.from_single_file(str(checkpoint), config=str(folder), local_files_only=True, dtype=torch.float32)
    reference = StableDiffusionPipeline.from_pretrained(folder, dtype=torch.float32)
    for part in WEIGHT_FILES:
        ours, theirs = getattr(single, part).state_dict(), getattr(reference, part).state_dict()
        missing = theirs.keys() - ours.keys()
        if missing:
            raise SystemExit(f"{checkpoint}: diffusers' loader has no {part} weights for {sorted(missing)[:3]}")
        for key, value in theirs.items():
            if not torch.equal(ours[key].reshape(value.shape), value):
                raise SystemExit(f"{checkpoint}: {part}/{key} differs after diffusers' single-file load")
    print(f"{checkpoint}: diffusers' single-file loader gives every weight of {folder}")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("folder", type=Path)
    parser.add_argument("out_safetensors", type=Path)
    parser.add_argument("out_keys_json", type=Path)
    args = parser.parse_args()
    tensors, keys = original_checkpoint(args.folder)
    write_safetensors(args.out_safetensors, dict(sorted(tensors.items())))
    write_json(args.out_keys_json, keys)
    check_with_diffusers(args.folder, args.out_safetensors)
    print(f"{args.out_safetensors}: {len(tensors)} tensors")


if __name__ == "__main__":
    main()
