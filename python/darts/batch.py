"""Batch garment fitting and cloth simulation: a list of jobs run serially or as Ray tasks, with
the same results.

A fit job (:class:`Job`) is a category, target lines and a prior (and fit options); a simulation
job (:class:`SimJob`) is a category and a stretch of the bundled clip (and simulator options),
whose ``garments.npy`` (T, n, 3) and ``report.json`` are its output. One batch holds jobs of one
kind. Each job's fitted template,
``report.json`` and nothing else is written under ``out/<job name>/``; the batch writes
``summary.csv`` and ``summary.md`` (one row per job) beside them. Each job's files appear complete
or not at all.

On Ray, jobs of one category go to the same task (in chunks), so a worker loads that template
and the body prior once and reuses them for every job of the chunk; the ARAP system of a fit
depends on its handle set, so each fit factors its own.

Run it from the command line::

    python -m darts.batch --synthetic 4 --out fits/            # 9 categories x 4 warps, serial
    python -m darts.batch --synthetic 4 --out fits/ --ray --workers 2
    python -m darts.batch --jobs jobs.json --out fits/ --ray --address auto   # an existing cluster
    python -m darts.batch --simulate skirt,long-pants --frames 1..121 --out sims/ --ray

``jobs.json`` is a list of ``{"name", "category", "lines" (a target-lines file), "prior"
("body", a mesh path or null), "options" ({option: value})}``.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

import darts

#: Jobs of one category per Ray task, at most.
CHUNK = 4


@dataclass
class Job:
    """One fit: ``category``'s template to ``targets`` over ``prior``."""

    #: Unique name; the output folder ``out/<name>/``.
    name: str
    #: Garment category (see :data:`darts.CATEGORIES`).
    category: str
    #: Target lines ``{line name: (k, 3) array}``, or a target-lines JSON path.
    targets: Any
    #: "body" (the bundled body), a mesh path, or None.
    prior: Any = "body"
    #: Options of :func:`darts.fit`.
    options: Dict[str, Any] = field(default_factory=dict)


@dataclass
class SimJob:
    """One simulation: ``category``'s template as cloth over source frames ``frames`` of the
    bundled clip (:func:`darts.simulate`)."""

    #: Unique name; the output folder ``out/<name>/``.
    name: str
    #: Garment category (see :data:`darts.CATEGORIES`).
    category: str
    #: Source frames ``(start, stop)`` of the clip.
    frames: Tuple[int, Optional[int]] = (1, 121)
    #: Output frame rate.
    fps: Optional[float] = 24.0
    #: One of :data:`darts.MATERIALS`.
    material: str = "cotton"
    #: Implicit Euler steps per frame.
    substeps: int = 4
    #: Iterations per step at most.
    iterations: int = 30


@dataclass
class Result:
    """What a job gave: the fitted (or simulated, ``(T, n, 3)``) positions, the report, and the
    summary row."""

    name: str
    category: str
    V: np.ndarray
    report: Dict[str, Any]
    seconds: float

    def row(self) -> Dict[str, Any]:
        r = self.report
        if "summary" in r:
            s = r["summary"]
            return {
                "job": self.name,
                "category": self.category,
                "vertices": int(self.V.shape[1]),
                "frames": s["frames"],
                "median_ms": s["median_ms"],
                "worst_stretch": s["worst_stretch"],
                "max_inside": s["max_inside"],
                "max_depth_mm": s["max_depth_mm"],
                "seconds": self.seconds,
            }
        return {
            "job": self.name,
            "category": self.category,
            "vertices": int(self.V.shape[0]),
            "iterations": r["iterations"],
            "converged": r["converged"],
            "line_error_max_mm": 100.0 * r["line_error_max"],
            "vertices_inside_body": r["vertices_inside_prior"],
            "max_depth_mm": 100.0 * r["max_depth"],
            "seconds": self.seconds,
        }


def synthetic_jobs(warps: int = 4, categories: Sequence[str] = darts.CATEGORIES, seed: int = 0) -> List[Job]:
    """``warps`` synthetic ground truths per category (:func:`darts.synthetic_case`) as jobs."""
    jobs = []
    for c in categories:
        template = darts.Template.load(c)
        for w in range(warps):
            _, targets = darts.synthetic_case(template, seed=seed + 1000 * w + hash_category(c))
            jobs.append(Job(f"{c}-{w}", c, targets))
    return jobs


def hash_category(category: str) -> int:
    """A stable small number per category (Python's ``hash`` changes between processes)."""
    return sum((i + 1) * ord(ch) for i, ch in enumerate(category)) % 997


def load_jobs(path: os.PathLike) -> List[Job]:
    """Jobs from a JSON list (see the module's docs); line files relative to the list's folder."""
    base = Path(path).resolve().parent
    with open(path) as f:
        items = json.load(f)
    if not isinstance(items, list):
        raise ValueError(f"{path}: expected a JSON list of jobs")
    jobs = []
    for k, item in enumerate(items):
        missing = [key for key in ("name", "category", "lines") if key not in item]
        if missing:
            raise ValueError(f"{path}: job {k} has no {', '.join(missing)}")
        prior = item.get("prior", "body")
        if prior not in (None, "body"):
            prior = str(base / prior)
        jobs.append(Job(item["name"], item["category"], str(base / item["lines"]), prior, item.get("options", {})))
    names = [j.name for j in jobs]
    if len(set(names)) != len(names):
        raise ValueError(f"{path}: job names must be unique")
    return jobs


# Per-process caches: a worker that fits several jobs of a category loads its template and the
# prior once.
_TEMPLATES: Dict[str, darts.Template] = {}
_PRIORS: Dict[str, Any] = {}


def _template(category: str) -> darts.Template:
    if category not in _TEMPLATES:
        _TEMPLATES[category] = darts.Template.load(category)
    return _TEMPLATES[category]


def _prior(prior: Any) -> Any:
    if prior is None:
        return None
    key = str(prior)
    if key not in _PRIORS:
        _PRIORS[key] = darts.body() if prior == "body" else darts.Surface.read(key)
    return _PRIORS[key]


def _write_atomic_json(path: Path, value: Any) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.tmp-")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(value, f, indent=1)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def run_job(job: Union[Job, SimJob], out: Optional[os.PathLike] = None) -> Result:
    """Runs one job (in this process) and, with ``out``, writes ``out/<name>/``: a fit's template
    and ``report.json``, a simulation's ``garments.npy`` and ``report.json`` (into a temporary
    folder renamed at the end, so a job's folder is complete or absent)."""
    start = time.perf_counter()
    if isinstance(job, SimJob):
        s = darts.simulate(
            job.category,
            frames=job.frames,
            fps=job.fps,
            material=job.material,
            substeps=job.substeps,
            iterations=job.iterations,
        )
        V, report = s.garments, s.report

        def save(tmp: Path) -> None:
            np.save(tmp / "garments.npy", V)

    else:
        result = darts.fit(_template(job.category), job.targets, prior=_prior(job.prior), **job.options)
        V, report = result.V, result.report

        def save(tmp: Path) -> None:
            result.template.save(tmp)

    seconds = time.perf_counter() - start
    if out is not None:
        final = Path(out) / job.name
        tmp = Path(tempfile.mkdtemp(dir=out, prefix=f".{job.name}.tmp-"))
        try:
            save(tmp)
            _write_atomic_json(tmp / "report.json", report)
            if final.exists():
                old = Path(tempfile.mkdtemp(dir=out, prefix=f".{job.name}.old-"))
                os.replace(final, old / "x")
                os.replace(tmp, final)
                _remove_tree(old)
            else:
                os.replace(tmp, final)
        except BaseException:
            _remove_tree(tmp)
            raise
    return Result(job.name, job.category, V, report, seconds)


def _remove_tree(p: Path) -> None:
    import shutil

    shutil.rmtree(p, ignore_errors=True)


def _run_chunk(jobs: List[Job], out: Optional[str]) -> List[Result]:
    return [run_job(j, out) for j in jobs]


def _chunks(jobs: Sequence[Job]) -> List[List[Job]]:
    """Jobs grouped by category, in chunks of at most :data:`CHUNK`, in job order."""
    by_category: Dict[str, List[Job]] = {}
    for j in jobs:
        by_category.setdefault(j.category, []).append(j)
    return [group[i : i + CHUNK] for group in by_category.values() for i in range(0, len(group), CHUNK)]


def _prepare(out: Optional[os.PathLike], jobs: Sequence[Union[Job, SimJob]]) -> Optional[str]:
    names = [j.name for j in jobs]
    if len(set(names)) != len(names):
        raise ValueError("job names must be unique")
    if len({type(j) for j in jobs}) > 1:
        raise ValueError("a batch holds fit jobs or simulation jobs, not both")
    if out is None:
        return None
    Path(out).mkdir(parents=True, exist_ok=True)
    return os.fspath(Path(out).resolve())


def run_serial(jobs: Sequence[Job], out: Optional[os.PathLike] = None) -> List[Result]:
    """Fits every job in this process, in order; writes the summary with ``out``."""
    o = _prepare(out, jobs)
    results = [r for chunk in _chunks(jobs) for r in _run_chunk(chunk, o)]
    results = _in_job_order(jobs, results)
    if o is not None:
        write_summary(results, o)
    return results


def run_ray(
    jobs: Sequence[Job],
    out: Optional[os.PathLike] = None,
    address: Optional[str] = None,
    workers: Optional[int] = None,
) -> List[Result]:
    """Fits every job as Ray tasks (one task per chunk of a category) and gathers the results in
    job order; writes the summary with ``out``.

    Parameters
    ----------
    address : str, optional
        An existing cluster (``"auto"``, or ``"ray://host:10001"``); a local instance with
        ``workers`` CPUs is started when None and Ray is not running yet.
    workers : int, optional
        CPUs of the local instance (all of this machine's by default).

    Every node needs darts installed (``pip install darts[ray]``); nothing is downloaded.
    """
    try:
        import ray
    except ImportError:
        raise ImportError("darts.batch.run_ray needs Ray: pip install 'darts[ray]'") from None
    o = _prepare(out, jobs)
    if not ray.is_initialized():
        if address is not None:
            ray.init(address=address)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    task = ray.remote(num_cpus=1)(_run_chunk)
    refs = [task.remote(chunk, o) for chunk in _chunks(jobs)]
    results = _in_job_order(jobs, [r for chunk in ray.get(refs) for r in chunk])
    if o is not None:
        write_summary(results, o)
    return results


def _in_job_order(jobs: Sequence[Job], results: List[Result]) -> List[Result]:
    by_name = {r.name: r for r in results}
    return [by_name[j.name] for j in jobs]


SUMMARY_COLUMNS = [
    "job",
    "category",
    "vertices",
    "iterations",
    "converged",
    "line_error_max_mm",
    "vertices_inside_body",
    "max_depth_mm",
    "seconds",
]


def _columns(results: Sequence[Result]) -> List[str]:
    """The summary's columns: a fit's, or a simulation's."""
    return list(results[0].row()) if results else SUMMARY_COLUMNS


def summary_markdown(results: Sequence[Result]) -> str:
    """The summary as a markdown table (mm assume the bundled decimetre templates)."""
    columns = _columns(results)
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for r in results:
        row = r.row()
        cells = [f"{v:.3f}" if isinstance(v, float) else str(v) for v in (row[c] for c in columns)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_summary(results: Sequence[Result], out: os.PathLike) -> None:
    """``summary.csv`` and ``summary.md`` in ``out``."""
    out = Path(out)
    fd, tmp = tempfile.mkstemp(dir=out, prefix=".summary.csv.tmp-")
    with os.fdopen(fd, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=_columns(results))
        w.writeheader()
        for r in results:
            w.writerow(r.row())
    os.replace(tmp, out / "summary.csv")
    fd, tmp = tempfile.mkstemp(dir=out, prefix=".summary.md.tmp-")
    with os.fdopen(fd, "w") as f:
        f.write(summary_markdown(results))
    os.replace(tmp, out / "summary.md")


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="python -m darts.batch", description=__doc__.split("\n\n")[0])
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--jobs", type=Path, help="a JSON list of jobs")
    src.add_argument("--synthetic", type=int, metavar="N", help="N synthetic warps per category")
    src.add_argument("--simulate", metavar="CATS", help="simulate these categories (comma-separated) over --frames")
    p.add_argument("--frames", default="1..121", help="source frames A..B of the bundled clip (--simulate)")
    p.add_argument("--material", default="cotton", help="cloth material (--simulate)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--ray", action="store_true", help="run the jobs as Ray tasks")
    p.add_argument("--address", help="Ray cluster address (default: a local instance)")
    p.add_argument("--workers", type=int, help="CPUs of the local Ray instance")
    a = p.parse_args(argv)
    if a.synthetic is not None and not 1 <= a.synthetic <= 100:
        p.error("--synthetic must be in 1..=100")
    if a.workers is not None and a.workers < 1:
        p.error("--workers must be >= 1")
    try:
        if a.simulate is not None:
            start_s, _, stop_s = a.frames.partition("..")
            frames = (int(start_s), int(stop_s))
            jobs = [SimJob(c, c, frames, 24.0, a.material) for c in a.simulate.split(",") if c]
        elif a.jobs:
            jobs = load_jobs(a.jobs)
        else:
            jobs = synthetic_jobs(a.synthetic)
        start = time.perf_counter()
        results = run_ray(jobs, a.out, a.address, a.workers) if a.ray else run_serial(jobs, a.out)
        wall = time.perf_counter() - start
    except (darts.DartsError, ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    sys.stdout.write(summary_markdown(results))
    what = "simulations" if a.simulate is not None else "fits"
    print(f"{len(results)} {what} in {wall:.2f} s wall ({'Ray' if a.ray else 'serial'}); summary in {a.out}/summary.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
