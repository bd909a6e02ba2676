//! Specification of `darts::lines`: feature lines, their operations, correspondences and the
//! training losses (values and analytic gradients).

use std::f64::consts::{PI, TAU};

use darts::lines::{
    best_cyclic_match, chamfer, circularity_loss, edge_loss, line_targets, random_upsample_factor,
    ChamferDistance, ChamferOptions, FeatureLine, LinesError, NeighbourSearch, Reduction,
    RANDOM_UPSAMPLE_FACTORS,
};
use darts::math::Vec3;
use darts::mesh::VertexId;

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

/// Deterministic test data from the crate's generator, uniform in [-1, 1).
struct Rng(darts::rng::SplitMix64);
impl Rng {
    fn new(seed: u64) -> Self {
        Self(darts::rng::SplitMix64::new(seed))
    }
    fn next(&mut self) -> f64 {
        self.0.range(-1.0, 1.0)
    }
    fn vec(&mut self) -> Vec3 {
        Vec3::new(self.next(), self.next(), self.next())
    }
    fn points(&mut self, n: usize, scale: f64) -> Vec<Vec3> {
        (0..n).map(|_| self.vec() * scale).collect()
    }
}

/// An orthonormal frame `(e1, e2, normal)` of a tilted plane.
fn tilted_frame() -> (Vec3, Vec3, Vec3) {
    let normal = Vec3::new(0.3, -0.5, 0.81).normalize();
    let e1 = normal.cross(&Vec3::new(1.0, 0.2, 0.1)).normalize();
    let e2 = normal.cross(&e1);
    (e1, e2, normal)
}

/// Points at angles `phis` (radians) on a circle of radius `r` (radius `r(phi)` if given) about
/// `center` in the tilted plane.
fn on_circle(phis: &[f64], r: impl Fn(f64) -> f64, center: Vec3) -> Vec<Vec3> {
    let (e1, e2, _) = tilted_frame();
    phis.iter()
        .map(|&t| center + (e1 * t.cos() + e2 * t.sin()) * r(t))
        .collect()
}

fn uniform_angles(n: usize) -> Vec<f64> {
    (0..n).map(|k| TAU * k as f64 / n as f64).collect()
}

/// A regular `n`-gon inscribed in a circle of radius `r` in the xy-plane.
fn circle_polygon(n: usize, r: f64) -> Vec<Vec3> {
    uniform_angles(n)
        .iter()
        .map(|t| Vec3::new(r * t.cos(), r * t.sin(), 0.0))
        .collect()
}

/// Central finite differences of `f` with respect to every coordinate of `points`.
fn finite_differences(points: &[Vec3], h: f64, f: impl Fn(&[Vec3]) -> f64) -> Vec<Vec3> {
    let mut work = points.to_vec();
    let mut out = vec![Vec3::zeros(); points.len()];
    for i in 0..points.len() {
        for axis in 0..3 {
            let x = work[i][axis];
            work[i][axis] = x + h;
            let plus = f(&work);
            work[i][axis] = x - h;
            let minus = f(&work);
            work[i][axis] = x;
            out[i][axis] = (plus - minus) / (2.0 * h);
        }
    }
    out
}

/// Asserts `max |analytic - numeric| <= rel · max |analytic|` over all components.
fn assert_gradients_match(analytic: &[Vec3], numeric: &[Vec3], rel: f64, what: &str) {
    assert_eq!(analytic.len(), numeric.len());
    let scale = analytic.iter().map(|g| g.amax()).fold(0.0, f64::max);
    let err = analytic
        .iter()
        .zip(numeric)
        .map(|(a, n)| (a - n).amax())
        .fold(0.0, f64::max);
    assert!(scale > 0.0, "{what}: zero gradient tells nothing");
    assert!(
        err <= rel * scale,
        "{what}: gradient error {err:e} exceeds {rel:e} × {scale:e}"
    );
}

/// Distance from `p` to the segment `a`–`b` (written out here independently of the library).
fn point_segment_distance(p: &Vec3, a: &Vec3, b: &Vec3) -> f64 {
    let t = ((p - a).dot(&(b - a)) / (b - a).norm_squared()).clamp(0.0, 1.0);
    (p - (a + (b - a) * t)).norm()
}

fn line(points: Vec<Vec3>, closed: bool) -> FeatureLine {
    FeatureLine::new("test", points, closed).expect("valid test line")
}

// ---------------------------------------------------------------------------------------------
// FeatureLine basics
// ---------------------------------------------------------------------------------------------

#[test]
fn arc_length_of_a_fine_unit_circle_polygon_is_two_pi() {
    let n = 4000;
    let circle = line(circle_polygon(n, 1.0), true);
    assert_eq!(circle.segment_count(), n);
    // Exactly the perimeter of the inscribed polygon, within 1e-5 of 2pi.
    let perimeter = 2.0 * n as f64 * (PI / n as f64).sin();
    assert!((circle.arc_length() - perimeter).abs() < 1e-11);
    assert!((circle.arc_length() - TAU).abs() < 1e-5);
    assert!(circle.centroid().norm() < 1e-14);
}

#[test]
fn open_lines_have_one_segment_fewer_and_no_closing_segment() {
    let pts = vec![Vec3::zeros(), Vec3::x(), Vec3::x() + Vec3::y()];
    let open = line(pts.clone(), false);
    let closed = line(pts, true);
    assert_eq!((open.n_points(), open.segment_count()), (3, 2));
    assert_eq!(closed.segment_count(), 3);
    assert!((open.arc_length() - 2.0).abs() < 1e-15);
    assert!((closed.arc_length() - (2.0 + 2f64.sqrt())).abs() < 1e-15);
}

#[test]
fn reversed_runs_backwards_and_twice_is_identity() {
    let l = line(circle_polygon(7, 1.0), true)
        .with_vertices((0..7).map(VertexId).collect())
        .unwrap();
    let r = l.reversed();
    assert_eq!(r.points[0], l.points[6]);
    assert_eq!(r.vertices.as_ref().unwrap()[0], VertexId(6));
    assert_eq!(r.reversed(), l);
    assert!(l.hausdorff(&r) < 1e-15);
}

#[test]
fn serde_round_trip_and_validation_on_load() {
    let l = line(circle_polygon(5, 2.0), true)
        .with_vertices(vec![
            VertexId(3),
            VertexId(1),
            VertexId(4),
            VertexId(1),
            VertexId(5),
        ])
        .unwrap();
    let json = serde_json::to_string(&l).unwrap();
    let back: FeatureLine = serde_json::from_str(&json).unwrap();
    // serde_json's default float parsing may be off by an ulp, hence the tolerance.
    assert_eq!(
        (&back.name, back.closed, &back.vertices),
        (&l.name, l.closed, &l.vertices)
    );
    assert!(back.hausdorff(&l) < 1e-15);
    let too_short = r#"{"name":"neck","points":[[0,0,0],[1,0,0]],"closed":true,"vertices":null}"#;
    let err = serde_json::from_str::<FeatureLine>(too_short).unwrap_err();
    assert!(
        err.to_string()
            .contains("neck: 2 points, at least 3 needed"),
        "{err}"
    );
}

// ---------------------------------------------------------------------------------------------
// Resampling and upsampling
// ---------------------------------------------------------------------------------------------

#[test]
fn resample_spaces_points_equally_by_arc_length() {
    // An L-shaped open line of length 3 resampled to 7 points: spacing 0.5 along the curve.
    let l = line(
        vec![
            Vec3::zeros(),
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(2.0, 1.0, 0.0),
        ],
        false,
    );
    let r = l.resample(7).unwrap();
    let expected = [
        [0.0, 0.0],
        [0.5, 0.0],
        [1.0, 0.0],
        [1.5, 0.0],
        [2.0, 0.0],
        [2.0, 0.5],
        [2.0, 1.0],
    ];
    for (p, e) in r.points.iter().zip(expected) {
        assert!(
            (p - Vec3::new(e[0], e[1], 0.0)).norm() < 1e-15,
            "{p:?} vs {e:?}"
        );
    }
    assert_eq!(r.points[6], l.points[2], "open: both ends kept exactly");
    // A loop starts at point 0 and does not repeat it.
    let square = line(
        vec![Vec3::zeros(), Vec3::x(), Vec3::x() + Vec3::y(), Vec3::y()],
        true,
    );
    let r = square.resample(8).unwrap();
    assert_eq!(r.n_points(), 8);
    assert_eq!(r.points[0], square.points[0]);
    assert!((r.points[7] - Vec3::new(0.0, 0.5, 0.0)).norm() < 1e-15);
    assert!(r.closed && r.vertices.is_none());
}

/// The resampled polyline's vertices lie on the original, so every point of either curve is within
/// half a new spacing `δ` of the other (chord argument). On a regular N-gon resampled to `m >= N`
/// points (`δ` at most one edge), each chord cuts at most one corner of turning angle `2π/N`, and
/// the cut is at most `(δ/2) sin(π/N)` deep: at most `sin(π/N)/2` (6.5 % for N = 24) of an edge.
#[test]
fn resample_keeps_the_curve_within_the_corner_cut() {
    let (n, radius) = (24, 1.0);
    let original = line(circle_polygon(n, radius), true);
    let mean_edge = original.arc_length() / n as f64;
    // Measured: m = 24: 6e-16 (the samples are the vertices), 37: 1.105e-2, 100: 4.09e-3,
    // 500: 8.18e-4; the bound is tight to 0.3 %.
    for m in [24, 37, 100, 500] {
        let resampled = original.resample(m).unwrap();
        let spacing = original.arc_length() / m as f64;
        let h = resampled.hausdorff(&original);
        let corner_cut = 0.5 * spacing * (PI / n as f64).sin();
        assert!(
            h <= corner_cut + 1e-12,
            "m = {m}: {h} > corner cut {corner_cut}"
        );
        assert!(
            m == n || h > 0.99 * corner_cut,
            "m = {m}: the bound is tight"
        );
        assert!(h < 0.066 * mean_edge, "m = {m}: {h} vs edge {mean_edge}");
        assert!(h <= 0.5 * spacing, "m = {m}");
    }
    // A noisy open line: the general half-spacing bound.
    let mut rng = Rng::new(7);
    let noisy = line(rng.points(30, 1.0), false);
    for m in [10, 30, 90] {
        let resampled = noisy.resample(m).unwrap();
        let spacing = noisy.arc_length() / (m - 1) as f64;
        let h = resampled.hausdorff(&noisy);
        assert!(
            h <= 0.5 * spacing + 1e-12,
            "m = {m}: {h} > {}",
            0.5 * spacing
        );
    }
}

#[test]
fn upsample_inserts_points_on_every_segment_and_keeps_the_curve() {
    let mut rng = Rng::new(11);
    for closed in [true, false] {
        let l = line(rng.points(9, 2.0), closed);
        let up = l.upsample(5);
        let expected = if closed { 9 * 5 } else { 8 * 5 + 1 };
        assert_eq!(up.n_points(), expected);
        for (i, p) in l.points.iter().enumerate() {
            assert_eq!(up.points[i * 5], *p, "original points kept at i·factor");
        }
        assert!(up.hausdorff(&l) < 1e-12);
        assert!((up.arc_length() - l.arc_length()).abs() < 1e-12);
        assert_eq!(l.upsample(1), l);
        assert_eq!(l.upsample(0), l);
    }
}

#[test]
fn random_upsample_is_reproducible_and_draws_every_factor_in_8_to_18() {
    let l = line(circle_polygon(6, 1.0), true);
    let mut counts = [0usize; 19];
    let seeds = 2200u64;
    for seed in 0..seeds {
        let f = random_upsample_factor(seed);
        assert!(RANDOM_UPSAMPLE_FACTORS.contains(&f), "seed {seed}: {f}");
        counts[f] += 1;
    }
    // Uniform: 200 expected per value; each of the 11 values appears, none wildly off.
    for (f, &c) in counts.iter().enumerate().skip(8) {
        assert!(
            (130..=270).contains(&c),
            "factor {f} drawn {c} times in {seeds}"
        );
    }
    assert_eq!(counts[..8].iter().sum::<usize>(), 0);
    for seed in [0, 1, 42, u64::MAX] {
        let a = l.random_upsample(seed);
        assert_eq!(a, l.random_upsample(seed), "same seed, same result");
        assert_eq!(a.n_points(), 6 * random_upsample_factor(seed));
        assert!(a.hausdorff(&l) < 1e-12);
    }
}

// ---------------------------------------------------------------------------------------------
// Hausdorff distance
// ---------------------------------------------------------------------------------------------

#[test]
fn hausdorff_is_between_curves_not_vertex_sets() {
    // The same segment with an extra vertex: the vertex sets differ by 1, the curves not at all.
    let a = line(vec![Vec3::zeros(), Vec3::new(2.0, 0.0, 0.0)], false);
    let b = line(
        vec![Vec3::zeros(), Vec3::x(), Vec3::new(2.0, 0.0, 0.0)],
        false,
    );
    assert!(a.hausdorff(&b) < 1e-15);
    // A shorter sub-segment: the ends of the longer one are 0.5 away.
    let c = line(
        vec![Vec3::new(0.5, 0.0, 0.0), Vec3::new(1.5, 0.0, 0.0)],
        false,
    );
    assert!((a.hausdorff(&c) - 0.5).abs() < 1e-15);
    assert!((c.hausdorff(&a) - 0.5).abs() < 1e-15, "symmetric");
    // A parallel offset.
    let d = line(
        vec![Vec3::new(0.0, 0.3, 0.0), Vec3::new(2.0, 0.3, 0.0)],
        false,
    );
    assert!((a.hausdorff(&d) - 0.3).abs() < 1e-15);
}

#[test]
fn hausdorff_matches_dense_sampling_of_both_curves() {
    let mut rng = Rng::new(3);
    for trial in 0..5 {
        let a = line(rng.points(12, 1.0), trial % 2 == 0);
        let b = line(rng.points(9, 1.0), trial % 3 == 0);
        let h = a.hausdorff(&b);
        assert!((h - b.hausdorff(&a)).abs() < 1e-15, "symmetric");
        // Dense samples are points of the curves: a lower bound, within the sampling step.
        let (da, db) = (a.upsample(400), b.upsample(400));
        let directed = |x: &FeatureLine, y: &FeatureLine| {
            x.points
                .iter()
                .map(|p| {
                    y.segments()
                        .map(|(s, e)| point_segment_distance(p, &s, &e))
                        .fold(f64::INFINITY, f64::min)
                })
                .fold(0.0, f64::max)
        };
        let sampled = directed(&da, &b).max(directed(&db, &a));
        let step = da
            .segments()
            .chain(db.segments())
            .map(|(p, q)| (q - p).norm())
            .fold(0.0, f64::max);
        assert!(
            sampled <= h + 1e-12,
            "trial {trial}: sampled {sampled} > {h}"
        );
        assert!(
            h - sampled <= step,
            "trial {trial}: {h} vs sampled {sampled}"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Correspondence
// ---------------------------------------------------------------------------------------------

#[test]
fn best_cyclic_match_recovers_a_known_shift_and_reversal_of_a_noisy_loop() {
    let mut rng = Rng::new(5);
    let n = 40;
    let a: Vec<Vec3> = on_circle(&uniform_angles(n), |_| 1.0, Vec3::zeros())
        .into_iter()
        .map(|p| p + rng.vec() * 0.05)
        .collect();
    for (shift, reversed) in [(13, false), (13, true), (0, true), (39, false)] {
        // b[sigma(k)] = a[k] + noise.
        let mut b = vec![Vec3::zeros(); n];
        for (k, ak) in a.iter().enumerate() {
            let s = if reversed {
                (shift + n - k) % n
            } else {
                (k + shift) % n
            };
            b[s] = ak + rng.vec() * 0.01;
        }
        let m = best_cyclic_match(&a, &b).unwrap();
        assert_eq!((m.shift, m.reversed), (shift, reversed));
        let matched = m.apply(&b);
        let cost: f64 = (0..n).map(|k| (a[k] - matched[k]).norm_squared()).sum();
        assert!((cost - m.cost).abs() < 1e-12);
        assert!(matched.iter().zip(&a).all(|(p, q)| (p - q).norm() < 0.02));
    }
}

#[test]
fn line_targets_from_a_loop_with_a_different_point_count_start_and_direction() {
    let template = FeatureLine::new(
        "hem",
        on_circle(&uniform_angles(30), |_| 1.0, Vec3::zeros()),
        true,
    )
    .unwrap();
    // The target: 97 points, starting 100° further on, running the other way.
    let phis: Vec<f64> = (0..97)
        .map(|k| 100f64.to_radians() - TAU * k as f64 / 97.0)
        .collect();
    let target = FeatureLine::new(
        "predicted hem",
        on_circle(&phis, |_| 1.0, Vec3::zeros()),
        true,
    )
    .unwrap();
    let targets = line_targets(&template, &target).unwrap();
    assert_eq!(targets.len(), 30);
    // Every target lies on the target curve, within half a template spacing (chord π/30) of its
    // template point.
    let half_spacing = 2.0 * (PI / 30.0 / 2.0).sin();
    for (t, p) in targets.iter().zip(&template.points) {
        assert!((t - p).norm() <= half_spacing + 1e-3, "{}", (t - p).norm());
        assert!((t.norm() - 1.0).abs() < 1e-3);
    }
    // Open lines: only the direction is chosen.
    let open_template = line(
        (0..5).map(|i| Vec3::new(i as f64, 0.0, 0.0)).collect(),
        false,
    );
    let open_target = line(
        (0..11)
            .map(|i| Vec3::new(4.0 - 0.4 * i as f64, 0.1, 0.0))
            .collect(),
        false,
    );
    let t = line_targets(&open_template, &open_target).unwrap();
    for (k, p) in t.iter().enumerate() {
        assert!((p - Vec3::new(k as f64, 0.1, 0.0)).norm() < 1e-12);
    }
}

// ---------------------------------------------------------------------------------------------
// Chamfer distance
// ---------------------------------------------------------------------------------------------

const CONVENTIONS: [(ChamferDistance, Reduction); 4] = [
    (ChamferDistance::Squared, Reduction::Mean),
    (ChamferDistance::Squared, Reduction::Sum),
    (ChamferDistance::Euclidean, Reduction::Mean),
    (ChamferDistance::Euclidean, Reduction::Sum),
];

fn options(
    distance: ChamferDistance,
    reduction: Reduction,
    search: NeighbourSearch,
) -> ChamferOptions {
    ChamferOptions {
        distance,
        reduction,
        search,
    }
}

#[test]
fn chamfer_values_follow_the_documented_conventions() {
    // a = {0, (2,0,0)}, b = {(0,1,0)}: a->b distances 1 and sqrt(5); b->a distance 1.
    let a = [Vec3::zeros(), Vec3::new(2.0, 0.0, 0.0)];
    let b = [Vec3::y()];
    let expect = [
        (
            ChamferDistance::Squared,
            Reduction::Mean,
            (1.0 + 5.0) / 2.0 + 1.0,
        ),
        (ChamferDistance::Squared, Reduction::Sum, 1.0 + 5.0 + 1.0),
        (
            ChamferDistance::Euclidean,
            Reduction::Mean,
            (1.0 + 5f64.sqrt()) / 2.0 + 1.0,
        ),
        (
            ChamferDistance::Euclidean,
            Reduction::Sum,
            1.0 + 5f64.sqrt() + 1.0,
        ),
    ];
    for (d, r, v) in expect {
        let got = chamfer(&a, &b, &options(d, r, NeighbourSearch::Auto)).unwrap();
        assert!(
            (got.value - v).abs() < 1e-15,
            "{d:?} {r:?}: {} vs {v}",
            got.value
        );
    }
    // The default is the training convention: squared, mean per direction, summed.
    let default = ChamferOptions::default();
    assert_eq!(
        (default.distance, default.reduction),
        (ChamferDistance::Squared, Reduction::Mean)
    );
}

#[test]
fn chamfer_is_zero_for_identical_sets_and_symmetric() {
    let mut rng = Rng::new(17);
    let a = rng.points(50, 1.0);
    let b = rng.points(31, 1.0);
    for (d, r) in CONVENTIONS {
        let o = options(d, r, NeighbourSearch::Auto);
        let same = chamfer(&a, &a, &o).unwrap();
        assert_eq!(same.value, 0.0);
        assert!(same.grad_a.iter().all(|g| g.norm() == 0.0));
        let ab = chamfer(&a, &b, &o).unwrap();
        let ba = chamfer(&b, &a, &o).unwrap();
        assert!((ab.value - ba.value).abs() < 1e-13);
        assert_eq!(ab.nearest_in_b, ba.nearest_in_a);
        for (g, h) in ab.grad_a.iter().zip(&ba.grad_b) {
            assert!((g - h).norm() < 1e-13);
        }
    }
}

#[test]
fn chamfer_kdtree_agrees_with_brute_force() {
    let mut rng = Rng::new(23);
    for (na, nb) in [(1, 1), (1, 40), (200, 150), (1000, 37)] {
        let a = rng.points(na, 3.0);
        let b = rng.points(nb, 3.0);
        for (d, r) in CONVENTIONS {
            let tree = chamfer(&a, &b, &options(d, r, NeighbourSearch::KdTree)).unwrap();
            let brute = chamfer(&a, &b, &options(d, r, NeighbourSearch::BruteForce)).unwrap();
            assert_eq!(tree.nearest_in_b, brute.nearest_in_b, "{na}x{nb}");
            assert_eq!(tree.nearest_in_a, brute.nearest_in_a, "{na}x{nb}");
            assert!((tree.value - brute.value).abs() <= 1e-12 * brute.value.max(1.0));
            assert_eq!(tree.grad_a, brute.grad_a);
            assert_eq!(tree.grad_b, brute.grad_b);
        }
    }
}

#[test]
fn chamfer_gradients_match_central_finite_differences() {
    let mut rng = Rng::new(29);
    let a = rng.points(25, 1.0);
    let b = rng.points(18, 1.0);
    for (d, r) in CONVENTIONS {
        let o = options(d, r, NeighbourSearch::Auto);
        let loss = chamfer(&a, &b, &o).unwrap();
        let fd_a = finite_differences(&a, 1e-6, |x| chamfer(x, &b, &o).unwrap().value);
        let fd_b = finite_differences(&b, 1e-6, |y| chamfer(&a, y, &o).unwrap().value);
        assert_gradients_match(&loss.grad_a, &fd_a, 1e-6, &format!("{d:?} {r:?} wrt a"));
        assert_gradients_match(&loss.grad_b, &fd_b, 1e-6, &format!("{d:?} {r:?} wrt b"));
    }
}

// ---------------------------------------------------------------------------------------------
// Edge regularization
// ---------------------------------------------------------------------------------------------

#[test]
fn edge_loss_is_the_mean_or_sum_of_squared_segment_lengths() {
    let square = [
        Vec3::zeros(),
        Vec3::x() * 2.0,
        Vec3::new(2.0, 1.0, 0.0),
        Vec3::y(),
    ];
    // Closed: squared lengths 4, 1, 4, 1; open: the first three.
    let closed_sum = edge_loss(&square, true, Reduction::Sum).unwrap();
    assert!((closed_sum.value - 10.0).abs() < 1e-15);
    let closed_mean = edge_loss(&square, true, Reduction::Mean).unwrap();
    assert!((closed_mean.value - 2.5).abs() < 1e-15);
    let open_mean = edge_loss(&square, false, Reduction::Mean).unwrap();
    assert!((open_mean.value - 3.0).abs() < 1e-15);
    let l = FeatureLine::new("cuff", square.to_vec(), true).unwrap();
    assert_eq!(l.edge_loss(Reduction::Sum).unwrap(), closed_sum);
}

#[test]
fn edge_loss_gradient_matches_central_finite_differences() {
    let mut rng = Rng::new(31);
    let pts = rng.points(15, 1.0);
    for closed in [true, false] {
        for r in [Reduction::Mean, Reduction::Sum] {
            let loss = edge_loss(&pts, closed, r).unwrap();
            let fd = finite_differences(&pts, 1e-6, |x| edge_loss(x, closed, r).unwrap().value);
            assert_gradients_match(&loss.grad, &fd, 1e-6, &format!("edge {closed} {r:?}"));
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Circularity
// ---------------------------------------------------------------------------------------------

#[test]
fn circularity_vanishes_on_a_uniform_circle_in_a_tilted_plane() {
    let center = Vec3::new(0.7, -1.2, 3.4);
    let circle = on_circle(&uniform_angles(24), |_| 2.3, center);
    let loss = circularity_loss(&circle).unwrap();
    assert!(loss.value < 1e-12, "{}", loss.value);
    assert!((loss.winding() - 1.0).abs() < 1e-12);
    assert!((loss.centroid - center).norm() < 1e-12);
    let (_, _, normal) = tilted_frame();
    assert!((loss.normal - normal).norm() < 1e-12);
    // Traversed the other way: the normal flips so the loop still winds positively.
    let mut backwards = circle.clone();
    backwards.reverse();
    let back = circularity_loss(&backwards).unwrap();
    assert!(back.value < 1e-12);
    assert!((back.normal + normal).norm() < 1e-12);
    assert!(back.angles.iter().all(|&t| t > 0.0));
}

/// Thresholds, in units of `(2pi/n)²` (0.0171 for n = 48, the squared ideal step): a uniform circle
/// gives < 1e-12 absolute; 36 points bunched into one half of the circle and 12 in the other give
/// more than 0.1 (observed 0.27: angles are about the centroid, which moves towards the dense
/// half); a doubly wound spiral gives at least 1 (the winding term alone) and its winding is 2.
#[test]
fn circularity_penalises_bunched_spacing_and_double_winding() {
    let n = 48;
    // Bunched: 36 points in the first half turn, 12 in the second.
    let phis: Vec<f64> = (0..n)
        .map(|k| {
            if k < 36 {
                PI * k as f64 / 36.0
            } else {
                PI + PI * (k - 36) as f64 / 12.0
            }
        })
        .collect();
    let bunched = circularity_loss(&on_circle(&phis, |_| 1.0, Vec3::zeros())).unwrap();
    let unit = (TAU / n as f64).powi(2);
    assert!(bunched.value > 0.1 * unit, "bunched: {}", bunched.value);
    assert!((bunched.winding() - 1.0).abs() < 1e-12);

    // A spiral winding twice, radius growing from 1 to 2.
    let phis: Vec<f64> = (0..n).map(|k| 2.0 * TAU * k as f64 / n as f64).collect();
    let spiral = on_circle(&phis, |t| 1.0 + t / (2.0 * TAU), Vec3::new(1.0, 2.0, 3.0));
    let loss = circularity_loss(&spiral).unwrap();
    assert!(
        (loss.winding() - 2.0).abs() < 1e-9,
        "winding {}",
        loss.winding()
    );
    assert!(
        loss.value >= unit - 1e-12,
        "spiral: {} < {unit}",
        loss.value
    );
}

#[test]
fn circularity_gradient_matches_central_finite_differences_on_a_noisy_loop() {
    let mut rng = Rng::new(37);
    let center = Vec3::new(-0.4, 0.9, 0.2);
    for n in [5, 20] {
        let phis: Vec<f64> = uniform_angles(n)
            .iter()
            .map(|t| t + 0.2 * rng.next())
            .collect();
        let pts: Vec<Vec3> = on_circle(&phis, |_| 1.3, center)
            .into_iter()
            .map(|p| p + rng.vec() * 0.15)
            .collect();
        let loss = circularity_loss(&pts).unwrap();
        assert!(loss.value > 1e-4);
        let fd = finite_differences(&pts, 1e-6, |x| circularity_loss(x).unwrap().value);
        assert_gradients_match(&loss.grad, &fd, 1e-6, &format!("circularity n = {n}"));
        // Translation invariance: the gradient sums to zero.
        assert!(loss.grad.iter().sum::<Vec3>().norm() < 1e-12);
    }
}

// ---------------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------------

#[test]
fn every_error_path_gives_its_variant() {
    let p = |x: f64| Vec3::new(x, 0.0, 0.0);
    let tri = vec![Vec3::zeros(), Vec3::x(), Vec3::y()];

    let e = FeatureLine::new("hem", vec![p(0.0), p(1.0)], true).unwrap_err();
    assert_eq!(
        e,
        LinesError::TooFewPoints {
            name: "hem".into(),
            got: 2,
            min: 3
        }
    );
    assert_eq!(e.to_string(), "hem: 2 points, at least 3 needed");
    assert!(matches!(
        FeatureLine::new("seam", vec![p(0.0)], false),
        Err(LinesError::TooFewPoints { got: 1, min: 2, .. })
    ));
    let e =
        FeatureLine::new("hem", vec![p(0.0), Vec3::new(1.0, f64::NAN, 0.0)], false).unwrap_err();
    assert!(matches!(&e, LinesError::NonFinite { name, point: 1, axis: 1, .. } if name == "hem"));
    assert!(matches!(
        line(tri.clone(), true).with_vertices(vec![VertexId(0)]),
        Err(LinesError::LengthMismatch {
            got: 1,
            expected: 3,
            ..
        })
    ));

    // Resampling.
    assert!(matches!(
        line(tri.clone(), true).resample(2),
        Err(LinesError::TooFewPoints { got: 2, min: 3, .. })
    ));
    assert!(matches!(
        line(vec![p(1.0), p(1.0)], false).resample(5),
        Err(LinesError::Degenerate { .. })
    ));

    // Correspondence.
    assert!(matches!(
        best_cyclic_match(&tri, &[tri.clone(), tri.clone()].concat()),
        Err(LinesError::LengthMismatch {
            got: 6,
            expected: 3,
            ..
        })
    ));
    assert!(matches!(
        best_cyclic_match(&tri[..2], &tri[..2]),
        Err(LinesError::TooFewPoints { .. })
    ));
    let e = line_targets(&line(tri.clone(), true), &line(tri.clone(), false)).unwrap_err();
    assert!(matches!(
        e,
        LinesError::ClosureMismatch {
            template_closed: true,
            ..
        }
    ));

    // Chamfer.
    assert_eq!(
        chamfer(&[], &tri, &ChamferOptions::default()).unwrap_err(),
        LinesError::EmptySet {
            name: "chamfer set a".into()
        }
    );
    assert!(matches!(
        chamfer(&tri, &[], &ChamferOptions::default()),
        Err(LinesError::EmptySet { .. })
    ));
    assert!(matches!(
        chamfer(
            &tri,
            &[Vec3::new(0.0, 0.0, f64::INFINITY)],
            &ChamferOptions::default()
        ),
        Err(LinesError::NonFinite {
            point: 0,
            axis: 2,
            ..
        })
    ));

    // Edge loss.
    assert!(matches!(
        edge_loss(&tri[..2], true, Reduction::Mean),
        Err(LinesError::TooFewPoints { got: 2, min: 3, .. })
    ));
    assert!(matches!(
        edge_loss(&[p(0.0), p(f64::NAN)], false, Reduction::Mean),
        Err(LinesError::NonFinite { .. })
    ));

    // Circularity.
    assert!(matches!(
        circularity_loss(&tri[..2]),
        Err(LinesError::TooFewPoints { .. })
    ));
    assert!(matches!(
        circularity_loss(&[p(0.0), p(0.0), p(f64::NAN)]),
        Err(LinesError::NonFinite { .. })
    ));
    let coincident = circularity_loss(&[p(1.0); 4]).unwrap_err();
    assert!(
        coincident.to_string().contains("all points coincide"),
        "{coincident}"
    );
    let collinear = circularity_loss(&[p(0.0), p(1.0), p(2.0), p(3.0)]).unwrap_err();
    assert!(
        collinear.to_string().contains("no unique best-fit plane"),
        "{collinear}"
    );
    // A square with its centroid as a fifth point: that point is on the axis.
    let with_center = [p(1.0), Vec3::y(), p(-1.0), -Vec3::y(), Vec3::zeros()];
    let axis = circularity_loss(&with_center).unwrap_err();
    assert!(
        axis.to_string().contains("point 4 lies on the axis"),
        "{axis}"
    );
    assert_eq!(
        line(tri, false).circularity_loss().unwrap_err(),
        LinesError::NotClosed {
            name: "test".into()
        }
    );

    // Into the crate error.
    let crate_error: darts::Error = LinesError::EmptySet { name: "x".into() }.into();
    assert!(matches!(crate_error, darts::Error::Lines(_)));
}
