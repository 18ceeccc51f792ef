"""Writes tests/fixtures/optim/adam.json: two steps of torch.optim.Adam and torch.optim.AdamW
(single-tensor path, float32) on fixed parameters and gradients, for the fused kernels' parity
test. Run with a Python that has torch: python tools/reference/make_optim_golden.py"""

import json
import pathlib

import torch

OUT = pathlib.Path(__file__).resolve().parents[2] / "tests" / "fixtures" / "optim" / "adam.json"


def values(shape, seed):
    generator = torch.Generator().manual_seed(seed)
    return torch.randn(shape, generator=generator, dtype=torch.float32)


def run(optimizer_class, options):
    param = values((5, 7), 1).clone().requires_grad_(True)
    grads = [values((5, 7), 2) * 0.1, values((5, 7), 3) * 3.0]
    optimizer = optimizer_class([param], foreach=False, **options)
    steps = []
    for grad in grads:
        param.grad = grad.clone()
        optimizer.step()
        steps.append(param.detach().flatten().tolist())
    return {"options": options, "grads": [g.flatten().tolist() for g in grads], "after_steps": steps}


def main():
    initial = values((5, 7), 1)
    fixture = {
        "shape": [5, 7],
        "initial": initial.flatten().tolist(),
        "adam": run(torch.optim.Adam, {"lr": 1e-2, "betas": [0.9, 0.999], "eps": 1e-8, "weight_decay": 0.1}),
        "adamw": run(torch.optim.AdamW, {"lr": 1e-2, "betas": [0.9, 0.999], "eps": 1e-8, "weight_decay": 0.1}),
        "torch": torch.__version__,
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(fixture, indent=1) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
