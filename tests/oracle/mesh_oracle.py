"""libigl reference data for darts' mesh tests (cotangent Laplacian, mass matrices, boundary loops,
vertex normals).

Each mesh is triangulated by darts itself (`darts convert IN OUT.off`), so libigl sees exactly the
triangles darts uses; the OFF is parsed here with full double precision. For every mesh the script
writes `<out>/<name>.npz` with:
  F                      int64 (m,3)   the triangles darts wrote
  L_indptr, L_indices, L_data          igl.cotmatrix in CSC form, sorted indices
  M_voronoi, M_barycentric             diagonals of igl.massmatrix
  N_angle, N_area        float64 (n,3) igl.per_vertex_normals with ANGLE and AREA weighting
  loops_flat, loops_offsets            igl.boundary_loop_all, concatenated

Usage: python mesh_oracle.py --darts target/release/darts --out tests/fixtures/mesh
"""
import argparse
import os
import subprocess
import sys
import tempfile

import igl
import numpy as np
import scipy.sparse as sp

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

# name -> path relative to the repository root
MESHES = {
    "body_tpose": "data/makehuman/body_tpose.obj",
    "helper_tights": "data/makehuman/helper_tights_apose.obj",
    "helper_skirt": "data/makehuman/helper_skirt_apose.obj",
    "cactus": "data/cgal_arap/cactus.off",
    "lowpoly_3pc": "data/anny_lowpoly/notoes_collapse3pc.obj",
    "lowpoly_5pc": "data/anny_lowpoly/notoes_collapse5pc.obj",
    "lowpoly_10pc": "data/anny_lowpoly/notoes_collapse10pc.obj",
}


def read_off(path):
    with open(path) as f:
        tokens = [ln for ln in (l.split("#")[0].strip() for l in f) if ln]
    assert tokens[0] == "OFF", tokens[0]
    nv, nf, _ = map(int, tokens[1].split())
    V = np.array([[float(x) for x in tokens[2 + i].split()[:3]] for i in range(nv)], dtype=np.float64)
    F = np.array([[int(x) for x in tokens[2 + nv + i].split()[1:4]] for i in range(nf)], dtype=np.int64)
    return V, F


def oracle(V, F):
    L = sp.csc_matrix(igl.cotmatrix(V, F))
    L.sort_indices()
    Mv = igl.massmatrix(V, F, igl.MASSMATRIX_TYPE_VORONOI).diagonal()
    Mb = igl.massmatrix(V, F, igl.MASSMATRIX_TYPE_BARYCENTRIC).diagonal()
    Na = igl.per_vertex_normals(V, F, igl.PER_VERTEX_NORMALS_WEIGHTING_TYPE_ANGLE)
    Nr = igl.per_vertex_normals(V, F, igl.PER_VERTEX_NORMALS_WEIGHTING_TYPE_AREA)
    loops = igl.boundary_loop_all(F)
    flat = np.array([v for l in loops for v in l], dtype=np.int64)
    offsets = np.cumsum([0] + [len(l) for l in loops]).astype(np.int64)
    return dict(
        F=F,
        L_indptr=L.indptr.astype(np.int64),
        L_indices=L.indices.astype(np.int64),
        L_data=L.data.astype(np.float64),
        M_voronoi=np.asarray(Mv, dtype=np.float64),
        M_barycentric=np.asarray(Mb, dtype=np.float64),
        N_angle=np.ascontiguousarray(Na, dtype=np.float64),
        N_area=np.ascontiguousarray(Nr, dtype=np.float64),
        loops_flat=flat,
        loops_offsets=offsets,
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--darts", default=os.path.join(ROOT, "target/release/darts"))
    ap.add_argument("--out", default=os.path.join(ROOT, "tests/fixtures/mesh"))
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        for name, rel in MESHES.items():
            off = os.path.join(tmp, name + ".off")
            subprocess.run([args.darts, "convert", os.path.join(ROOT, rel), off], check=True,
                           stdout=subprocess.DEVNULL)
            V, F = read_off(off)
            data = oracle(V, F)
            target = os.path.join(args.out, name + ".npz")
            partial = target + ".partial.npz"
            np.savez_compressed(partial, **data)
            os.replace(partial, target)
            print(f"{name}: {len(V)} vertices, {len(F)} triangles, nnz(L) {len(data['L_data'])}, "
                  f"{len(data['loops_offsets']) - 1} boundary loops -> {target}")


if __name__ == "__main__":
    sys.exit(main())
