"""A benchmark, not a timed test: darts against libigl in one process on the same problem,
printing medians and ratios (run with `-s` to see them), and the binding's overhead over the Rust
code's own time. It asserts only that both compute the same thing.

Size: the T-pose body subdivided `DARTS_BENCH_LEVELS` times (default 1: 54k vertices; 2 gives
the 214k-vertex problem of `examples/bench_arap.rs`)."""

import os
import statistics
import time

import numpy as np
import pytest

import darts
from conftest import REPO, bbox_diagonal

igl = pytest.importorskip("igl")

REPEATS = int(os.environ.get("DARTS_BENCH_REPEATS", "3"))
LEVELS = int(os.environ.get("DARTS_BENCH_LEVELS", "1"))
ITERATIONS = 10


def median_seconds(f, repeats=REPEATS):
    times, value = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        value = f()
        times.append(time.perf_counter() - t)
    return statistics.median(times), value


def interleaved(python_call, rust_seconds, repeats=REPEATS):
    """Medians of the Python call's wall time and of the Rust code's own time, the two run in
    turn so that the machine's load drifts over both alike; and the Python call's last value."""
    py, rust, value = [], [], None
    for _ in range(repeats):
        t = time.perf_counter()
        value = python_call()
        py.append(time.perf_counter() - t)
        rust.append(rust_seconds())
    return statistics.median(py), statistics.median(rust), value


def test_darts_against_libigl_on_a_subdivided_body():
    V0, F0 = darts.read_triangle_mesh(REPO / "data" / "makehuman" / "body_tpose.obj")
    V, F = igl.upsample(V0, F0, LEVELS) if LEVELS else (V0, F0)
    V, F = np.ascontiguousarray(V), np.ascontiguousarray(F)
    fixed, moved = np.flatnonzero(V[:, 1] < -7.5), np.flatnonzero(V[:, 1] > 7.8)
    b = np.concatenate([fixed, moved])
    bc = np.vstack([V[fixed], V[moved] + [0.5, -0.5, 0.8]])
    rows = []

    t_igl, L_igl = median_seconds(lambda: igl.cotmatrix(V, F))
    t_darts, t_rust, L = interleaved(
        lambda: darts.cotmatrix(V, F), lambda: darts._darts.rust_seconds("cotmatrix", V, F, 1)
    )
    assert abs(L - L_igl).max() <= 1e-12 * abs(L_igl).max()
    rows.append(("cotmatrix", t_igl, t_darts, t_rust))

    def igl_setup():
        d = igl.ARAPData()
        d.max_iter = ITERATIONS
        igl.arap_precomputation(V, F, 3, b.astype(np.int32), d)
        return d

    t_igl, data = median_seconds(igl_setup)
    # The Rust side from the same arrays: the mesh build and the set-up.
    t_darts, t_rust, arap = interleaved(
        lambda: darts.ARAP(V, F, 3, b), lambda: darts._darts.rust_seconds("arap", V, F, 1, b)
    )
    rows.append(("ARAP precompute", t_igl, t_darts, t_rust))

    t_igl, U_igl = median_seconds(lambda: igl.arap_solve(bc, data, V.copy()))
    solves = []

    def darts_solve():
        U = arap.solve(bc, V, max_iter=ITERATIONS)
        s = arap.report["seconds"]
        solves.append(s["local"] + s["global"] + s["acceleration"])
        return U

    t_darts, U = median_seconds(darts_solve)
    assert np.abs(U - U_igl).max() <= 1e-4 * bbox_diagonal(V)
    per = lambda t: t / ITERATIONS
    rows.append(("ARAP per iteration", per(t_igl), per(t_darts), per(statistics.median(solves))))

    print(f"\n{len(V)} vertices, {len(F)} triangles, {len(b)} handles, medians of {REPEATS}")
    print(f"{'step':<20} {'libigl ms':>10} {'darts ms':>10} {'ratio':>7} {'Rust ms':>10} {'binding':>8}")
    for name, ti, td, tr in rows:
        print(f"{name:<20} {1e3 * ti:>10.2f} {1e3 * td:>10.2f} {ti / td:>6.2f}x {1e3 * tr:>10.2f} {100 * (td / tr - 1):>7.1f}%")
