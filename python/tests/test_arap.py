"""ARAP: darts.ARAP and its libigl aliases against libigl's arap_solve on the same problems
(within 1e-4 of the bounding box, as the Rust oracle tests), soft targets, reports, and the GIL
and Ctrl-C behaviour of long solves."""

import os
import signal
import sys
import threading
import time

import numpy as np
import pytest

import darts
from conftest import REPO, Ticker, bbox_diagonal

igl = pytest.importorskip("igl")


def numbers(path):
    with open(path) as f:
        return [float(x) for ln in f for x in ln.split("#")[0].split()]


def cactus_problem():
    """CGAL's cactus with the handles of its .sel file, the moved ones by its .def matrix."""
    V, F = darts.read_triangle_mesh(darts.data_dir() / "cgal_arap" / "cactus.off")
    status = np.array(numbers(darts.data_dir() / "cgal_arap" / "cactus.sel"), dtype=np.int64)
    M = np.array(numbers(darts.data_dir() / "cgal_arap" / "cactus.def")).reshape(4, 4)
    fixed, moved = np.flatnonzero(status == 0), np.flatnonzero(status == 2)
    hom = np.hstack([V[moved], np.ones((len(moved), 1))]) @ M.T
    b = np.concatenate([fixed, moved])
    bc = np.vstack([V[fixed], hom[:, :3] / hom[:, 3:4]])
    return V, F, b, bc


def body_problem():
    """The T-pose body: feet fixed, head moved."""
    V, F = darts.read_triangle_mesh(REPO / "data" / "makehuman" / "body_tpose.obj")
    fixed, moved = np.flatnonzero(V[:, 1] < -7.5), np.flatnonzero(V[:, 1] > 7.8)
    b = np.concatenate([fixed, moved])
    return V, F, b, np.vstack([V[fixed], V[moved] + [0.5, -0.5, 0.8]])


PROBLEMS = {"cactus": cactus_problem, "body": body_problem}
ENERGIES = ["ARAP_ENERGY_TYPE_SPOKES_AND_RIMS", "ARAP_ENERGY_TYPE_SPOKES"]
# Whole-run tolerances (relative to the bounding-box diagonal) against the double-precision
# reference and libigl, as tests/oracle_arap.rs: libigl fits its rotations in float32, and the spokes
# iteration on the body amplifies rounding about 14-fold per iteration from its 4th on.
TOLERANCES = {("body", "ARAP_ENERGY_TYPE_SPOKES"): (1e-4, 1e-2)}
DEFAULT_TOLERANCES = (1e-9, 1e-4)


def igl_arap(V, F, b, bc, energy, iters):
    d = igl.ARAPData()
    d.energy = getattr(igl, energy)
    d.max_iter = iters
    igl.arap_precomputation(V, F, 3, b.astype(np.int32), d)
    return igl.arap_solve(bc, d, V.copy())


@pytest.mark.parametrize("energy", ENERGIES)
@pytest.mark.parametrize("problem", list(PROBLEMS))
def test_arap_equals_libigl(problem, energy):
    sys.path.insert(0, str(REPO / "tests" / "oracle"))
    from arap_oracle import SPOKES, SPOKES_AND_RIMS, arap_reference

    V, F, b, bc = PROBLEMS[problem]()
    ref_tol, igl_tol = TOLERANCES.get((problem, energy), DEFAULT_TOLERANCES)
    kind = SPOKES if energy == "ARAP_ENERGY_TYPE_SPOKES" else SPOKES_AND_RIMS
    reference = arap_reference(V, F, b, bc, kind, 10)
    diag = bbox_diagonal(V)
    arap = darts.ARAP(V, F, 3, b, energy=getattr(darts, energy))
    U = arap.solve(bc, V, max_iter=10)
    assert np.abs(U - reference).max() <= ref_tol * diag
    assert np.abs(U - igl_arap(V, F, b, bc, energy, 10)).max() <= igl_tol * diag
    assert np.array_equal(U[b], bc)  # handles exactly on their targets
    assert np.abs(U - V).max() > 1e-2 * diag  # and the problem really deforms
    r = arap.report
    assert r["iterations"] == 10 and len(r["energies"]) == 11
    assert np.all(np.diff(r["energies"]) <= 1e-12 * r["energies"][0])  # never increases
    # The one-shot call and libigl 2.6's own names give the same result.
    assert np.array_equal(darts.arap(V, F, b, bc, max_iter=10, energy=getattr(darts, energy)), U)
    data = darts.ARAPData()
    data.max_iter = 10
    data.energy = getattr(darts, energy)
    darts.arap_precomputation(V, F, 3, b.astype(np.int32), data)
    assert np.array_equal(darts.arap_solve(bc, data, V.copy()), U)


def test_libigl_enum_members_are_accepted():
    V, F, b, bc = cactus_problem()
    U = darts.ARAP(V, F, 3, b, energy=igl.ARAP_ENERGY_TYPE_SPOKES).solve(bc, V)
    assert np.array_equal(U, darts.ARAP(V, F, 3, b, energy="spokes").solve(bc, V))


def test_accelerated_solves_reach_libigl_energy_sooner():
    V, F, b, bc = cactus_problem()
    arap = darts.ARAP(V, F, 3, b)
    arap.solve(bc, max_iter=100)
    plain = arap.report["energies"]
    for acc in ["anderson", ("lbfgs", 5)]:
        arap.solve(bc, max_iter=30, acceleration=acc)
        assert arap.report["energies"][-1] <= plain[30]


def test_soft_targets_pull_without_handles_moving(cactus):
    V, F = cactus
    b = np.flatnonzero(V[:, 2] < V[:, 2].min() + 0.05 * np.ptp(V[:, 2]))
    top = int(np.argmax(V[:, 2]))
    arap = darts.ARAP(V, F, 3, b, soft=np.array([top]), soft_weights=np.array([10.0]))
    U0 = arap.solve(V[b], max_iter=50, tol=1e-10)
    assert np.abs(U0 - V).max() < 1e-9  # soft target at rest: nothing moves
    arap.set_soft_targets(V[[top]] + [0.1, 0.0, 0.0])
    U1 = arap.solve(V[b], max_iter=50, tol=1e-10)
    assert 0.0 < U1[top, 0] - V[top, 0] < 0.1
    arap.set_soft_weights(np.array([1000.0]))
    U2 = arap.solve(V[b], max_iter=50, tol=1e-10)
    assert U1[top, 0] < U2[top, 0] < V[top, 0] + 0.1


def test_a_libigl_script_runs_with_only_the_import_changed(tmp_path):
    """The same script with `import igl` and with `import darts as igl`."""
    script = '''
import numpy as np
import {module}
V, F = igl.read_triangle_mesh(MESH)
L = igl.cotmatrix(V, F)
b = np.array([0, 1, 2, 300, 301, 302], dtype=np.int32)
bc = V[b].copy()
bc[3:] += [0.0, 0.0, 0.3]
data = igl.ARAPData()
data.max_iter = 10
igl.arap_precomputation(V, F, 3, b, data)
U = igl.arap_solve(bc, data, V.copy())
igl.write_triangle_mesh(OUT, U, F)
result = (L, U)
'''
    mesh = str(darts.data_dir() / "cgal_arap" / "cactus.off")
    results = {}
    for module, name in [("igl", "libigl"), ("darts as igl", "darts")]:
        env = {"MESH": mesh, "OUT": str(tmp_path / f"{name}.obj")}
        exec(script.format(module=module), env)
        results[name] = env["result"]
        assert (tmp_path / f"{name}.obj").exists()
    (L1, U1), (L2, U2) = results["libigl"], results["darts"]
    assert abs(L1 - L2).max() <= 1e-12 * abs(L1).max()
    V, _ = darts.read_triangle_mesh(mesh)
    assert np.abs(U1 - U2).max() <= 1e-4 * bbox_diagonal(V)


def long_problem():
    V, F = darts.read_triangle_mesh(REPO / "data" / "makehuman" / "body_tpose.obj")
    b = np.flatnonzero(V[:, 1] < -7.5)
    return darts.ARAP(V, F, 3, b), V[b]


def test_a_solve_releases_the_gil():
    arap, bc = long_problem()
    with Ticker() as ticker:
        arap.solve(bc, max_iter=60)
    during = ticker.during
    # With the GIL held for the whole solve, the counting thread could not run at all.
    assert during > 1000, during


def test_ctrl_c_stops_a_long_solve():
    arap, bc = long_problem()
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            arap.solve(bc, max_iter=10**7)
    finally:
        timer.cancel()
    # The solver is still usable afterwards.
    arap.solve(bc, max_iter=2)
    assert arap.report["iterations"] == 2
