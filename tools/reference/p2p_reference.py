"""Prompt-to-prompt and Directed Diffusion attention controllers on torch tensors, written from
../shared/PAPER.md section 5 (not copied from any repository), as the reference for lfvoid's
`EditController` (src/diffusion/control/).

Probabilities are [B, H, Lq, Lk] CFG batches [uncond src, uncond tgt..., cond src, cond tgt...];
`cond_start` is the batch index of the conditional source row; only the rows after it change.
A site is a dict: step, num_steps, cross (bool), res (h, w), place ("down" | "mid" | "up"),
cond_start. A spec is a dict with the fields of `EditSpec`: source_prompt, target_prompts,
num_steps, cross_steps, self_steps, reweight [(word, weight)], blend_words, directed (None or
bbox [x0, x1, y0, y1], tokens, trailing, steps, weaken, mode "p2p-dd" | "dd").

    ref = EditReference(spec, CLIPTokenizer.from_pretrained(folder))
    if ref.wants(site): probs = ref.edit(site, probs)
    latents = ref.end_step(step, latents)          # after each DDIM step

On a diffusers U-Net: `state = install(unet, ref, (H, W), num_steps, cond_start)`, then set
`state["step"]` before each U-Net call. On the tiny fixture U-Nets an identity edit (same prompt,
cross = self = 1) gives the plain U-Net's output to 2e-6 with the target rows equal to the source's.
"""

import math

import torch
import torch.nn.functional as F

CONTEXT = 77
MAX_SELF_PIXELS = 32 * 32
BLEND_THRESHOLD = 0.3
BLEND_START = 0.2


# ---- words and tokens ---------------------------------------------------------------------------


def prompt_tokens(tokenizer, prompt):
    """(77 ids, [(word, [positions])], position of the first end-of-text token). Words are split
    on whitespace; each word's tokens follow the previous word's, after the start token."""
    ids = tokenizer(prompt, padding="max_length", max_length=CONTEXT, truncation=True).input_ids
    eos = 1 + min(len(tokenizer(prompt).input_ids) - 2, CONTEXT - 2)
    words, start = [], 1
    for word in prompt.split():
        end = start + len(tokenizer(word).input_ids) - 2
        words.append((word, list(range(min(start, eos), min(end, eos)))))
        start = end
    return ids, words, eos


def positions_of(words, word):
    """Token positions of every occurrence of `word`; KeyError when absent."""
    found = [p for w, positions in words if w == word for p in positions]
    if not any(w == word for w, _ in words):
        raise KeyError(f"{word!r} is not among {[w for w, _ in words]}")
    return found


def replace_mapper(source, target):
    """Replace: word k of the target reads word k of the source; equal token counts map token to
    token, otherwise every target token of the word gets the source word's tokens weighted
    1/len(target word). The start token maps to itself; the padding after the words maps in order,
    shifted by the length difference, clamped at position 76. Returns (weights [77 src, 77 tgt],
    alpha [77])."""
    (_, source_words, source_eos), (_, target_words, target_eos) = source, target
    if len(source_words) != len(target_words):
        raise ValueError("Replace needs the same number of words")
    weights, alpha = torch.zeros(CONTEXT, CONTEXT), torch.zeros(CONTEXT)

    def link(s, t, w):
        weights[s, t] = w
        alpha[t] = 1.0

    link(0, 0, 1.0)
    for (_, sp), (_, tp) in zip(source_words, target_words):
        if len(sp) == len(tp):
            for s, t in zip(sp, tp):
                link(s, t, 1.0)
        else:
            for t in tp:
                for s in sp:
                    link(s, t, 1.0 / len(tp))
    for t in range(target_eos, CONTEXT):
        link(min(source_eos + t - target_eos, CONTEXT - 1), t, 1.0)
    return weights, alpha


def align(source_ids, target_ids, gap=0, match=1, mismatch=-1):
    """Global alignment of two id sequences; for each target position, the aligned source position
    or None. Ties in the traceback (from the ends) prefer an unmatched target token, then a skipped
    source token, then a pair."""
    n, m = len(source_ids), len(target_ids)
    score = [[0] * (m + 1) for _ in range(n + 1)]
    for i in range(n + 1):
        for j in range(m + 1):
            if i == 0 or j == 0:
                score[i][j] = gap * (i + j)
                continue
            pair = match if source_ids[i - 1] == target_ids[j - 1] else mismatch
            score[i][j] = max(score[i][j - 1] + gap, score[i - 1][j] + gap, score[i - 1][j - 1] + pair)
    aligned, i, j = [None] * m, n, m
    while i > 0 and j > 0:
        if score[i][j] == score[i][j - 1] + gap:
            j -= 1
        elif score[i][j] == score[i - 1][j] + gap:
            i -= 1
        else:
            aligned[j - 1] = i - 1 if source_ids[i - 1] == target_ids[j - 1] else None
            i, j = i - 1, j - 1
    return aligned


def refine_mapper(source, target):
    """Refine as prompt-to-prompt's refinement mapper builds it: the unpadded id sequences (start
    token to the first end token) aligned; aligned target tokens read their source token (alpha
    1), the sequence's other tokens keep their own maps (alpha 0), and every position after the
    target's end token reads the source's same position (alpha 1)."""
    (source_ids, _, source_eos), (target_ids, _, target_eos) = source, target
    weights, alpha = torch.zeros(CONTEXT, CONTEXT), torch.zeros(CONTEXT)
    for t, s in enumerate(align(source_ids[: source_eos + 1], target_ids[: target_eos + 1])):
        if s is not None:
            weights[s, t], alpha[t] = 1.0, 1.0
    for t in range(target_eos + 1, CONTEXT):
        weights[t, t], alpha[t] = 1.0, 1.0
    return weights, alpha


def choose_mapper(source, target):
    """("replace" | "refine", weights, alpha): Replace when the word counts match."""
    if len(source[1]) == len(target[1]):
        return ("replace", *replace_mapper(source, target))
    return ("refine", *refine_mapper(source, target))


# ---- step windows and Directed Diffusion --------------------------------------------------------


def fraction_of(fraction, n):
    """int(fraction * n), as the reference code computes step counts."""
    return int(fraction * n)


def box_cells(bbox, res):
    """(top, left, height, width) of the box on a map of res = (h, w): columns from x, rows
    from y, each edge int(side * coordinate)."""
    x0, x1, y0, y1 = bbox
    h, w = res
    left, right, top, bottom = int(w * x0), int(w * x1), int(h * y0), int(h * y1)
    return top, left, bottom - top, right - left


def linspace(start, end, n, i):
    return start if n <= 1 else start + (end - start) * i / (n - 1)


def gaussian(height, width):
    """Directed Diffusion's Gaussian [height, width] in float64: x = linspace(0, h, h) down the
    rows, y = linspace(0, w, w) along the columns, centre (int(h/2), int(w/2)), sigma (h/2, w/2);
    empty for a box covering no cell."""
    if height == 0 or width == 0:
        return torch.zeros(height, width, dtype=torch.float64)
    xs = torch.tensor([linspace(0.0, height, height, i) for i in range(height)], dtype=torch.float64)
    ys = torch.tensor([linspace(0.0, width, width, i) for i in range(width)], dtype=torch.float64)
    mx, my, sx, sy = height // 2, width // 2, height / 2, width / 2
    e = (xs[:, None] - mx) ** 2 / (2 * sx * sx) + (ys[None, :] - my) ** 2 / (2 * sy * sy)
    return 1.0 / (2 * math.pi * sx * sy) * torch.exp(-e)


def strength(step, steps):
    """0.5 * tau with tau = linspace(9, 0, steps)[step]."""
    return 0.5 * linspace(9.0, 0.0, steps, step)


def token_mask(eos, tokens, trailing):
    """[77]: 1 at the chosen tokens and `trailing` positions from the first end-of-text token
    (capped at 76)."""
    mask = torch.zeros(CONTEXT)
    for i in list(tokens) + list(range(eos, min(eos + trailing, CONTEXT))):
        mask[i] = 1.0
    return mask


# ---- the edits on probabilities -----------------------------------------------------------------


def edit_cross(probs, cond_start, mapper=None, alpha=None, weight=None, directed=None):
    """Rewrites the target rows: v = own; with a mapper [T, Lk, Lk] v = alpha * (source mapped) +
    (1 - alpha) * v; v *= weight [T, Lk]; with `directed` (dict: res, cells, gauss, strength,
    weaken, mask [T, Lk]) v = v * strength + G inside the box at strengthened tokens, v * weaken
    elsewhere."""
    out = probs.clone()
    source, own = probs[cond_start], probs[cond_start + 1 :]
    v = own
    if mapper is not None:
        mapped = torch.einsum("hqw,twn->thqn", source, mapper)
        a = alpha[:, None, None, :]
        v = a * mapped + (1 - a) * v
    if weight is not None:
        v = v * weight[:, None, None, :]
    if directed is not None:
        h, w = directed["res"]
        top, left, bh, bw = directed["cells"]
        inside_cells = torch.zeros(h, w, dtype=torch.bool)
        inside_cells[top : top + bh, left : left + bw] = True
        g = torch.zeros(h, w)
        g[top : top + bh, left : left + bw] = directed["gauss"].to(torch.float32)
        inside = inside_cells.reshape(1, 1, h * w, 1) & (directed["mask"][:, None, None, :] != 0)
        s = torch.tensor(directed["strength"], dtype=torch.float64).to(torch.float32)
        v = torch.where(inside, v * s + g.reshape(1, 1, h * w, 1), v * directed["weaken"])
    out[cond_start + 1 :] = v
    return out


def inject_self(probs, cond_start):
    """Every target row becomes the source row."""
    out = probs.clone()
    out[cond_start + 1 :] = probs[cond_start]
    return out


def local_blend(latents, layer_sums, alpha_layers, threshold=BLEND_THRESHOLD):
    """LocalBlend on latents [P, C, H, W] (source first) from `layer_sums`, a list of per-layer
    cross maps summed over the steps so far, each [P, heads, h, w, 77], and `alpha_layers` [P, 77]
    (1 at each prompt's blend-word tokens). Returns (latents, masks [T, H, W])."""
    maps = torch.cat([(m * alpha_layers[:, None, None, None, :]).sum(-1) for m in layer_sums], dim=1).mean(1)
    pooled = F.max_pool2d(maps[:, None], 3, stride=1, padding=1)
    resized = F.interpolate(pooled, size=latents.shape[2:], mode="nearest")[:, 0]
    peak = resized.flatten(1).max(1).values[:, None, None]
    above = torch.where(peak > 0, resized / peak, torch.zeros_like(resized)) > threshold
    masks = (above[:1] | above[1:]).float()
    out = latents.clone()
    out[1:] = latents[:1] + masks[:, None] * (latents[1:] - latents[:1])
    return out, masks


# ---- the controller -----------------------------------------------------------------------------


class EditReference:
    """The controller of an edit spec (see the module doc), with LocalBlend's running sums."""

    def __init__(self, spec, tokenizer):
        self.spec = spec
        source = prompt_tokens(tokenizer, spec["source_prompt"])
        self.targets = [prompt_tokens(tokenizer, p) for p in spec["target_prompts"]]
        chosen = [choose_mapper(source, t) for t in self.targets]
        self.kinds = [c[0] for c in chosen]
        self.mapper = torch.stack([c[1] for c in chosen])
        self.alpha = torch.stack([c[2] for c in chosen])
        s = spec["num_steps"]
        self.cross_until = fraction_of(spec["cross_steps"], s + 1)
        self.self_steps = range(fraction_of(0.0, s), fraction_of(spec["self_steps"], s))
        weight = torch.ones(len(self.targets), CONTEXT)
        for t, (_, words, _) in enumerate(self.targets):
            for word, w in spec["reweight"]:
                weight[t, positions_of(words, word)] = w
        self.weight = weight
        prompts = [source] + self.targets
        self.blend = None
        if spec["blend_words"]:
            alpha_layers = torch.zeros(len(prompts), CONTEXT)
            for p, (_, words, _) in enumerate(prompts):
                for word in spec["blend_words"]:
                    for i in positions_of(words, word) if any(w == word for w, _ in words) else []:
                        alpha_layers[p, i] = 1.0
            self.blend = {"alpha": alpha_layers, "sums": {}, "start": fraction_of(BLEND_START, s)}
        d = spec.get("directed")
        if d is not None:
            self.dd_mask = torch.stack([token_mask(eos, d["tokens"], d["trailing"]) for _, _, eos in self.targets])

    def wants(self, site):
        d = self.spec.get("directed")
        if d is not None:
            return site["cross"] and site["step"] < d["steps"]
        if site["cross"]:
            return site["step"] < self.cross_until or self._blend_wants(site)
        h, w = site["res"]
        return site["step"] in self.self_steps and h * w <= MAX_SELF_PIXELS

    def _blend_wants(self, site):
        h, w = site["res"]
        return self.blend is not None and site["cross"] and site["place"] != "mid" and h * w <= 32 * 32

    def edit(self, site, probs):
        c, d = site["cond_start"], self.spec.get("directed")
        if d is not None:
            top, left, bh, bw = box_cells(d["bbox"], site["res"])
            directed = {
                "res": site["res"],
                "cells": (top, left, bh, bw),
                "gauss": gaussian(bh, bw),
                "strength": strength(site["step"], d["steps"]),
                "weaken": d["weaken"],
                "mask": self.dd_mask,
            }
            mapper = self.mapper if d["mode"] == "p2p-dd" else None
            return edit_cross(probs, c, mapper, self.alpha, None, directed)
        if not site["cross"]:
            return inject_self(probs, c)
        if site["step"] < self.cross_until:
            probs = edit_cross(probs, c, self.mapper, self.alpha, self.weight)
        if self._blend_wants(site):
            # The maps as the U-Net uses them, after the edit: the reference code's store holds the
            # tensor it then edits in place.
            h, w = site["res"]
            cond = probs[c:].reshape(probs.shape[0] - c, probs.shape[1], h, w, CONTEXT)
            key = (site["place"], site.get("block", 0), site.get("layer", 0), h, w)
            sums = self.blend["sums"]
            sums[key] = sums[key] + cond if key in sums else cond.clone()
        return probs

    def end_step(self, step, latents):
        """LocalBlend after step `step` (from int(0.2 * S) on), with the cross maps of the smallest
        resolution outside the middle block (16x16 of SD 1.x's 64x64 latents: down block 2 and up
        block 1); the masks used are kept in `self.masks`."""
        if self.blend is None or step < self.blend["start"]:
            return latents
        smallest = min(mh * mw for (_, _, _, mh, mw) in self.blend["sums"])
        layers = [m for (_, _, _, mh, mw), m in sorted(self.blend["sums"].items()) if mh * mw == smallest]
        latents, self.masks = local_blend(latents, layers, self.blend["alpha"])
        return latents


# ---- on a diffusers U-Net -----------------------------------------------------------------------


class EditProcessor:
    """A diffusers attention processor for a U-Net transformer's attn1 / attn2 that hands the
    probabilities [B, H, Lq, Lk] of wanted calls to `control` (an EditReference) and runs diffusers'
    plain AttnProcessor elsewhere. `state` holds step, num_steps and cond_start, set by the caller
    before each U-Net call; `latent_size` (H, W) gives each call's map resolution."""

    def __init__(self, name, control, state, latent_size):
        from diffusers.models.attention_processor import AttnProcessor

        parts = name.split(".")
        self.place = {"down_blocks": "down", "mid_block": "mid", "up_blocks": "up"}[parts[0]]
        self.block = 0 if self.place == "mid" else int(parts[1])
        self.layer = int(parts[parts.index("attentions") + 1])
        self.control, self.state, self.latent_size = control, state, latent_size
        self.plain = AttnProcessor()

    def __call__(self, attn, hidden_states, encoder_hidden_states=None, attention_mask=None, *args, **kwargs):
        h, w = self.latent_size
        scale = math.isqrt(h * w // hidden_states.shape[1])
        site = dict(self.state, cross=encoder_hidden_states is not None, res=(h // scale, w // scale),
                    place=self.place, block=self.block, layer=self.layer)
        if not self.control.wants(site):
            return self.plain(attn, hidden_states, encoder_hidden_states, attention_mask)
        context = hidden_states if encoder_hidden_states is None else encoder_hidden_states
        query = attn.head_to_batch_dim(attn.to_q(hidden_states))
        key, value = attn.head_to_batch_dim(attn.to_k(context)), attn.head_to_batch_dim(attn.to_v(context))
        probs = attn.get_attention_scores(query, key, attention_mask)
        batch = hidden_states.shape[0]
        probs = self.control.edit(site, probs.reshape(batch, attn.heads, *probs.shape[1:]))
        out = attn.batch_to_head_dim(torch.bmm(probs.reshape(batch * attn.heads, *probs.shape[2:]), value))
        return attn.to_out[1](attn.to_out[0](out))


def install(unet, control, latent_size, num_steps, cond_start):
    """Puts an EditProcessor on every attention layer of `unet`; returns the state dict whose
    "step" the sampling loop advances (and whose "cond_start" it may change)."""
    state = {"step": 0, "num_steps": num_steps, "cond_start": cond_start}
    unet.set_attn_processor({n: EditProcessor(n, control, state, latent_size) for n in unet.attn_processors})
    return state
