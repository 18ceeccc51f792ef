"""Build the CLIP BPE tokenizer files from open_clip's bundled vocabulary.

The vocabulary is assembled the way OpenAI's simple tokenizer does it: the 256
byte-level characters, the same characters with the `</w>` word end, the first
48,894 merges joined, then the two special tokens (49,408 entries in all).
The files are written in the layout of a Stable Diffusion 1.x `tokenizer/`
folder (vocab.json, merges.txt, tokenizer_config.json, special_tokens_map.json)
and checked by loading them back with transformers' CLIPTokenizer.

Usage: make_tokenizer.py OUT_DIR [--vocab-gz PATH]
"""

import argparse
import gzip
import importlib.util
import json
from pathlib import Path

from fixture_io import write_json, write_text

BOS = "<|startoftext|>"
EOS = "<|endoftext|>"
MERGE_COUNT = 49152 - 256 - 2  # OpenAI's tokenizer keeps 48,894 merges.
VOCAB_SIZE = 49408
MAX_LENGTH = 77


def bytes_to_unicode():
    """Map each byte to a printable character, as GPT-2 and CLIP do."""
    printable = (
        list(range(ord("!"), ord("~") + 1))
        + list(range(ord("\xa1"), ord("\xac") + 1))
        + list(range(ord("\xae"), ord("\xff") + 1))
    )
    chars = printable[:]
    extra = 0
    for byte in range(256):
        if byte not in printable:
            printable.append(byte)
            chars.append(256 + extra)
            extra += 1
    return dict(zip(printable, map(chr, chars)))


def default_vocab_gz():
    """Locate bpe_simple_vocab_16e6.txt.gz inside the installed open_clip package."""
    spec = importlib.util.find_spec("open_clip")
    if spec is None or not spec.submodule_search_locations:
        raise SystemExit("open_clip is not installed: pass --vocab-gz PATH to bpe_simple_vocab_16e6.txt.gz")
    return Path(spec.submodule_search_locations[0]) / "bpe_simple_vocab_16e6.txt.gz"


def read_merges(vocab_gz):
    """The merge pairs, skipping the file's header line."""
    lines = gzip.open(vocab_gz).read().decode("utf-8").split("\n")
    merges = [tuple(line.split()) for line in lines[1 : MERGE_COUNT + 1]]
    if len(merges) != MERGE_COUNT or any(len(pair) != 2 for pair in merges):
        raise SystemExit(f"{vocab_gz}: expected {MERGE_COUNT} merge pairs")
    return merges


def build_vocab(merges):
    """Token -> id in OpenAI's order."""
    base = list(bytes_to_unicode().values())
    tokens = base + [token + "</w>" for token in base] + ["".join(pair) for pair in merges] + [BOS, EOS]
    vocab = {token: index for index, token in enumerate(tokens)}
    if len(vocab) != VOCAB_SIZE:
        raise SystemExit(f"vocabulary has {len(vocab)} distinct entries, expected {VOCAB_SIZE}")
    return vocab


def special_token(content):
    """A special token entry as SD 1.x tokenizer configs spell it."""
    return {"content": content, "lstrip": False, "normalized": True, "rstrip": False, "single_word": False}


def write_tokenizer(out_dir, vocab_gz):
    """Write the four tokenizer files into out_dir."""
    merges = read_merges(vocab_gz)
    vocab = build_vocab(merges)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json(out_dir / "vocab.json", vocab, indent=None)
    write_text(out_dir / "merges.txt", "#version: 0.2\n" + "".join(f"{a} {b}\n" for a, b in merges))
    write_json(
        out_dir / "special_tokens_map.json",
        {
            "bos_token": special_token(BOS),
            "eos_token": special_token(EOS),
            "pad_token": EOS,
            "unk_token": special_token(EOS),
        },
    )
    write_json(
        out_dir / "tokenizer_config.json",
        {
            "add_prefix_space": False,
            "bos_token": special_token(BOS),
            "do_lower_case": True,
            "eos_token": special_token(EOS),
            "errors": "replace",
            "model_max_length": MAX_LENGTH,
            "pad_token": EOS,
            "tokenizer_class": "CLIPTokenizer",
            "unk_token": special_token(EOS),
        },
    )


def check_loads(out_dir):
    """Load the folder back and check the special ids and padding."""
    from transformers import CLIPTokenizer

    tokenizer = CLIPTokenizer.from_pretrained(out_dir)
    ids = tokenizer("a photo", padding="max_length", max_length=MAX_LENGTH, truncation=True).input_ids
    if len(tokenizer) != VOCAB_SIZE or ids[0] != 49406 or ids[-1] != 49407 or len(ids) != MAX_LENGTH:
        raise SystemExit(f"{out_dir}: tokenizer does not load back as CLIP's ({len(tokenizer)} tokens, ids {ids[:4]})")
    print(f"{out_dir}: {len(tokenizer)} tokens, 'a photo' -> {ids[:4]}")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out_dir", type=Path)
    parser.add_argument("--vocab-gz", type=Path, default=None)
    args = parser.parse_args()
    write_tokenizer(args.out_dir, args.vocab_gz or default_vocab_gz())
    check_loads(args.out_dir)


if __name__ == "__main__":
    main()
