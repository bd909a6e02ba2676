#!/usr/bin/env python3
"""libigl oracle for the foundation benchmark (examples/bench_foundation.rs).

For every OBJ path given, times (one untimed warm-up, then the median of --repeats runs, wall clock
via time.perf_counter):
  - read_ms:        igl.read_triangle_mesh(path) -> (V f64[n,3], F i64[m,3]);
  - cotmatrix_ms:   igl.cotmatrix(V, F) -> scipy CSC (includes the nanobind copy to scipy);
  - cotmatrix_entries_ms: igl.cotmatrix_entries(V, F), the per-face half-cotangents alone, to show how
    much of cotmatrix is the sparse assembly.
The files darts writes are already triangles, so no triangulation happens in either library.
Also reports vertex/face counts, nnz and trace of L so the caller can check that both libraries
computed the same matrix. Prints one JSON object on stdout.

Usage: libigl_foundation.py [--repeats N] mesh.obj...
"""

import argparse
import importlib.metadata
import json
import os
import statistics
import sys
import time

import igl
import numpy as np


def timed(fn, repeats, warmup=1):
    """Runs fn warmup + repeats times; returns (last result, list of timed ms).

    The previous result is released before the clock starts, so freeing it is never timed.
    """
    result = None
    for _ in range(warmup):
        result = None
        result = fn()
    times = []
    for _ in range(repeats):
        result = None
        t0 = time.perf_counter()
        result = fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return result, times


def bench(path, repeats):
    (V, F), read_ms = timed(lambda: igl.read_triangle_mesh(path), repeats)
    L, cot_ms = timed(lambda: igl.cotmatrix(V, F), repeats)
    _, entries_ms = timed(lambda: igl.cotmatrix_entries(V, F), repeats)
    return {
        "path": path,
        "vertices": int(V.shape[0]),
        "faces": int(F.shape[0]),
        "v_dtype": str(V.dtype),
        "f_dtype": str(F.dtype),
        "read_ms": statistics.median(read_ms),
        "read_ms_all": read_ms,
        "cotmatrix_ms": statistics.median(cot_ms),
        "cotmatrix_ms_all": cot_ms,
        "cotmatrix_entries_ms": statistics.median(entries_ms),
        "cotmatrix_entries_ms_all": entries_ms,
        "nnz": int(L.nnz),
        "trace": float(L.diagonal().sum()),
        "abs_sum": float(np.abs(L.data).sum()),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("paths", nargs="+", help="triangle OBJ files")
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per operation (median reported)")
    args = ap.parse_args()
    if args.repeats < 1:
        ap.error("--repeats must be at least 1")
    out = {
        "tool": "libigl",
        "version": importlib.metadata.version("libigl"),
        "numpy": np.__version__,
        "python": sys.version.split()[0],
        "repeats": args.repeats,
        "env": {k: os.environ[k] for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS") if k in os.environ},
        "meshes": [bench(p, args.repeats) for p in args.paths],
    }
    json.dump(out, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
