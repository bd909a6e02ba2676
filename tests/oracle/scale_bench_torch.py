"""PyTorch eager peer figure for darts' SCALE inference bench (CPU, eval mode, no grad).

The darts layout of scale_oracle.py (UNet + MLP with residual, normal and color heads) with seeded
random weights, on ONE posmap [1,3,res,res]. K valid pixels = the first K flat indices of a seeded
random permutation, sorted; M pq points per patch = the regular grid with end points if M is a square
(>= 4), else seeded uniform in [0,1]^2. Each repeat times three phases:

* unet:  features = UNet(posmap)
* mlp:   gather the K features + MLP on the K*M rows + the local-frame transform with random frames
         T [K,3,3]: points = T r + base (base = the posmap's xyz at the pixel), normals = normalize(T n)
* total: both, end to end (its own wall time, not the sum of the two medians)

After 3 warm-up runs it prints ONE JSON line on stdout:
{"threads", "points", "unet_ms", "mlp_ms", "total_ms" (medians), "torch"}; progress goes to stderr.

Usage: python scale_bench_torch.py --threads 2 --res 32 --patches 798 --points-per-patch 16 --repeats 15
"""
import argparse
import json
import math
import os
import statistics
import sys
import time

import torch
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from scale_oracle import Scale, pixel_uv, pq_grid, randomize  # noqa: E402

WARMUP = 3


def points_per_patch(m):
    """Regular side x side grid with end points if m is a square >= 4, else seeded uniform."""
    side = math.isqrt(m)
    if side >= 2 and side * side == m:
        return pq_grid(side)
    return torch.rand(m, 2)


def run(model, posmap, valid, uv, pq, frames, base):
    """One inference; returns (unet seconds, mlp seconds, total seconds, points, normals)."""
    t0 = time.perf_counter()
    features = model.unet(posmap)
    t1 = time.perf_counter()
    out = model.decode(features, valid, uv, pq)
    r, n = out["residuals"][0], out["normals"][0]  # [K, M, 3]
    points = torch.einsum("kij,kmj->kmi", frames, r) + base.unsqueeze(1)
    normals = F.normalize(torch.einsum("kij,kmj->kmi", frames, n), dim=2)
    _ = out["colors"]  # computed by the decoder as part of the darts layout
    t2 = time.perf_counter()
    return t1 - t0, t2 - t1, t2 - t0, points, normals


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--threads", type=int, default=2, help="torch.set_num_threads")
    ap.add_argument("--res", type=int, default=32, help="posmap resolution (multiple of 32)")
    ap.add_argument("--patches", type=int, required=True, help="K, valid pixels (patches)")
    ap.add_argument("--points-per-patch", type=int, required=True, help="M, pq points per patch")
    ap.add_argument("--repeats", type=int, default=15, help="timed repeats (after 3 warm-up runs)")
    ap.add_argument("--nf", type=int, default=32, help="UNet base filter count")
    ap.add_argument("--hsize", type=int, default=256, help="MLP hidden size")
    ap.add_argument("--seed", type=int, default=0, help="torch.manual_seed")
    args = ap.parse_args()
    n = args.res * args.res
    if not 0 < args.patches <= n:
        ap.error(f"--patches must be in 1..{n}")
    if args.points_per_patch < 1 or args.repeats < 1:
        ap.error("--points-per-patch and --repeats must be positive")

    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    model = Scale("darts", args.nf, args.hsize)
    randomize(model)
    model.eval()
    posmap = 0.5 * torch.randn(1, 3, args.res, args.res)
    valid = torch.sort(torch.randperm(n)[: args.patches]).values
    uv = pixel_uv(valid, args.res)
    pq = points_per_patch(args.points_per_patch)
    frames = torch.randn(args.patches, 3, 3)
    base = posmap[0].flatten(1)[:, valid].t()  # [K, 3]

    times = {"unet": [], "mlp": [], "total": []}
    with torch.no_grad():
        for i in range(WARMUP + args.repeats):
            tu, tm, tt, _, _ = run(model, posmap, valid, uv, pq, frames, base)
            if i >= WARMUP:
                for key, t in zip(("unet", "mlp", "total"), (tu, tm, tt)):
                    times[key].append(1e3 * t)
            print(f"run {i + 1}/{WARMUP + args.repeats}: total {1e3 * tt:.1f} ms", file=sys.stderr)

    med = {key: round(statistics.median(v), 3) for key, v in times.items()}
    print(json.dumps({"threads": args.threads, "points": args.patches * args.points_per_patch,
                      "unet_ms": med["unet"], "mlp_ms": med["mlp"], "total_ms": med["total"],
                      "torch": torch.__version__}))


if __name__ == "__main__":
    main()
