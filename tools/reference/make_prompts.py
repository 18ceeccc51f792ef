"""Write tests/fixtures/tokenizer/prompts.json: CLIP token ids for many ASCII prompts.

Ids come from transformers' CLIPTokenizer loaded from the tokenizer folder,
padded with EOS to 77 and truncated, exactly as StableDiffusionPipeline
tokenizes a prompt. The prompts cover punctuation, digits, case,
contractions, runs of whitespace, tabs and newlines, the empty string,
over-long prompts around the 77-token boundary and the paper's prompts.

Usage: make_prompts.py TOKENIZER_DIR OUT_JSON
"""

import argparse
import json
from pathlib import Path

from fixture_io import write_text

MAX_LENGTH = 77

PAPER_PROMPTS = [
    "A photo of a sks cube and a gripper on a white table",
    "A photo of a red sks cube and a gripper on a white table",
    "A robot white table with markings on it",
    "A robot white table with nothing on it",
    "A red cylinder on a white table",
    "A green cylinder on a white table",
    "A white table with a yellow duck light",
    "A white table with a dark duck light",
    "a photo of a Franka robot gripper",
    "a photo of a red cube",
    "a photo of a sks cube",
    "a sks robot arm",
    "a robot arm",
]

PLAIN_PROMPTS = [
    "a photo of a cat",
    "a photograph of an astronaut riding a horse",
    "A high resolution photo of a mountain lake at sunrise",
    "an oil painting of a lighthouse in a storm",
    "a bowl of fruit on a wooden kitchen counter",
    "a robot gripper picking up a blue block",
    "a cluttered desk with a laptop and a coffee mug",
    "a close-up of a green LED on a circuit board",
    "an empty white table in a bright room",
    "a yellow rubber duck floating in a bathtub",
    "sks",
    "cube",
    "a",
    "robot",
    "tabletop manipulation scene, top-down view",
    "supercalifragilisticexpialidocious",
    "antidisestablishmentarianism and pneumonoultramicroscopicsilicovolcanoconiosis",
    "xqzjv wrtpl mnbvcxz",
    "photorealistic, 8k, ultra detailed, octane render, trending on artstation",
    "a red cube left of a blue sphere, right of a green cone",
]

CASE_PROMPTS = [
    "A PHOTO OF A CAT",
    "a PhOtO oF a CaT",
    "ROBOT Gripper ON a WHITE table",
    "SKS Cube",
    "McDonald's iPhone NASA eBay",
    "CamelCaseWordsRunTogether",
]

PUNCTUATION_PROMPTS = [
    "a cat, a dog, and a bird.",
    "hello!!! world???",
    "what is this?",
    "wow... really...",
    "a (very) [big] {red} <cube>",
    "red/green/blue",
    "snake_case_words_here",
    "kebab-case-words-here",
    "a photo of a cat; a photo of a dog: both",
    "\"quoted text\" and 'single quotes'",
    "`backticks` and ~tildes~",
    "email@example.com",
    "https://example.com/path?query=1&x=2",
    "#hashtag @mention $dollar %percent ^caret &amp *star",
    "a+b=c, a-b=d, a*b=e, a/b=f",
    "!!!",
    "...",
    "-",
    "((masterpiece)), best quality, (detailed:1.2)",
    "a|b|c",
    "back\\slash",
    "fish &amp; chips",
    "semi;colon:colon",
    "a photo of a cat!",
    "a photo of a cat .",
    "a photo of a cat,",
    "a,b.c;d:e!f?g",
    "(a)",
]

DIGIT_PROMPTS = [
    "1234567890",
    "3 red cubes and 2 blue cubes",
    "the year 2023",
    "3.14159 is pi",
    "version 1.5 of the model",
    "0",
    "a 512x512 image",
    "1st 2nd 3rd 4th place",
    "10,000 people",
    "-42 degrees",
    "route 66",
    "v1-5-pruned-emaonly",
    "007",
    "a robot arm with 7 degrees of freedom",
]

CONTRACTION_PROMPTS = [
    "it's a cat",
    "don't do that",
    "we're here",
    "they've gone",
    "I'm happy",
    "we'll see",
    "he'd go",
    "IT'S LOUD",
    "DON'T SHOUT",
    "the robot's gripper isn't open",
    "rock 'n' roll",
    "o'clock",
    "'s 't 're 've 'm 'll 'd",
    "cats' toys",
]

WHITESPACE_PROMPTS = [
    "",
    " ",
    "   ",
    "\t",
    "\n",
    " a photo of a cat ",
    "   leading spaces",
    "trailing spaces   ",
    "a    photo     of    a    cat",
    "a\tphoto\tof\ta\tcat",
    "a photo\nof a cat",
    "line one\n\nline two",
    "mixed \t \n whitespace \r\n here",
    "\n\ta photo of a cat\n\t",
    "a  b",
    "a \t\t b",
    "\r\n",
]

SPECIAL_TOKEN_PROMPTS = [
    "<|startoftext|>",
    "a photo <|endoftext|> of a cat",
]


def over_long_prompts():
    """Prompts at and past the 77-token limit (75 content tokens fit between BOS and EOS)."""
    return [
        " ".join(["a"] * 74),
        " ".join(["a"] * 75),
        " ".join(["a"] * 76),
        " ".join(["a"] * 100),
        " ".join(["cube"] * 80),
        "A photo of a sks cube and a gripper on a white table, " * 8,
        ", ".join(f"item {n}" for n in range(60)),
        "a very long prompt describing " + " and ".join(
            f"a {colour} {shape}" for colour in ["red", "green", "blue", "yellow", "white", "black"]
            for shape in ["cube", "sphere", "cone", "cylinder"]
        ),
        "supercalifragilisticexpialidocious " * 12,
        "!" * 200,
    ]


def all_prompts():
    """Every prompt in a fixed order."""
    prompts = (
        PAPER_PROMPTS
        + PLAIN_PROMPTS
        + CASE_PROMPTS
        + PUNCTUATION_PROMPTS
        + DIGIT_PROMPTS
        + CONTRACTION_PROMPTS
        + WHITESPACE_PROMPTS
        + SPECIAL_TOKEN_PROMPTS
        + over_long_prompts()
    )
    if len(set(prompts)) != len(prompts):
        raise SystemExit("prompt list has duplicates")
    if not all(prompt.isascii() for prompt in prompts):
        raise SystemExit("prompt list must be ASCII")
    return prompts


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("tokenizer_dir", type=Path)
    parser.add_argument("out_json", type=Path)
    args = parser.parse_args()

    from transformers import CLIPTokenizer

    tokenizer = CLIPTokenizer.from_pretrained(args.tokenizer_dir)
    prompts = all_prompts()
    ids = tokenizer(prompts, padding="max_length", max_length=MAX_LENGTH, truncation=True).input_ids
    rows = [json.dumps({"prompt": p, "ids": row}) for p, row in zip(prompts, ids)]
    write_text(args.out_json, "[\n" + ",\n".join(rows) + "\n]\n")
    truncated = sum(len(tokenizer(p).input_ids) > MAX_LENGTH for p in prompts)
    print(f"{args.out_json}: {len(prompts)} prompts, {truncated} truncated")


if __name__ == "__main__":
    main()
