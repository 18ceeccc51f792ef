"""The table of tools/gpu/check.sh: lfvoid's figures from criterion's own results (the mean point
estimate in each benchmark's new/estimates.json, FLOPs from its new/benchmark.json) next to
PyTorch's from the JSON files the reference scripts wrote in the same run. Writes every figure to
one JSON file and prints a markdown table last.

    python tools/gpu/summarize.py --criterion DIR [--adapter NAME]
        [--torch-kernels F] [--torch-unet F] [--torch-agent F] [--json OUT] [--note TEXT ...]
"""

import argparse
import json
from pathlib import Path

KERNEL_GROUPS = ("matmul", "conv3x3", "attention")
DASH = "—"


def criterion_results(root):
    """Every benchmark under `root`: {"group", "function", "value", "flops", "seconds"}."""
    results = []
    for info in sorted(Path(root).glob("**/new/benchmark.json")):
        bench = json.loads(info.read_text())
        estimates = json.loads((info.parent / "estimates.json").read_text())
        throughput = bench.get("throughput") or {}
        results.append({
            "group": bench["group_id"],
            "function": bench.get("function_id"),
            "value": bench.get("value_str"),
            "flops": throughput.get("Elements"),
            "seconds": estimates["mean"]["point_estimate"] * 1e-9,
        })
    return results


def load(path):
    """A reference script's JSON, or None where it did not run."""
    return json.loads(Path(path).read_text()) if path and Path(path).exists() else None


def find(results, group_prefix, function_prefix):
    """Seconds of the first benchmark whose group and function start with these, or None."""
    for r in results:
        if r["group"].startswith(group_prefix) and (r["function"] or "").startswith(function_prefix):
            return r["seconds"]
    return None


def kernel_rows(results, torch_kernels):
    """(workload, lfvoid GFLOP/s, PyTorch GFLOP/s, peak GFLOP/s) per case, PyTorch's order first."""
    ours = {f"{r['group']}/{r['value']}": r["flops"] / r["seconds"] * 1e-9
            for r in results if r["group"] in KERNEL_GROUPS and r["function"] == "lfvoid" and r["flops"]}
    theirs = torch_kernels["cases"] if torch_kernels else {}
    peak = torch_kernels["peak_gflops"] if torch_kernels else None
    # lfvoid's own cases in the bench's group order (criterion's folders come sorted by name).
    only_ours = sorted((name for name in ours if name not in theirs),
                       key=lambda name: KERNEL_GROUPS.index(name.split("/")[0]))
    names = list(theirs) + only_ours
    return [(name, ours.get(name), theirs.get(name), peak) for name in names]


def fmt_time(seconds):
    if seconds is None:
        return DASH
    return f"{seconds:.2f} s" if seconds >= 1 else f"{seconds * 1e3:.1f} ms"


def ratio(slow, fast):
    return DASH if slow is None or fast is None else f"{slow / fast:.2f}"


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--criterion", required=True, help="criterion's output folder (CRITERION_HOME)")
    parser.add_argument("--adapter", help="the adapter lfvoid ran on, for the heading")
    parser.add_argument("--torch-kernels", help="bench_kernels_torch.py's JSON")
    parser.add_argument("--torch-unet", help="make_sd15_shaped.py --json's file")
    parser.add_argument("--torch-agent", help="bench_agent_torch.py --json's file")
    parser.add_argument("--json", help="write every figure here")
    parser.add_argument("--note", action="append", default=[], help="a line printed under the heading")
    args = parser.parse_args()
    results = criterion_results(args.criterion)
    torch_kernels, torch_unet, torch_agent = load(args.torch_kernels), load(args.torch_unet), load(args.torch_agent)

    # (workload, lfvoid cell, PyTorch cell, ratio cell), the ratio always lfvoid's time over PyTorch's.
    rows = []
    for name, ours, theirs, peak in kernel_rows(results, torch_kernels):
        share = f" ({ours / peak:.1%} of peak)" if ours is not None and peak else ""
        rows.append((f"{name.replace('/', ' ', 1)} (GFLOP/s)", DASH if ours is None else f"{ours:.1f}{share}",
                     DASH if theirs is None else f"{theirs:.1f}", ratio(theirs, ours)))
    if torch_kernels:
        rows.append((f"float32 peak: PyTorch {torch_kernels['peak_case']} matmul, TF32 off (GFLOP/s)", DASH,
                     f"{torch_kernels['peak_gflops']:.1f}", DASH))
    unet_seconds = (torch_unet or {}).get("seconds", {})
    pixels = (torch_unet or {}).get("pixels", 256)
    for dtype in ("f32", "f16"):
        ours = find(results, "unet SD-1.5 shapes", f"fused attention {dtype}")
        theirs = unet_seconds.get(dtype, {}).get("mean")
        rows.append((f"SD-1.5-shaped U-Net CFG call, {pixels} px, {dtype}", fmt_time(ours), fmt_time(theirs),
                     ratio(ours, theirs)))
    agent_seconds = (torch_agent or {}).get("seconds", {})
    for label, function, name in [("DrQ-v2 update, batch 256", "update batch", "update"),
                                  ("classifier round (10 steps, 128+128)", "classifier round", "classifier round")]:
        ours, theirs = find(results, "agent", function), agent_seconds.get(name, {}).get("mean")
        rows.append((label, fmt_time(ours), fmt_time(theirs), ratio(ours, theirs)))

    adapter = args.adapter or "unknown"
    devices = sorted({f"torch {t['torch']} on {t['device']}" for t in (torch_kernels, torch_unet, torch_agent) if t})
    if args.json:
        figures = {"adapter": adapter, "torch": {"kernels": torch_kernels, "unet": torch_unet, "agent": torch_agent},
                   "criterion": results, "notes": args.note,
                   "table": [dict(zip(("workload", "lfvoid", "pytorch", "ratio"), r)) for r in rows]}
        Path(args.json).write_text(json.dumps(figures, indent=1, ensure_ascii=False))
    print(f"lfvoid on {adapter}; PyTorch: {'; '.join(devices) or 'not run'}")
    for note in args.note:
        print(note)
    print("Kernel ratios are PyTorch's GFLOP/s over lfvoid's; every ratio is lfvoid's time over PyTorch's.\n")
    print("| workload | lfvoid | PyTorch | lfvoid / PyTorch time |")
    print("| --- | ---: | ---: | ---: |")
    for row in rows:
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
