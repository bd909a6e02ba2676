"""Templates, fits and animation as arrays."""

import json

import numpy as np
import pytest

import darts
from conftest import Ticker


@pytest.mark.parametrize("category", darts.CATEGORIES)
def test_every_template_loads_with_its_lines_on_its_mesh(category):
    t = darts.Template.load(category)
    assert t.category == category
    V, F = t.V, t.F
    assert V.shape[1] == 3 and F.shape[1] == 3 and F.max() < len(V)
    assert t.lines and set(t.lines) == set(t.line_vertices)
    for name, points in t.lines.items():
        assert np.array_equal(points, V[t.line_vertices[name]])
    faces, bary = t.body_map
    assert faces.shape == (len(V),) and bary.shape == (len(V), 3)
    assert np.allclose(bary.sum(axis=1), 1.0)


def test_a_template_saves_and_loads_back(tmp_path):
    t = darts.Template.load("short-pants")
    t.save(tmp_path)
    back = darts.Template.load("short-pants", library=tmp_path)
    assert np.array_equal(back.V, t.V) and np.array_equal(back.F, t.F)


def test_a_fit_follows_its_target_lines_outside_the_body():
    t = darts.Template.load("skirt")
    hem = t.lines["hem"]
    c = hem.mean(axis=0)
    targets = {"waist": t.lines["waist"], "hem": c + (hem - c) * [1.2, 1.0, 1.2]}
    r = darts.fit(t, targets)
    assert r.V.shape == t.V.shape and np.array_equal(r.F, t.F)
    assert r.report["line_error_max"] < 0.01  # decimetres: under 1 mm
    assert r.report["vertices_inside_prior"] == 0
    assert np.abs(r.V - t.V).max() > 0.1
    # The options of `darts fit` by name change the fit.
    rigid = darts.fit(t, targets, rigid=True, iters=50, anderson=0)
    assert rigid.report["iterations"] <= 50
    assert not np.array_equal(rigid.V, r.V)


def test_a_prior_in_other_units_or_axes_is_refused_as_on_the_command_line():
    t = darts.Template.load("skirt")
    V, F = darts.read_triangle_mesh(str(darts.data_dir() / "makehuman" / "body_apose.obj"))
    for bad in (V / 10.0, np.ascontiguousarray(V[:, [0, 2, 1]])):  # other units; Z up
        with pytest.raises(darts.errors.FileError, match="prior"):
            darts.fit(t, {"waist": t.lines["waist"]}, prior=(bad, F), iters=2)
    with pytest.raises(darts.errors.FitError, match="an outlier, or other units"):
        darts.fit(t, {"waist": t.lines["waist"] * 1e5}, iters=2)


def test_a_fit_from_a_lines_file_equals_the_fit_from_arrays(tmp_path):
    t = darts.Template.load("short-sleeve-upper")
    gt, targets = darts.synthetic_case(t, seed=5)
    path = tmp_path / "lines.json"
    path.write_text(json.dumps({"lines": [{"name": n, "points": p.tolist(), "closed": True} for n, p in targets.items()]}))
    from_file = darts.fit(t, path, iters=100)
    from_arrays = darts.fit(t, targets, iters=100)
    assert np.array_equal(from_file.V, from_arrays.V)


def test_synthetic_cases_are_deterministic():
    a = darts.synthetic_case("long-pants", seed=3)
    b = darts.synthetic_case("long-pants", seed=3)
    c = darts.synthetic_case("long-pants", seed=4)
    assert np.array_equal(a[0].V, b[0].V) and not np.array_equal(a[0].V, c[0].V)
    assert set(a[1]) == set(darts.Template.load("long-pants").lines)


def test_animation_poses_body_and_garment_together():
    t = darts.Template.load("long-pants")
    a = darts.animate(t, frames=(0, 4))
    assert a.bodies.shape[0] == 4 and a.garments.shape == (4, len(t.V), 3)
    assert [r["frame"] for r in a.reports] == [0, 1, 2, 3]
    assert np.abs(a.garments[3] - a.garments[0]).max() > 0.0  # it moves
    # A clip's range is retargeted from its own first frame: `pose` is the range of one frame.
    body, garment = darts.pose(t, frame=2)
    one = darts.animate(t, frames=(2, 3))
    assert np.array_equal(body, one.bodies[0]) and np.array_equal(garment, one.garments[0])
    assert body.shape == a.bodies[2].shape


def test_ctrl_c_stops_a_long_fit_and_threads_run_meanwhile():
    import os
    import signal
    import threading

    t = darts.Template.load("long-sleeve-dress")
    gt, targets = darts.synthetic_case(t, seed=1)
    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with Ticker() as ticker, pytest.raises(KeyboardInterrupt):
            darts.fit(t, targets, iters=10**6, tol=0.0)
        during = ticker.during
    finally:
        timer.cancel()
    assert during > 1000, during  # the fit ran without the GIL


def _obj_vertices(path):
    return np.array([[float(x) for x in line.split()[1:4]] for line in path.read_text().splitlines() if line.startswith("v ")])


def test_animation_frames_are_those_darts_animate_writes(tmp_path, repo):
    import subprocess

    cli = repo / "target" / "release" / "darts"
    if not cli.exists():
        pytest.skip("needs the command-line tool (cargo build --release)")
    clip = darts.data_dir() / "motion" / "01_01.bvh"
    out = tmp_path / "anim"
    subprocess.run(
        [cli, "animate", "--category", "skirt", "--motion", clip, "--frames", "60..66", "--correct", "--warm", "--correct-iters", "5", "-o", out],
        check=True,
        capture_output=True,
    )
    a = darts.animate("skirt", frames=(60, 66), correct=True, warm=True, correct_iters=5)
    written = json.loads((out / "penetration.json").read_text())["frames"]
    assert [r["frame"] for r in a.reports] == list(range(6))  # output frames, as the files number them
    assert a.reports == written
    for k in range(6):
        assert np.array_equal(a.garments[k], _obj_vertices(out / "frames" / f"garment_{k:04}.obj")), k
        assert np.array_equal(a.bodies[k], _obj_vertices(out / "frames" / f"body_{k:04}.obj")), k
    with pytest.raises(ValueError, match="warm"):
        darts.animate("skirt", frames=(0, 2), warm=True)
