#!/usr/bin/env python3
"""libigl side of the ARAP benchmark (examples/bench_arap.rs).

For one problem written by the Rust example (an OFF mesh from darts' writer, handle ids and targets as
.npy), runs libigl's spokes-and-rims ARAP from the rest positions:
  - precompute_s: igl.arap_precomputation(V, F, 3, b, data), wall clock (time.perf_counter);
  - solve_s:      igl.arap_solve(bc, data, V) with data.max_iter = --iterations, wall clock;
                  per_iteration_s = solve_s / iterations (libigl reports nothing per iteration);
writes the result U_igl (float64, C order, n x 3) to --out, and prints one JSON object on stdout.
The OFF is parsed with numpy's text reader at full double precision, without building Python token
lists, so the process' peak resident set stays close to what libigl itself needs.

Usage: libigl_arap.py --mesh P.off --b P_b.npy --bc P_bc.npy --iterations 100 --out P_U_igl.npy
       libigl_arap.py --mesh P.off --b P_b.npy --bc P_bc.npy --precompute-only
"""

import argparse
import importlib.metadata
import json
import os
import sys
import time

import igl
import numpy as np


def read_off(path):
    """(V f64[n,3], F i64[m,3]) of a triangle OFF as darts writes it ("OFF", "n m 0", rows)."""
    with open(path, "rb") as f:
        magic = f.readline().strip()
        if magic != b"OFF":
            raise ValueError(f"{path}: not an OFF file ({magic!r})")
        counts = f.readline().split()
        nv, nf = int(counts[0]), int(counts[1])
        V = np.fromfile(f, dtype=np.float64, count=3 * nv, sep=" ")
        F = np.fromfile(f, dtype=np.int64, count=4 * nf, sep=" ")
    if V.size != 3 * nv or F.size != 4 * nf:
        raise ValueError(f"{path}: truncated ({V.size // 3}/{nv} vertices, {F.size // 4}/{nf} faces)")
    F = F.reshape(nf, 4)
    if not np.all(F[:, 0] == 3):
        raise ValueError(f"{path}: not all faces are triangles")
    return V.reshape(nv, 3), np.ascontiguousarray(F[:, 1:])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mesh", required=True, help="triangle OFF")
    ap.add_argument("--b", required=True, help="handle vertex ids, int64 .npy (k,)")
    ap.add_argument("--bc", required=True, help="handle targets, float64 .npy (k,3), same order as --b")
    ap.add_argument("--iterations", type=int, default=100, help="arap_solve max_iter")
    ap.add_argument("--out", help="where to write U_igl (.npy); required unless --precompute-only")
    ap.add_argument("--precompute-only", action="store_true",
                    help="only read the problem and time arap_precomputation (one JSON line)")
    args = ap.parse_args()
    if args.iterations < 1:
        ap.error("--iterations must be at least 1")
    if args.out is None and not args.precompute_only:
        ap.error("--out is required unless --precompute-only")

    t0 = time.perf_counter()
    V, F = read_off(args.mesh)
    b = np.load(args.b).astype(np.int32)
    bc = np.ascontiguousarray(np.load(args.bc), dtype=np.float64)
    read_s = time.perf_counter() - t0
    if bc.shape != (len(b), 3):
        raise ValueError(f"bc has shape {bc.shape}, expected ({len(b)}, 3)")

    data = igl.ARAPData()
    data.energy = igl.ARAP_ENERGY_TYPE_SPOKES_AND_RIMS
    data.max_iter = args.iterations
    t0 = time.perf_counter()
    igl.arap_precomputation(V, F, 3, b, data)
    precompute_s = time.perf_counter() - t0
    if args.precompute_only:
        json.dump({"tool": "libigl", "precompute_s": precompute_s}, sys.stdout)
        sys.stdout.write("\n")
        return

    U0 = V.copy()
    t0 = time.perf_counter()
    U = igl.arap_solve(bc, data, U0)
    solve_s = time.perf_counter() - t0

    U = np.ascontiguousarray(U, dtype=np.float64)
    partial = args.out + ".partial.npy"
    np.save(partial, U)
    os.replace(partial, args.out)
    out = {
        "tool": "libigl",
        "version": importlib.metadata.version("libigl"),
        "numpy": np.__version__,
        "python": sys.version.split()[0],
        "vertices": int(V.shape[0]),
        "faces": int(F.shape[0]),
        "handles": int(len(b)),
        "iterations": args.iterations,
        "read_s": read_s,
        "precompute_s": precompute_s,
        "solve_s": solve_s,
        "per_iteration_s": solve_s / args.iterations,
        "handle_max_error": float(np.abs(U[b] - bc).max()) if len(b) else 0.0,
        "moved_max": float(np.abs(U - V).max()),
        "env": {k: os.environ[k] for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS") if k in os.environ},
    }
    json.dump(out, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
