"""Shared fixtures: the repository's data, meshes, and the libigl oracle."""

from pathlib import Path

import numpy as np
import pytest

import darts

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def cactus():
    """CGAL's ARAP benchmark mesh with its handles moved as CGAL's .def file says."""
    V, F = darts.read_triangle_mesh(darts.data_dir() / "cgal_arap" / "cactus.off")
    return V, F


@pytest.fixture(scope="session")
def body():
    return darts.read_triangle_mesh(REPO / "data" / "makehuman" / "body_apose.obj")


def bbox_diagonal(V: np.ndarray) -> float:
    return float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))


def bumpy_sheet(n: int = 24, seed: int = 3):
    """A jittered, bumped n x n grid triangulated both ways: near-degenerate triangles included."""
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    V = np.stack([x.ravel(), y.ravel(), 0.1 * np.sin(5 * x.ravel()) * np.cos(3 * y.ravel())], axis=1)
    V[:, :2] += rng.uniform(-0.3, 0.3, size=(n * n, 2)) / n
    F = []
    for j in range(n - 1):
        for i in range(n - 1):
            a, b, c, d = j * n + i, j * n + i + 1, (j + 1) * n + i, (j + 1) * n + i + 1
            F += [[a, b, d], [a, d, c]] if (i + j) % 2 else [[a, b, c], [b, d, c]]
    return np.ascontiguousarray(V), np.array(F, dtype=np.int64)


class Ticker:
    """A Python thread counting loop turns while a block runs (``with Ticker() as t: ...``,
    then ``t.during``): it cannot turn at all while the block holds the GIL."""

    def __enter__(self):
        import threading

        self._ticks = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._count)
        self._thread.start()
        self._before = self._ticks
        return self

    def _count(self):
        while not self._stop.is_set():
            self._ticks += 1

    def __exit__(self, *exc):
        self.during = self._ticks - self._before
        self._stop.set()
        self._thread.join()
        return False
