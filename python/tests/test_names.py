"""Option names come from the library's tables: the package's lists are the library's, every
name is accepted as the command line spells it (``spokes-and-rims``) and as Python does
(``spokes_and_rims``), and an unknown one is a ValueError listing the valid ones."""

import os
import subprocess

import numpy as np
import pytest

import darts
from darts import _darts


def test_the_package_lists_are_the_librarys(repo):
    assert darts.CATEGORIES == tuple(_darts.categories())
    assert darts.MATERIALS == tuple(_darts.materials())
    assert len(darts.CATEGORIES) == 9 and "skirt" in darts.CATEGORIES
    for c in darts.CATEGORIES:
        assert (repo / "data" / "templates" / f"{c}.obj").is_file(), c
    assert _darts.energies() == ["spokes-and-rims", "spokes"]
    assert _darts.mass_kinds() == ["voronoi", "barycentric"]
    assert _darts.accelerations() == ["none", "anderson", "lbfgs"]
    assert _darts.solvers() == ["local-global", "lbfgs"]
    cli = repo / "target" / "release" / "darts"
    if cli.exists():  # the command-line tool lists the same categories
        out = subprocess.run([cli, "fit", "--category", "kilt", "--lines", "x", "-o", "y"], capture_output=True, text=True)
        assert f"(expected one of {', '.join(darts.CATEGORIES)})" in out.stderr


def test_energy_names_in_both_spellings_are_accepted(cactus):
    V, F = cactus
    b = np.array([0, 300])
    bc = V[b] + [0.0, 0.0, 0.1]
    results = {}
    for name in _darts.energies():
        for spelling in (name, name.replace("-", "_")):
            U = darts.ARAP(V, F, 3, b, energy=spelling).solve(bc, max_iter=3)
            assert np.array_equal(darts.arap(V, F, b, bc, max_iter=3, energy=spelling), U)
            results.setdefault(name, U)
            assert np.array_equal(results[name], U), spelling
    assert not np.array_equal(results["spokes"], results["spokes-and-rims"])
    with pytest.raises(ValueError, match=r'unknown ARAP energy "elements" \(expected one of spokes-and-rims, spokes\)'):
        darts.ARAP(V, F, 3, b, energy="elements")


def test_mass_solver_and_acceleration_names_in_both_spellings(cactus):
    V, F = cactus
    for name in _darts.mass_kinds():
        assert (darts.massmatrix(V, F, name) != darts.massmatrix(V, F, name.replace("-", "_"))).nnz == 0
    with pytest.raises(ValueError, match="unknown mass matrix type"):
        darts.massmatrix(V, F, "full")
    t = darts.Template.load("skirt")
    for spelling in ("local-global", "local_global"):
        r = darts.fit(t, t.lines, prior=None, solver=spelling, iters=2)
        assert r.report["iterations"] <= 2
    with pytest.raises(ValueError, match="unknown solver"):
        darts.fit(t, t.lines, prior=None, solver="newton")
    # A name alone has the library's default history.
    arap = darts.ARAP(V, F, 3, np.array([0, 300]))
    bc = V[[0, 300]] + [0.0, 0.0, 0.1]
    for name, history in [("anderson", 5), ("lbfgs", 3)]:
        assert np.array_equal(arap.solve(bc, max_iter=5, acceleration=name), arap.solve(bc, max_iter=5, acceleration=(name, history)))


def test_the_one_shot_arap_is_the_class_solve(cactus):
    V, F = cactus
    b = np.array([0, 300])
    bc = V[b] + [0.0, 0.0, 0.1]
    start = V + 0.01
    arap = darts.ARAP(V, F, 3, b)
    U = arap.solve(bc, start, max_iter=20, tol=1e-9, acceleration=("lbfgs", 4))
    assert np.array_equal(darts.arap(V, F, b, bc, 20, initial_guess=start, tol=1e-9, acceleration=("lbfgs", 4)), U)
    with pytest.raises(ValueError, match="initial_guess has 10 rows for 620 vertices"):
        darts.arap(V, F, b, bc, initial_guess=V[:10])
    with pytest.raises(ValueError, match="bc has 1 rows for 2 handles"):
        darts.arap(V, F, b, bc[:1])


def test_the_data_folder_is_the_librarys_lookup(monkeypatch, repo, tmp_path):
    installed = darts.data_dir()
    assert (installed / "makehuman" / "body_apose.obj").is_file()
    monkeypatch.setenv("DARTS_DATA", os.fspath(repo / "data"))
    assert darts.data_dir() == repo / "data"
    # A $DARTS_DATA without the bundled body gives way to the installed copy.
    monkeypatch.setenv("DARTS_DATA", os.fspath(tmp_path))
    assert darts.data_dir() == installed
