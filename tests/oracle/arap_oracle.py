"""libigl and double-precision reference data for darts' ARAP parity tests.

Each mesh is triangulated by darts itself (`darts convert IN OUT.off`), so libigl and the reference
see exactly the triangles darts uses; the OFF is parsed with full double precision. Handles are picked
deterministically per problem. For every problem the script writes `<out>/<name>.npz` with:
  F       int64 (m,3)   the triangles darts wrote
  b       int64 (k,)    handle vertex ids, ascending
  bc      float64 (k,3) handle targets, same order as b
  U_igl   float64 (n,3) igl.arap_solve after `iters` iterations from the rest positions
  U_ref_prev, U_igl_prev float64 (n,3) the same after `iters - 1` iterations: one more iteration
                        from them gives U_ref and U_igl exactly, so darts' single-iteration map can be
                        compared where whole trajectories diverge (body_spokes amplifies any rounding
                        difference about 14-fold per iteration from its 4th iteration on)
  U_ref   float64 (n,3) double-precision numpy/scipy local/global reference, libigl's order
  iters   int64 (1,)    iteration count
  energy  int64 (1,)    0 = spokes-and-rims, 1 = spokes

The reference, each iteration: (1) U[b] = bc; (2) local step: per-vertex covariance S_i, rotation
R_i = V U^T from the SVD S_i = U S V^T, with the column of U of the smallest singular value negated when
det(R_i) < 0; (3) global step: Q_UU x_U = bhat_U - Q_UB bc per coordinate, Q = -igl.cotmatrix(V, F).
libigl fits its rotations in float32, so U_igl agrees with U_ref to about 1e-5 of the bounding-box
diagonal only (see /work/shared/notes/ORACLES.md).

Usage: python arap_oracle.py --darts target/release/darts --out tests/fixtures/arap
"""
import argparse
import os
import subprocess
import sys
import tempfile

import igl
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from mesh_oracle import ROOT, read_off

SPOKES_AND_RIMS = 0
SPOKES = 1

CACTUS = "data/cgal_arap/cactus.off"
BODY = "data/makehuman/body_tpose.obj"
LOWPOLY = "data/anny_lowpoly/notoes_collapse5pc.obj"


def read_numbers(path):
    """The whitespace-separated numbers of a file, '#' starting a comment."""
    with open(path) as f:
        return [float(x) for ln in f for x in ln.split("#")[0].split()]


def cactus_handles(V):
    status = np.array(read_numbers(os.path.join(ROOT, "data/cgal_arap/cactus.sel")), dtype=np.int64)
    M = np.array(read_numbers(os.path.join(ROOT, "data/cgal_arap/cactus.def"))).reshape(4, 4)
    assert len(status) == len(V), (len(status), len(V))
    fixed = np.flatnonzero(status == 0)
    moved = np.flatnonzero(status == 2)
    hom = np.hstack([V[moved], np.ones((len(moved), 1))]) @ M.T
    return fixed, moved, hom[:, :3] / hom[:, 3:4]


def body_handles(V):
    fixed = np.flatnonzero(V[:, 1] < -7.5)
    moved = np.flatnonzero(V[:, 1] > 7.8)
    assert len(fixed) > 0 and len(moved) > 0, (len(fixed), len(moved))
    return fixed, moved, V[moved] + np.array([0.5, -0.5, 0.8])


def lowpoly_handles(V):
    order = np.argsort(V[:, 1], kind="stable")
    k = int(np.ceil(0.05 * len(V)))
    fixed, moved = np.sort(order[:k]), np.sort(order[-k:])
    c = V.mean(axis=0)
    a = np.radians(30.0)
    R = np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])
    return fixed, moved, (V[moved] - c) @ R.T + c


# name -> (mesh path relative to the repository root, energy, iterations, handle picker)
PROBLEMS = {
    "cactus_sr": (CACTUS, SPOKES_AND_RIMS, 10, cactus_handles),
    "cactus_spokes": (CACTUS, SPOKES, 10, cactus_handles),
    "body_sr": (BODY, SPOKES_AND_RIMS, 10, body_handles),
    "body_spokes": (BODY, SPOKES, 10, body_handles),
    "lowpoly_sr": (LOWPOLY, SPOKES_AND_RIMS, 20, lowpoly_handles),
}


def handles(V, picker):
    """Handle ids ascending and their targets: fixed ones at rest, moved ones at the picker's targets."""
    fixed, moved, moved_to = picker(V)
    assert len(np.intersect1d(fixed, moved)) == 0
    b = np.concatenate([fixed, moved]).astype(np.int64)
    bc = np.vstack([V[fixed], moved_to])
    order = np.argsort(b)
    return b[order], np.ascontiguousarray(bc[order], dtype=np.float64)


def fit_rotations(S):
    """R_i = V U^T from S_i = U diag(s) V^T; reflections fixed by negating U's last column (numpy sorts
    the singular values descending)."""
    U, _, Vh = np.linalg.svd(S)
    R = np.einsum("nki,njk->nij", Vh, U)  # Vh^T U^T
    neg = np.linalg.det(R) < 0
    if neg.any():
        U = U.copy()
        U[neg, :, 2] *= -1
        R[neg] = np.einsum("nki,njk->nij", Vh[neg], U[neg])
    return R


def arap_reference(V, F, b, bc, energy, iters, U0=None):
    n = len(V)
    L = sp.csc_matrix(igl.cotmatrix(V, F))
    Q = (-L).tocsc()
    free = np.setdiff1d(np.arange(n), b)
    Q_uu = Q[free][:, free].tocsc()
    Q_ub = Q[free][:, b].tocsc()
    lu = spla.splu(Q_uu)
    fixed_rhs = Q_ub @ bc
    if energy == SPOKES_AND_RIMS:
        C = igl.cotmatrix_entries(V, F)  # (m,3): half cot of the angle at corner k
        nxt, nxt2 = [1, 2, 0], [2, 0, 1]
        E = V[F[:, nxt]] - V[F[:, nxt2]]  # (m,3,3): rest edge opposite corner k
        # d[f,m] = c_{m+2} e_{m+2} - c_{m+1} e_{m+1}
        CE = C[:, :, None] * E
        D = CE[:, nxt2] - CE[:, nxt]
        m = len(F)
        # Vertex-face incidence: sums per-face quantities over the faces around each vertex.
        A = sp.csr_matrix((np.ones(3 * m), (F.ravel(), np.repeat(np.arange(m), 3))), shape=(n, m))
    else:
        Lc = sp.coo_matrix(L)
        off = Lc.row != Lc.col
        I, J, W = Lc.row[off], Lc.col[off], Lc.data[off]
        Erest = V[I] - V[J]
        A = sp.csr_matrix((np.ones(len(I)), (I, np.arange(len(I)))), shape=(n, len(I)))
    U = (V if U0 is None else U0).copy()
    for _ in range(iters):
        U[b] = bc
        if energy == SPOKES_AND_RIMS:
            Ed = U[F[:, nxt]] - U[F[:, nxt2]]
            Cf = np.einsum("fk,fki,fkj->fij", C, E, Ed)
            S = (A @ Cf.reshape(-1, 9)).reshape(n, 3, 3)
            R = fit_rotations(S)
            Rf = (R[F[:, 0]] + R[F[:, 1]] + R[F[:, 2]]) / 3.0
            bhat = np.zeros((n, 3))
            for k in range(3):
                np.add.at(bhat, F[:, k], np.einsum("fij,fj->fi", Rf, D[:, k]))
        else:
            Ed = U[I] - U[J]
            S = (A @ (W[:, None, None] * Erest[:, :, None] * Ed[:, None, :]).reshape(-1, 9)).reshape(n, 3, 3)
            R = fit_rotations(S)
            bhat = A @ np.einsum("e,eij,ej->ei", 0.5 * W, R[I] + R[J], Erest)
        U[free] = lu.solve(np.ascontiguousarray(bhat[free] - fixed_rhs))
    U[b] = bc
    return U


def arap_igl(V, F, b, bc, energy, iters, U0=None):
    d = igl.ARAPData()
    d.energy = igl.ARAP_ENERGY_TYPE_SPOKES_AND_RIMS if energy == SPOKES_AND_RIMS else igl.ARAP_ENERGY_TYPE_SPOKES
    d.max_iter = iters
    igl.arap_precomputation(V, F, 3, b.astype(np.int32), d)
    return igl.arap_solve(bc, d, (V if U0 is None else U0).copy())


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--darts", default=os.path.join(ROOT, "target/release/darts"))
    ap.add_argument("--out", default=os.path.join(ROOT, "tests/fixtures/arap"))
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    meshes = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, (rel, energy, iters, picker) in PROBLEMS.items():
            if rel not in meshes:
                off = os.path.join(tmp, f"mesh{len(meshes)}.off")
                subprocess.run([args.darts, "convert", os.path.join(ROOT, rel), off], check=True,
                               stdout=subprocess.DEVNULL)
                meshes[rel] = read_off(off)
            V, F = meshes[rel]
            b, bc = handles(V, picker)
            U_ref = arap_reference(V, F, b, bc, energy, iters)
            U_igl = arap_igl(V, F, b, bc, energy, iters)
            U_igl_prev = arap_igl(V, F, b, bc, energy, iters - 1)
            U_ref_prev = arap_reference(V, F, b, bc, energy, iters - 1)
            assert np.array_equal(arap_reference(V, F, b, bc, energy, 1, U_ref_prev), U_ref), name
            assert np.array_equal(arap_igl(V, F, b, bc, energy, 1, U_igl_prev), U_igl), name
            diag = np.linalg.norm(V.max(axis=0) - V.min(axis=0))
            data = dict(
                F=F,
                b=b,
                bc=bc,
                U_igl=np.ascontiguousarray(U_igl, dtype=np.float64),
                U_ref_prev=np.ascontiguousarray(U_ref_prev, dtype=np.float64),
                U_igl_prev=np.ascontiguousarray(U_igl_prev, dtype=np.float64),
                U_ref=np.ascontiguousarray(U_ref, dtype=np.float64),
                iters=np.array([iters], dtype=np.int64),
                energy=np.array([energy], dtype=np.int64),
            )
            target = os.path.join(args.out, name + ".npz")
            partial = target + ".partial.npz"
            np.savez_compressed(partial, **data)
            os.replace(partial, target)
            moved = np.abs(U_ref - V).max() / diag
            step = np.abs(arap_reference(V, F, b, bc, energy, 1, U_igl_prev) - U_igl).max() / diag
            print(f"{name}: {len(V)} vertices, {len(F)} triangles, {len(b)} handles, {iters} iterations, "
                  f"max|U_ref - U_igl|/diag {np.abs(U_ref - U_igl).max() / diag:.3e}, "
                  f"one iteration from U_igl_prev {step:.3e}, max|U_ref - V|/diag {moved:.3e} -> {target}")


if __name__ == "__main__":
    sys.exit(main())
