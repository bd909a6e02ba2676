"""Meshes and matrices: files round-trip exactly; cotmatrix and massmatrix equal libigl's."""

import numpy as np
import pytest
import scipy.sparse

import darts
from conftest import bumpy_sheet

igl = pytest.importorskip("igl")


@pytest.mark.parametrize("ext", ["obj", "off", "ply"])
def test_a_written_mesh_reads_back_exactly(tmp_path, cactus, ext):
    V, F = cactus
    V = V + np.random.default_rng(0).normal(scale=1e-7, size=V.shape)  # full-precision digits
    path = tmp_path / f"m.{ext}"
    darts.write_triangle_mesh(path, V, F)
    V2, F2 = darts.read_triangle_mesh(path)
    assert np.array_equal(V2, V) and np.array_equal(F2, F)
    assert V2.dtype == np.float64 and F2.dtype == np.int64
    assert V2.flags["C_CONTIGUOUS"] and F2.flags["C_CONTIGUOUS"]


def test_reading_agrees_with_libigl(cactus):
    Vi, Fi = igl.read_triangle_mesh(str(darts.data_dir() / "cgal_arap" / "cactus.off"))
    V, F = cactus
    assert np.array_equal(V, Vi) and np.array_equal(F, Fi)


def meshes(body, cactus):
    return {"cactus": cactus, "body": body, "bumpy sheet": bumpy_sheet()}


@pytest.mark.parametrize("name", ["cactus", "body", "bumpy sheet"])
def test_cotmatrix_equals_libigl(name, body, cactus):
    V, F = meshes(body, cactus)[name]
    L = darts.cotmatrix(V, F)
    assert isinstance(L, scipy.sparse.csc_matrix) and L.shape == (len(V), len(V))
    Li = igl.cotmatrix(V, F)
    scale = abs(Li).max()
    assert abs(L - Li).max() <= 1e-12 * scale
    assert np.abs(L @ np.ones(len(V))).max() <= 1e-12 * scale  # rows sum to zero


@pytest.mark.parametrize("kind", ["VORONOI", "BARYCENTRIC", "DEFAULT"])
@pytest.mark.parametrize("name", ["cactus", "body", "bumpy sheet"])
def test_massmatrix_equals_libigl(name, kind, body, cactus):
    V, F = meshes(body, cactus)[name]
    M = darts.massmatrix(V, F, getattr(darts, f"MASSMATRIX_TYPE_{kind}"))
    Mi = igl.massmatrix(V, F, getattr(igl, f"MASSMATRIX_TYPE_{kind}"))
    assert abs(M - Mi).max() <= 1e-12 * abs(Mi).max()


@pytest.mark.parametrize("dtype", [np.int16, np.int32, np.int64, np.uint16, np.uint32, np.uint64])
def test_faces_of_any_integer_dtype_give_the_same_matrix(cactus, dtype):
    V, F = cactus
    assert abs(darts.cotmatrix(V, F.astype(dtype)) - darts.cotmatrix(V, F)).max() == 0.0


def test_float32_positions_are_widened(cactus):
    V, F = cactus
    V32 = V.astype(np.float32)
    assert abs(darts.cotmatrix(V32, F) - darts.cotmatrix(V32.astype(np.float64), F)).max() == 0.0


def test_results_own_their_memory(cactus):
    V, F = darts.read_triangle_mesh(darts.data_dir() / "cgal_arap" / "cactus.off")
    V[0, 0] = 123.0  # writable, independent of any other result
    assert darts.read_triangle_mesh(darts.data_dir() / "cgal_arap" / "cactus.off")[0][0, 0] != 123.0
