"""PyTorch's side of benches/kernels.rs for tools/gpu/check.sh: the same matmul, 3x3 convolution
and attention cases in float32 on the CPU or a CUDA device, in GFLOP/s, and the device's float32
peak as PyTorch reaches it (one large matrix product with TF32 off, the rate the kernels of
benches/kernels.rs can aim at).

The case names are benches/kernels.rs's, so tools/gpu/summarize.py can pair each with
criterion's figure; a case only one side has shows up with a dash.

    python tools/gpu/bench_kernels_torch.py --device cuda --json FILE [--peak-size 8192]
"""

import argparse
import json
import statistics
import time

import torch
import torch.nn.functional as F

# (name, m, n, k, A stored transposed): C[m, n] = A[m, k] @ B[k, n].
MATMUL = [("1024^3", 1024, 1024, 1024, False), ("4096x320x320", 4096, 320, 320, False),
          ("4096x320x1280", 4096, 1280, 320, False), ("1024x640x640", 1024, 640, 640, False),
          ("drq head 256x1024x3268", 256, 1024, 3268, False), ("drq grad At 3268x1024x256", 3268, 1024, 256, True)]
# (name, batch, in channels, out channels, size, stride, padding) of a 3x3 convolution.
CONV = [("sd 320ch 64x64", 1, 320, 320, 64, 1, 1), ("sd 640ch 32x32", 1, 640, 640, 32, 1, 1),
        ("sd 1280ch 16x16", 1, 1280, 1280, 16, 1, 1), ("drq 9->32 s2 84x84 b256", 256, 9, 32, 84, 2, 0),
        ("drq 32->32 41x41 b256", 256, 32, 32, 41, 1, 0)]
# (name, heads, query length, key length, head dim).
ATTENTION = [("self 8h 4096 d40", 8, 4096, 4096, 40), ("cross 8h 4096x77 d40", 8, 4096, 77, 40)]


def seconds_per_call(fn, device, budget):
    """Mean seconds of `fn` over at least 3 calls and about `budget` seconds, after two untimed
    calls, the device synchronised before each clock reading."""

    def synchronize():
        if device.type == "cuda":
            torch.cuda.synchronize(device)

    fn()
    fn()
    times = []
    while len(times) < 3 or sum(times) < budget:
        synchronize()
        start = time.perf_counter()
        fn()
        synchronize()
        times.append(time.perf_counter() - start)
    return statistics.fmean(times)


def cases(device):
    """(group, name, flops, call) for every case of benches/kernels.rs."""
    rand = lambda *shape: torch.rand(*shape, device=device) * 2 - 1
    for name, m, n, k, transpose_a in MATMUL:
        a, b = (rand(k, m).t() if transpose_a else rand(m, k)), rand(k, n)
        yield "matmul", name, 2 * m * n * k, lambda a=a, b=b: a @ b
    for name, batch, cin, cout, size, stride, padding in CONV:
        x, w = rand(batch, cin, size, size), rand(cout, cin, 3, 3)
        out = (size + 2 * padding - 3) // stride + 1
        flops = 2 * batch * cout * cin * 9 * out * out
        yield "conv3x3", name, flops, lambda x=x, w=w, s=stride, p=padding: F.conv2d(x, w, stride=s, padding=p)
    for name, heads, lq, lk, d in ATTENTION:
        q, k, v = rand(1, heads, lq, d), rand(1, heads, lk, d), rand(1, heads, lk, d)
        yield "attention", name, 4 * heads * lq * lk * d, lambda q=q, k=k, v=v: F.scaled_dot_product_attention(q, k, v)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu", help="cpu (default), cuda, cuda:1, ...")
    parser.add_argument("--json", required=True, help="where to write the figures")
    parser.add_argument("--peak-size", type=int, default=8192, help="side of the square product that gives the peak")
    parser.add_argument("--budget", type=float, default=0.5, help="seconds of timed calls per case")
    args = parser.parse_args()
    device = torch.device(args.device)
    # Plain float32 arithmetic, as lfvoid's kernels do: no TF32 tensor cores in either product.
    torch.backends.cuda.matmul.allow_tf32 = False
    torch.backends.cudnn.allow_tf32 = False
    torch.manual_seed(0)
    where = torch.cuda.get_device_name(device) if device.type == "cuda" else f"CPU, {torch.get_num_threads()} threads"
    n = args.peak_size
    a, b = torch.rand(n, n, device=device), torch.rand(n, n, device=device)
    peak = 2 * n**3 / seconds_per_call(lambda: a @ b, device, args.budget) * 1e-9
    del a, b
    print(f"torch {torch.__version__} {where}: float32 peak {peak:.0f} GFLOP/s ({n}^3 matrix product, TF32 off)")
    figures = {"torch": torch.__version__, "device": where, "peak_gflops": peak, "peak_case": f"{n}^3", "cases": {}}
    for group, name, flops, call in cases(device):
        gflops = flops / seconds_per_call(call, device, args.budget) * 1e-9
        figures["cases"][f"{group}/{name}"] = gflops
        print(f"  {group:<10} {name:<26} {gflops:>10.1f} GFLOP/s")
    with open(args.json, "w") as file:
        json.dump(figures, file, indent=1)


if __name__ == "__main__":
    main()
