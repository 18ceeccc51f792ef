"""Build one tiny random CLIPModel folder as transformers saves it, with its reference outputs.

The tokenizer is CLIP's BPE cut to its first 1,000 merges (1,514 tokens), so the token embedding
stays small; its special tokens follow the merges as in CLIP's own vocabulary. `clip-a` is saved
the way transformers 5 saves a model (its tokenizer as `tokenizer.json` alone), `clip-b` the way
the hub's folders ship (`vocab.json` + `merges.txt`). Each folder holds config.json,
model.safetensors, preprocessor_config.json and the tokenizer files.

The reference (`reference.safetensors` + `reference.json` beside the folder): two seeded PNGs of
odd sizes, their pixel values from CLIPImageProcessorPil (shortest-edge bicubic resize with PIL,
centre crop, rescale, normalise), three prompts' ids (padded to 77 with the end token), the
projected image and text embeddings, and logits_per_image.

Usage: make_tiny_clip.py NAME OUT_DIR
"""

import argparse
import gzip
import math
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import torch
from PIL import Image
from transformers import CLIPConfig, CLIPImageProcessorPil, CLIPModel, CLIPTokenizer

sys.path.insert(0, str(Path(__file__).parent))
from fixture_io import write_json, write_safetensors, write_text  # noqa: E402
from make_tokenizer import BOS, EOS, bytes_to_unicode, default_vocab_gz, special_token  # noqa: E402

MERGES = 1000
CONTEXT = 77
PROMPTS = ["a red cube on a white table", "a robot arm", "a photo of a green light next to a duck"]
IMAGE_SIZES = [(45, 37), (29, 50)]  # (width, height)

CONFIGS = {
    "clip-a": {
        "seed": 11,
        "text": {"hidden_size": 32, "intermediate_size": 37, "num_hidden_layers": 2, "num_attention_heads": 4,
                 "hidden_act": "quick_gelu"},
        "vision": {"hidden_size": 24, "intermediate_size": 40, "num_hidden_layers": 2, "num_attention_heads": 3,
                   "image_size": 30, "patch_size": 6, "hidden_act": "quick_gelu"},
        "projection_dim": 16,
        "shortest_edge": 30,
        "tokenizer_json_only": True,
    },
    "clip-b": {
        "seed": 12,
        "text": {"hidden_size": 16, "intermediate_size": 24, "num_hidden_layers": 1, "num_attention_heads": 2,
                 "hidden_act": "gelu"},
        "vision": {"hidden_size": 16, "intermediate_size": 20, "num_hidden_layers": 2, "num_attention_heads": 2,
                   "image_size": 32, "patch_size": 8, "hidden_act": "gelu"},
        "projection_dim": 12,
        "shortest_edge": 36,
        "tokenizer_json_only": False,
    },
}


def small_vocab(vocab_gz):
    """(vocab, merges): CLIP's vocabulary in OpenAI's order, cut to the first MERGES merges."""
    lines = gzip.open(vocab_gz).read().decode("utf-8").split("\n")
    merges = [tuple(line.split()) for line in lines[1 : MERGES + 1]]
    base = list(bytes_to_unicode().values())
    tokens = base + [t + "</w>" for t in base] + ["".join(pair) for pair in merges] + [BOS, EOS]
    return {token: index for index, token in enumerate(tokens)}, merges


def write_hub_tokenizer(out_dir, vocab, merges):
    """The hub's tokenizer files: vocab.json, merges.txt, tokenizer_config.json, special_tokens_map.json."""
    write_json(out_dir / "vocab.json", vocab, indent=None)
    write_text(out_dir / "merges.txt", "#version: 0.2\n" + "".join(f"{a} {b}\n" for a, b in merges))
    specials = {"bos_token": special_token(BOS), "eos_token": special_token(EOS), "pad_token": EOS,
                "unk_token": special_token(EOS)}
    write_json(out_dir / "special_tokens_map.json", specials)
    write_json(out_dir / "tokenizer_config.json", {**specials, "do_lower_case": True, "errors": "replace",
                                                    "model_max_length": CONTEXT, "tokenizer_class": "CLIPTokenizer"})


def scale_up(model, generator):
    """Weights from N(0, (1.2 / sqrt(fan_in))^2), norms and biases spread by 0.2, embeddings N(0, 1):
    larger than transformers' init, so every layer changes the embeddings measurably."""
    with torch.no_grad():
        for name, param in model.named_parameters():
            if name == "logit_scale":
                continue
            if param.ndim >= 2 and "embedding" not in name:
                std = 1.2 / math.sqrt(param[0].numel())
            elif "embedding" in name:
                std = 1.0
            else:
                std = 0.2
            mean = 1.0 if ("layer_norm" in name or "layrnorm" in name or "layernorm" in name) and name.endswith(
                "weight") else 0.0
            param.copy_(torch.randn(param.shape, generator=generator) * std + mean)


def source_images(generator):
    """Seeded RGB images of odd sizes: smooth gradients plus noise, so resizing has work to do."""
    images = []
    for width, height in IMAGE_SIZES:
        y, x = torch.meshgrid(torch.linspace(0, 1, height), torch.linspace(0, 1, width), indexing="ij")
        base = torch.stack([x, y, 1 - x * y]) * 200
        noise = torch.randint(0, 56, (3, height, width), generator=generator)
        pixels = (base + noise).clamp(0, 255).to(torch.uint8).permute(1, 2, 0).numpy()
        images.append(Image.fromarray(np.ascontiguousarray(pixels), "RGB"))
    return images


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("name", choices=sorted(CONFIGS))
    parser.add_argument("out", type=Path)
    args = parser.parse_args()
    spec = CONFIGS[args.name]
    generator = torch.Generator().manual_seed(spec["seed"])
    vocab, merges = small_vocab(default_vocab_gz())
    eos = vocab[EOS]
    text = dict(spec["text"], vocab_size=len(vocab), max_position_embeddings=CONTEXT, bos_token_id=vocab[BOS],
                eos_token_id=eos, pad_token_id=eos)
    vision = dict(spec["vision"], num_channels=3)
    config = CLIPConfig(text_config=text, vision_config=vision, projection_dim=spec["projection_dim"])
    model = CLIPModel(config).eval()
    scale_up(model, generator)
    processor = CLIPImageProcessorPil(size={"shortest_edge": spec["shortest_edge"]},
                                      crop_size={"height": vision["image_size"], "width": vision["image_size"]})

    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        hub = scratch / "hub-tokenizer"
        hub.mkdir()
        write_hub_tokenizer(hub, vocab, merges)
        folder = scratch / args.name
        model.save_pretrained(folder)
        processor.save_pretrained(folder)
        if spec["tokenizer_json_only"]:
            CLIPTokenizer.from_pretrained(hub).save_pretrained(folder)
            for extra in ["vocab.json", "merges.txt", "special_tokens_map.json"]:
                (folder / extra).unlink(missing_ok=True)
        else:
            for file in hub.iterdir():
                shutil.copy(file, folder / file.name)
        tokenizer = CLIPTokenizer.from_pretrained(folder)
        loaded = CLIPModel.from_pretrained(folder).eval()
        for (name, a), b in zip(model.state_dict().items(), loaded.state_dict().values()):
            assert torch.equal(a, b), f"{name} changed on the round trip"

        images = source_images(generator)
        image_dir = scratch / "images"
        image_dir.mkdir()
        files = []
        for i, image in enumerate(images):
            files.append(f"image{i}.png")
            image.save(image_dir / files[-1])
        reread = [Image.open(image_dir / f).convert("RGB") for f in files]
        pixel_values = processor(images=reread, return_tensors="pt")["pixel_values"].float()
        ids = torch.tensor(
            tokenizer(PROMPTS, padding="max_length", max_length=CONTEXT, truncation=True).input_ids, dtype=torch.int64
        )
        with torch.no_grad():
            image_embeds = loaded.get_image_features(pixel_values=pixel_values).pooler_output
            text_embeds = loaded.get_text_features(input_ids=ids).pooler_output
            logits = loaded(input_ids=ids, pixel_values=pixel_values).logits_per_image
        cosine = logits / loaded.logit_scale.exp()
        spread = (cosine.max() - cosine.min()).item()
        assert spread > 0.05, f"cosines hardly differ ({spread:.3f}); change the seed"

        out = args.out
        if out.exists():
            shutil.rmtree(out)
        shutil.copytree(folder, out / "model")
        shutil.copytree(image_dir, out, dirs_exist_ok=True)
        write_safetensors(out / "reference.safetensors", {
            "pixel_values": pixel_values, "input_ids": ids.to(torch.int32), "image_embeds": image_embeds,
            "text_embeds": text_embeds, "logits_per_image": logits,
        })
        write_json(out / "reference.json", {"images": files, "prompts": PROMPTS,
                                            "logit_scale": loaded.logit_scale.item(),
                                            "tokenizer_files": sorted(p.name for p in folder.iterdir()
                                                                      if "token" in p.name or p.suffix == ".txt")})
    size = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
    print(f"{out}: {size / 1e3:.0f} kB, cosines in [{cosine.min():.3f}, {cosine.max():.3f}]")


if __name__ == "__main__":
    main()
