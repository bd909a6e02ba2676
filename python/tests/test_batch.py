"""Batch fitting: the same job list gives the same results serially and on a local Ray instance
with two workers, down to the last bit of every position and file."""

import csv
import json
import os

import numpy as np
import pytest

import darts
from darts import batch

ray = pytest.importorskip("ray")


@pytest.fixture(scope="module")
def jobs():
    js = batch.synthetic_jobs(warps=2, categories=["skirt", "short-pants"])
    for j in js:
        j.options = {"iters": 120}
    return js


@pytest.fixture(scope="module")
def local_ray():
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    os.environ.setdefault("RAY_AUTH_MODE", "disabled")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_ray_gives_the_serial_results_exactly(tmp_path, jobs, local_ray):
    serial = batch.run_serial(jobs, tmp_path / "serial")
    on_ray = batch.run_ray(jobs, tmp_path / "ray")
    assert [r.name for r in serial] == [r.name for r in on_ray] == [j.name for j in jobs]
    for a, b in zip(serial, on_ray):
        assert np.array_equal(a.V, b.V), a.name
        assert a.report["energies"] == b.report["energies"]
        for f in [f"{a.category}.obj", f"{a.category}.json"]:
            assert (tmp_path / "serial" / a.name / f).read_bytes() == (tmp_path / "ray" / a.name / f).read_bytes()
        # Reports agree on everything but the wall-clock timings.
        timings = {"setup_seconds", "solve_seconds"}
        read = lambda d: {k: v for k, v in json.load(open(tmp_path / d / a.name / "report.json")).items() if k not in timings}
        assert read("serial") == read("ray")
    rows = list(csv.DictReader(open(tmp_path / "ray" / "summary.csv")))
    assert [r["job"] for r in rows] == [j.name for j in jobs]
    assert (tmp_path / "ray" / "summary.md").read_text().count("\n") == len(jobs) + 2
    # No temporary folder or file is left behind.
    assert not [p for p in os.listdir(tmp_path / "ray") if p.startswith(".")]


def test_a_job_list_file_runs_from_the_command_line(tmp_path, jobs):
    t = darts.Template.load("skirt")
    lines = tmp_path / "lines.json"
    import json

    lines.write_text(json.dumps({"lines": [{"name": n, "points": p.tolist(), "closed": True} for n, p in t.lines.items()]}))
    (tmp_path / "jobs.json").write_text(json.dumps([{"name": "a", "category": "skirt", "lines": "lines.json", "options": {"iters": 20}}]))
    assert batch.main(["--jobs", str(tmp_path / "jobs.json"), "--out", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "a" / "skirt.obj").exists()
    (tmp_path / "bad.json").write_text(json.dumps([{"name": "a", "category": "skirt"}]))
    assert batch.main(["--jobs", str(tmp_path / "bad.json"), "--out", str(tmp_path / "o2")]) == 1


def test_simulation_jobs_on_ray_give_the_serial_frames_exactly(tmp_path, local_ray):
    sims = [batch.SimJob(c, c, frames=(1, 26)) for c in ["skirt", "long-pants"]]
    serial = batch.run_serial(sims, tmp_path / "serial")
    on_ray = batch.run_ray(sims, tmp_path / "ray")
    for a, b in zip(serial, on_ray):
        assert a.V.shape == (5, len(darts.Template.load(a.category).V), 3)
        assert np.array_equal(a.V, b.V), a.name
        saved = np.load(tmp_path / "ray" / a.name / "garments.npy")
        assert np.array_equal(saved, a.V)
        assert a.report["summary"]["max_depth_mm"] <= 1.0
    rows = list(csv.DictReader(open(tmp_path / "ray" / "summary.csv")))
    assert [r["job"] for r in rows] == ["skirt", "long-pants"]
    assert "median_ms" in rows[0]
    with pytest.raises(ValueError, match="not both"):
        batch.run_serial([sims[0], batch.Job("f", "skirt", {})])
