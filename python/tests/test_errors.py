"""Bad arguments raise ValueError naming the argument; darts' errors raise darts.errors classes
with the message the command-line tool prints."""

import os
import subprocess

import numpy as np
import pytest

import darts
from darts import errors


def test_the_hierarchy():
    for name in errors.__all__:
        assert issubclass(getattr(errors, name), errors.DartsError)
        assert getattr(darts, name) is getattr(errors, name)
    assert issubclass(darts.FileError, OSError)
    assert issubclass(darts.MeshError, ValueError)


BAD_ARRAYS = [
    ("V", lambda V, F: (V[:, :2].copy(), F), "V must have shape (n, 3), got [620, 2]"),
    ("V", lambda V, F: (V.astype(np.int64), F), "V must hold floats, got dtype int64"),
    ("V", lambda V, F: (V.T.copy().T, F), "V is not C-contiguous"),
    ("V", lambda V, F: (V.tolist(), F), "V must be a numpy array, got list"),
    ("V", lambda V, F: (np.where(np.arange(620)[:, None] == 7, np.nan, V), F), "V[7, 0] is NaN: coordinates must be finite"),
    ("F", lambda V, F: (V, F.astype(np.float64)), "F must hold integers, got dtype float64"),
    ("F", lambda V, F: (V, F[:, :2].copy()), "F must have shape (n, 3), got [1236, 2]"),
    ("F", lambda V, F: (V, F[::2]), "F is not C-contiguous"),
    ("F", lambda V, F: (V, np.where(F == 5, 620, F)), "= 620 is out of range for 620 vertices"),
    ("F", lambda V, F: (V, np.where(F == 5, -1, F)), "= -1 is out of range for 620 vertices"),
    ("F", lambda V, F: (V, np.where(F == 5, 2**63 + 5, F).astype(np.uint64)), "beyond any mesh"),
]


@pytest.mark.parametrize("arg,make,message", BAD_ARRAYS, ids=[m for _, _, m in BAD_ARRAYS])
def test_bad_arrays_raise_value_error(cactus, arg, make, message):
    V, F = make(*cactus)
    for call in (darts.cotmatrix, darts.massmatrix, lambda V, F: darts.ARAP(V, F, 3, np.array([0]))):
        with pytest.raises(ValueError) as e:
            call(V, F)
        assert message in str(e.value)
        assert not isinstance(e.value, darts.DartsError)


def test_bad_handles_and_targets(cactus):
    V, F = cactus
    with pytest.raises(ValueError, match=r"b\[1\] = 9999 is out of range for 620 vertices"):
        darts.ARAP(V, F, 3, np.array([0, 9999]))
    with pytest.raises(ValueError, match="must hold integers"):
        darts.ARAP(V, F, 3, np.array([0.0, 1.0]))
    with pytest.raises(ValueError, match="dim = 2"):
        darts.ARAP(V, F, 2, np.array([0]))
    a = darts.ARAP(V, F, 3, np.array([0, 1]))
    with pytest.raises(ValueError, match="bc has 3 rows for 2 handles"):
        a.solve(V[:3])
    with pytest.raises(ValueError, match="initial_guess has 10 rows for 620 vertices"):
        a.solve(V[:2], V[:10])
    with pytest.raises(ValueError, match=r"bc\[1, 2\] is inf"):
        a.solve(np.array([[0.0, 0, 0], [0, 0, np.inf]]))
    with pytest.raises(ValueError, match="max_iter"):
        a.solve(V[:2], max_iter=-1)
    with pytest.raises(ValueError, match=r'unknown acceleration "newton" \(expected one of none, anderson, lbfgs\)'):
        a.solve(V[:2], acceleration="newton")
    with pytest.raises(ValueError, match="Anderson window 0 is out of range"):
        a.solve(V[:2], acceleration=("anderson", 0))
    with pytest.raises(ValueError, match="ARAP_ENERGY_TYPE_ELEMENTS"):
        darts.ARAP(V, F, 3, np.array([0]), energy=darts.ARAP_ENERGY_TYPE_ELEMENTS)


def test_arap_errors(cactus):
    V, F = cactus
    with pytest.raises(darts.ArapError, match="handle vertex v3 is given twice"):
        darts.ARAP(V, F, 3, np.array([3, 3]))
    # Two triangles apart from each other: the second has no handle.
    V2 = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 0, 0], [6, 0, 0], [5, 1, 0]], dtype=float)
    F2 = np.array([[0, 1, 2], [3, 4, 5]])
    with pytest.raises(darts.ArapError, match="connected component 1 .* has no handle or soft target"):
        darts.ARAP(V2, F2, 3, np.array([0]))


def test_mesh_errors():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    F = np.array([[0, 1, 2], [0, 1, 3], [0, 1, 2]])  # a repeated triangle
    with pytest.raises(darts.MeshError) as e:
        darts.cotmatrix(V, F)
    assert "face" in str(e.value)


def test_file_errors_name_file_and_line(tmp_path, repo):
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nv 0 1 zero\nf 1 2 3\n")
    with pytest.raises(darts.FileError) as e:
        darts.read_triangle_mesh(bad)
    assert f"{bad}:3:" in str(e.value)
    cli = repo / "target" / "release" / "darts"
    if cli.exists():  # the same message as the command-line tool
        out = subprocess.run([cli, "info", bad], capture_output=True, text=True)
        assert str(e.value) in out.stderr
    with pytest.raises(darts.FileError, match="No such file"):
        darts.read_triangle_mesh(tmp_path / "missing.off")
    # Writes create missing folders (the one folder rule of every command); a folder that is a
    # file is refused, naming it, and nothing is written.
    cactus = darts.read_triangle_mesh(darts.data_dir() / "cgal_arap" / "cactus.off")
    darts.write_triangle_mesh(tmp_path / "no" / "dir" / "x.obj", *cactus)
    assert (tmp_path / "no" / "dir" / "x.obj").is_file()
    (tmp_path / "file").write_text("")
    with pytest.raises(darts.FileError, match="is a file, not a folder"):
        darts.write_triangle_mesh(tmp_path / "file" / "x.obj", *cactus)
    assert (tmp_path / "file").read_text() == ""


def test_template_and_fit_errors():
    with pytest.raises(darts.TemplateError, match="unknown"):
        darts.Template.load("cape")
    t = darts.Template.load("skirt")
    with pytest.raises(darts.FitError, match='target line "collar" is not a feature line of the skirt template'):
        darts.fit(t, {"collar": t.lines["hem"]}, prior=None)
    with pytest.raises(TypeError, match='unknown option "iterations"'):
        darts.fit(t, t.lines, prior=None, iterations=3)
    with pytest.raises(darts.FitError, match="clearance"):
        darts.fit(t, t.lines, prior=None, clearance=-1.0)
    with pytest.raises(ValueError, match=r'targets\["hem"\] must have shape \(n, 3\)'):
        darts.fit(t, {"hem": t.lines["hem"][:, :2].copy()}, prior=None)
    with pytest.raises(ValueError, match="prior must be"):
        darts.fit(t, t.lines, prior=42)


def test_anim_errors(tmp_path):
    t = darts.Template.load("skirt")
    with pytest.raises(darts.AnimError, match="frames"):
        darts.animate(t, frames=(10, 5))
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n")
    with pytest.raises(darts.DartsError) as e:
        darts.animate(t, motion=bad)
    assert str(bad) in str(e.value)


def test_a_target_point_far_beyond_the_template_is_refused():
    t = darts.Template.load("skirt")
    hem = t.lines["hem"].copy()
    hem[3] = [1e308, 0.0, 0.0]
    with pytest.raises(darts.FitError, match=r'target line "hem" point 3 at \(1e308, 0e0, 0e0\) .* an outlier, or other units\?'):
        darts.fit(t, {"waist": t.lines["waist"], "hem": hem}, prior=None)
