"""PyTorch baseline for benches/agent.rs: one full DrQ-v2 update (critic and encoder, actor,
target critic) at batch 256 on 84x84x9 stacks, and one classifier round (10 mixup steps of 128
positives and 128 negatives through the encoder and a 10-head [39200 -> 1024 -> 2] ensemble),
on the CPU or a CUDA device, timed per call (the device synchronised before each clock reading).

    python tools/reference/bench_agent_torch.py [--repeats 5] [--threads N] [--only update|"classifier round"]
        [--device cpu|cuda] [--json FILE]
"""

import argparse
import json
import statistics
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

from drqv2_nets import Agent, Sizes, random_offsets, shift

BATCH, ACTIONS, HIDDEN, HEADS = 256, 3, 1024, 10
SIZES = Sizes(obs=(9, 84, 84), action_dim=ACTIONS)
FEATURES = SIZES.repr_dim()


def random_shift(x):
    return shift(x, random_offsets(x.shape[0]))


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=0, help="0: PyTorch's default")
    parser.add_argument("--only", choices=["update", "classifier round"], help="time one of the two")
    parser.add_argument("--device", default="cpu", help="where to run: cpu (default), cuda, cuda:1, ...")
    parser.add_argument("--json", help="also write the timings to this file")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    torch.manual_seed(0)
    agent = Agent(SIZES, device=device)
    obs = (torch.rand(BATCH, *SIZES.obs) * 255.0).to(device)
    next_obs = (torch.rand(BATCH, *SIZES.obs) * 255.0).to(device)
    batch = {"obs": obs, "next_obs": next_obs, "action": torch.rand(BATCH, ACTIONS) * 2 - 1,
             "reward": torch.randn(BATCH, 1), "discount": torch.full((BATCH, 1), 0.99 ** 3)}
    batch = {name: value.to(device) for name, value in batch.items()}

    def update():
        noise = {"obs_shift": random_offsets(BATCH), "next_obs_shift": random_offsets(BATCH),
                 "critic_noise": torch.randn(BATCH, ACTIONS), "actor_noise": torch.randn(BATCH, ACTIONS)}
        agent.update(batch, {name: value.to(device) for name, value in noise.items()}, 0.2)

    encoder = agent.encoder
    w1 = nn.Parameter(torch.randn(HEADS, FEATURES, HIDDEN, device=device) / FEATURES ** 0.5)
    b1 = nn.Parameter(torch.zeros(HEADS, 1, HIDDEN, device=device))
    w2 = nn.Parameter(torch.randn(HEADS, HIDDEN, 2, device=device) / HIDDEN ** 0.5)
    b2 = nn.Parameter(torch.zeros(HEADS, 1, 2, device=device))
    ensemble_opt = torch.optim.Adam([w1, b1, w2, b2], lr=1e-4)
    positives, negatives = obs[:128], next_obs[:128]
    labels = torch.cat([torch.tensor([[0.0, 1.0]]).repeat(128, 1), torch.tensor([[1.0, 0.0]]).repeat(128, 1)])
    labels = labels.to(device)

    def classifier_round():
        for _ in range(10):
            with torch.no_grad():
                x = torch.cat([encoder(random_shift(positives)), encoder(random_shift(negatives))])
            perm = torch.stack([torch.randperm(256, device=device) for _ in range(HEADS)])
            lam = torch.rand(HEADS, 1, 1, device=device)
            mx = lam * x.unsqueeze(0) + (1 - lam) * x[perm]
            my = lam * labels.unsqueeze(0) + (1 - lam) * labels[perm]
            logits = torch.relu(mx @ w1 + b1) @ w2 + b2
            loss = -(my * F.log_softmax(logits, -1)).sum(-1).mean(1).sum()
            ensemble_opt.zero_grad(set_to_none=True)
            loss.backward()
            ensemble_opt.step()

    def synchronize():
        if device.type == "cuda":
            torch.cuda.synchronize(device)

    where = (torch.cuda.get_device_name(device) if device.type == "cuda"
             else f"CPU, {torch.get_num_threads()} threads")
    results = {"torch": torch.__version__, "device": where, "repeats": args.repeats, "seconds": {}}
    for name, fn in [("update", update), ("classifier round", classifier_round)]:
        if args.only and args.only != name:
            continue
        fn()
        times = []
        for _ in range(args.repeats):
            synchronize()
            start = time.perf_counter()
            fn()
            synchronize()
            times.append(time.perf_counter() - start)
        times.sort()
        results["seconds"][name] = {"mean": statistics.fmean(times), "median": statistics.median(times),
                                    "min": times[0]}
        print(f"torch {torch.__version__} {where}, {name}: median {statistics.median(times) * 1e3:.0f} ms "
              f"(mean {statistics.fmean(times) * 1e3:.0f}, min {times[0] * 1e3:.0f}) over {args.repeats}")
    if args.json:
        with open(args.json, "w") as file:
            json.dump(results, file, indent=1)


if __name__ == "__main__":
    main()
