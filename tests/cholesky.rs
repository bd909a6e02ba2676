//! The sparse Cholesky wrapper: both solve paths agree with each other and with the matrix, on a
//! small system and on one large enough for faer's supernodal factorization; symmetric products
//! from the lower triangle.

mod common;

use darts::linalg::cholesky::{amd_order, Cholesky, CholeskyAnalysis};
use darts::linalg::CholeskyError;
use darts::linalg::{from_csc_parts, mul_vec, symmetric_lower_mul_points, SparseMatrix};
use darts::math::Vec3;
use darts::mesh::subdivide::upsample;
use darts::mesh::{cotan_laplacian, TriMesh};
use darts::rng::SplitMix64;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, SymmetricOrdering};
use faer::{Conj, Mat, Par, Side};

/// `-L + c I` of the mesh (symmetric positive definite for c > 0): full and lower triangle.
fn system(mesh: &TriMesh, c: f64) -> (SparseMatrix, SparseMatrix) {
    let l = cotan_laplacian(mesh);
    let n = l.nrows();
    let (sym, val) = l.parts();
    let (cp, ri) = (sym.col_ptr(), sym.row_idx());
    let (mut fp, mut fr, mut fv) = (vec![0], Vec::new(), Vec::new());
    let (mut lp, mut lr, mut lv) = (vec![0], Vec::new(), Vec::new());
    for j in 0..n {
        for k in cp[j]..cp[j + 1] {
            let v = -val[k] + if ri[k] == j { c } else { 0.0 };
            fr.push(ri[k]);
            fv.push(v);
            if ri[k] >= j {
                lr.push(ri[k]);
                lv.push(v);
            }
        }
        fp.push(fr.len());
        lp.push(lr.len());
    }
    (
        from_csc_parts(n, n, fp, fr, fv),
        from_csc_parts(n, n, lp, lr, lv),
    )
}

fn check(mesh: &TriMesh, supernodal: bool) {
    let (full, lower) = system(mesh, 0.1);
    let n = full.nrows();
    let mut chol = Cholesky::new(&lower, 3).unwrap();
    assert_eq!(
        chol.is_supernodal(),
        supernodal,
        "the test must cover this path"
    );
    let mut rng = SplitMix64::new(3);
    let b: Vec<Vec3> = (0..n)
        .map(|_| Vec3::new(rng.gaussian(), rng.gaussian(), rng.gaussian()))
        .collect();
    let mut x = b.clone();
    chol.solve_points(&mut x);
    // On one thread (no split of the supernodal tree) the same numbers, to rounding.
    let mut x1 = b.clone();
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| chol.solve_points(&mut x1));
    let mut m = Mat::from_fn(n, 3, |i, j| b[i][j]);
    chol.solve_in_place(m.as_mut());
    let scale = x.iter().map(|p| p.amax()).fold(0.0, f64::max);
    let split_gap = x
        .iter()
        .zip(&x1)
        .map(|(a, b)| (a - b).amax())
        .fold(0.0, f64::max);
    assert!(split_gap <= 1e-12 * scale, "one thread vs two: {split_gap}");
    for (i, p) in x.iter().enumerate() {
        for j in 0..3 {
            assert!(
                (p[j] - m[(i, j)]).abs() <= 1e-12 * scale,
                "row {i} col {j}: {} vs {}",
                p[j],
                m[(i, j)]
            );
        }
    }
    for j in 0..3 {
        let xj: Vec<f64> = x.iter().map(|p| p[j]).collect();
        let ax = mul_vec(&full, &xj);
        let res = ax
            .iter()
            .zip(&b)
            .map(|(a, b)| (a - b[j]).abs())
            .fold(0.0, f64::max);
        assert!(res < 1e-10, "residual {res} in column {j}");
    }
}

/// A latitude-longitude sphere with few rings: faer factors it simplicially.
fn small_sphere() -> TriMesh {
    let mut p = vec![Vec3::new(0.0, 0.0, 1.0), Vec3::new(0.0, 0.0, -1.0)];
    let (rings, per) = (3u32, 6u32);
    for i in 1..=rings {
        let t = std::f64::consts::PI * i as f64 / (rings + 1) as f64;
        for k in 0..per {
            let f = std::f64::consts::TAU * k as f64 / per as f64;
            p.push(Vec3::new(t.sin() * f.cos(), t.sin() * f.sin(), t.cos()));
        }
    }
    let at = |i: u32, k: u32| 2 + (i - 1) * per + k % per;
    let mut tris = Vec::new();
    for k in 0..per {
        tris.push([0, at(1, k), at(1, k + 1)]);
        tris.push([1, at(rings, k + 1), at(rings, k)]);
        for i in 1..rings {
            tris.push([at(i, k), at(i + 1, k), at(i + 1, k + 1)]);
            tris.push([at(i, k), at(i + 1, k + 1), at(i, k + 1)]);
        }
    }
    TriMesh::from_triangles(p, &tris).unwrap()
}

#[test]
fn point_solves_match_faer_and_the_matrix_on_a_small_system() {
    check(&small_sphere(), false);
}

#[test]
fn point_solves_match_faer_and_the_matrix_on_a_supernodal_system() {
    let body = common::load("data/makehuman/body_apose.obj");
    check(&upsample(&body, 2).unwrap(), true);
}

/// darts' supernodal numeric factorization (two threads, and one) against faer's on the same
/// symbolic analysis: the solves agree to 1e-12 of the solution's size.
#[test]
fn the_supernodal_factorization_matches_faers() {
    let mesh = upsample(&common::load("data/makehuman/body_apose.obj"), 2).unwrap();
    let (_, lower) = system(&mesh, 0.1);
    let n = lower.nrows();
    let mut ours = Cholesky::new(&lower, 3).unwrap();
    // That this factorization is split over two threads is checked by the unit test
    // `linalg::cholesky::tests::a_large_body_factor_is_split_over_two_threads`.
    assert!(ours.is_supernodal());

    let symbolic = factorize_symbolic_cholesky(
        lower.symbolic(),
        Side::Lower,
        SymmetricOrdering::Amd,
        Default::default(),
    )
    .unwrap();
    let mut values = vec![0.0; symbolic.len_val()];
    assert_eq!(values.len(), ours.factor_len());
    let req = symbolic
        .factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default())
        .or(symbolic.solve_in_place_scratch::<f64>(3, Par::Seq));
    let mut buf = MemBuffer::new(req);
    let llt = symbolic
        .factorize_numeric_llt(
            &mut values,
            lower.as_ref(),
            Side::Lower,
            Default::default(),
            Par::Seq,
            MemStack::new(&mut buf),
            Default::default(),
        )
        .unwrap();
    let mut rng = SplitMix64::new(5);
    let b: Vec<Vec3> = (0..n)
        .map(|_| Vec3::new(rng.gaussian(), rng.gaussian(), rng.gaussian()))
        .collect();
    let mut reference = Mat::from_fn(n, 3, |i, j| b[i][j]);
    llt.solve_in_place_with_conj(
        Conj::No,
        reference.as_mut(),
        Par::Seq,
        MemStack::new(&mut buf),
    );
    // The largest of f(i, j) over the entries of an n x 3 block.
    let largest = |f: &dyn Fn(usize, usize) -> f64| {
        (0..n)
            .flat_map(|i| (0..3).map(move |j| (i, j)))
            .map(|(i, j)| f(i, j))
            .fold(0.0, f64::max)
    };
    let scale = largest(&|i, j| reference[(i, j)].abs());
    let gap = |x: &[Vec3]| largest(&|i, j| (x[i][j] - reference[(i, j)]).abs());
    let solves_like_faer = |chol: &mut Cholesky, threads: &str| {
        let mut x = b.clone();
        chol.solve_points(&mut x);
        let g = gap(&x);
        assert!(g <= 1e-12 * scale, "{threads}: {g} of {scale}");
    };
    solves_like_faer(&mut ours, "two threads");
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| ours.refactor(&lower))
        .unwrap();
    solves_like_faer(&mut ours, "one thread");
}

/// An indefinite matrix is refused on both factorization paths, and a supernodal factor refuses
/// values of another pattern.
#[test]
fn indefinite_matrices_and_foreign_patterns_are_refused() {
    let coarse = common::load("data/makehuman/body_apose.obj");
    let body = upsample(&coarse, 2).unwrap();
    for (mesh, supernodal) in [(small_sphere(), false), (body.clone(), true)] {
        // -L is only semidefinite; shifted down it has negative eigenvalues.
        let (_, lower) = system(&mesh, -1e-3);
        let (_, good) = system(&mesh, 0.1);
        assert_eq!(Cholesky::new(&good, 3).unwrap().is_supernodal(), supernodal);
        assert!(matches!(
            Cholesky::new(&lower, 3),
            Err(CholeskyError::NotPositiveDefinite)
        ));
        let mut chol = Cholesky::new(&good, 3).unwrap();
        assert!(matches!(
            chol.refactor(&lower),
            Err(CholeskyError::NotPositiveDefinite)
        ));
    }
    let (_, lower) = system(&body, 0.1);
    let mut chol = Cholesky::new(&lower, 3).unwrap();
    let (_, other) = system(&upsample(&coarse, 1).unwrap(), 0.1);
    assert!(matches!(chol.refactor(&other), Err(CholeskyError::Pattern)));
}

#[test]
fn an_order_carried_to_a_renumbered_copy_gives_the_same_factor() {
    // The AMD order of a system, carried over to a renumbered copy, gives the copy the original's
    // factor size (AMD's ties are broken as in the original) and solves the copy.
    let mesh = upsample(&common::load("data/makehuman/body_apose.obj"), 1).unwrap();
    let (_, lower) = system(&mesh, 0.1);
    let n = lower.nrows();
    let mut rng = SplitMix64::new(11);
    let mut sigma: Vec<usize> = (0..n).collect(); // copy's unknown k is the original's sigma[k]
    for i in (1..n).rev() {
        sigma.swap(i, rng.below(i as u64 + 1) as usize);
    }
    let mut of = vec![0; n];
    for (k, &s) in sigma.iter().enumerate() {
        of[s] = k;
    }
    let (sym, val) = lower.parts();
    let mut cols: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
    for j in 0..n {
        for k in sym.col_ptr()[j]..sym.col_ptr()[j + 1] {
            let (a, b) = (of[sym.row_idx()[k]], of[j]);
            cols[a.min(b)].push((a.max(b), val[k]));
        }
    }
    let (mut cp, mut ri, mut vs) = (vec![0], Vec::new(), Vec::new());
    for c in &mut cols {
        c.sort_by_key(|e| e.0);
        ri.extend(c.iter().map(|e| e.0));
        vs.extend(c.iter().map(|e| e.1));
        cp.push(ri.len());
    }
    let copy = from_csc_parts(n, n, cp, ri, vs);
    let original = Cholesky::new(&lower, 3).unwrap();
    let fwd: Vec<usize> = amd_order(lower.symbolic())
        .unwrap()
        .into_iter()
        .map(|u| of[u])
        .collect();
    let ranked = CholeskyAnalysis::with_order(copy.symbolic(), &fwd, 3)
        .unwrap()
        .factor(&copy)
        .unwrap();
    assert_eq!(ranked.factor_len(), original.factor_len());
    let mut x: Vec<Vec3> = (0..n).map(|i| Vec3::new(1.0, i as f64, -2.0)).collect();
    let b = x.clone();
    let mut ranked = ranked;
    ranked.solve_points(&mut x);
    for j in 0..3 {
        let xj: Vec<f64> = x.iter().map(|p| p[j]).collect();
        // `copy` holds the lower triangle: A x = L x + L^T x - diag x.
        let lo = mul_vec(&copy, &xj);
        let up = mul_vec(&copy.transpose().to_col_major().unwrap(), &xj);
        let scale = b.iter().map(|p| p.amax()).fold(0.0, f64::max);
        for i in 0..n {
            let d = copy.get(i, i).copied().unwrap_or(0.0);
            let ax = lo[i] + up[i] - d * xj[i];
            assert!(
                (ax - b[i][j]).abs() <= 1e-12 * scale,
                "row {i}: {ax} vs {}",
                b[i][j]
            );
        }
    }
    // An order that is not a permutation is refused.
    let mut bad = fwd.clone();
    bad[0] = bad[1];
    assert!(matches!(
        CholeskyAnalysis::with_order(copy.symbolic(), &bad, 3),
        Err(CholeskyError::Pattern)
    ));
}

/// The symmetric product from the lower triangle equals the product with the full matrix, on one
/// thread and split over two (the body subdivided once has more rows than the split threshold),
/// with the spill buffer reused from a larger call.
#[test]
fn symmetric_products_from_the_lower_triangle_match_the_full_matrix() {
    let big = upsample(&common::load("data/makehuman/body_apose.obj"), 1).unwrap();
    let small = common::load("data/makehuman/body_apose.obj");
    let mut spill = Vec::new();
    for mesh in [&big, &small] {
        let (full, lower) = system(mesh, 0.1);
        let n = full.nrows();
        let mut rng = SplitMix64::new(11);
        let x: Vec<Vec3> = (0..n)
            .map(|_| Vec3::new(rng.gaussian(), rng.gaussian(), rng.gaussian()))
            .collect();
        let mut want = vec![Vec3::zeros(); n];
        for c in 0..3 {
            let xc: Vec<f64> = x.iter().map(|p| p[c]).collect();
            for (w, v) in want.iter_mut().zip(mul_vec(&full, &xc)) {
                w[c] = v;
            }
        }
        let scale = want.iter().map(|v| v.amax()).fold(0.0, f64::max);
        let mut got = vec![Vec3::new(f64::NAN, 0.0, 0.0); n];
        symmetric_lower_mul_points(&lower, &x, &mut got, &mut spill);
        let mut serial = vec![Vec3::zeros(); n];
        rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| symmetric_lower_mul_points(&lower, &x, &mut serial, &mut Vec::new()));
        for ((g, s), w) in got.iter().zip(&serial).zip(&want) {
            assert!((g - w).amax() <= 1e-12 * scale, "{n}: {g:?} vs {w:?}");
            assert!((s - w).amax() <= 1e-12 * scale, "{n}: {s:?} vs {w:?}");
        }
    }
}
