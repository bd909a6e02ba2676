//! The virtual range scanner used by the fitting benchmark: samples lie on the scanned surface
//! (to the noise), views cover what they see, and bad options are refused.

mod common;

use darts::fit::scanner::{range_scan, ScanOptions};
use darts::fit::FitError;
use darts::math::Vec3;
use darts::mesh::sample_surface;
use darts::query::SurfaceQuery;

#[test]
fn noiseless_samples_lie_on_the_surface_and_six_views_cover_the_body() {
    let body = common::load("data/makehuman/body_apose.obj");
    let query = SurfaceQuery::new(&body).unwrap();
    let options = ScanOptions {
        noise: 0.0,
        pitch: 0.08,
        ..ScanOptions::default()
    };
    let scan = range_scan(&[&body], &[], &options).unwrap();
    let d = query.closest_points(scan.positions.as_slice()).unwrap();
    let worst = d.iter().map(|c| c.distance).fold(0.0, f64::max);
    assert!(worst < 1e-9, "a noiseless sample is {worst} off the body");
    // Most of the body is seen: area samples of the body near the scan.
    let scan_query = SurfaceQuery::new(&scan).unwrap();
    let samples: Vec<_> = sample_surface(&body, 4000, 7)
        .unwrap()
        .into_iter()
        .map(|s| s.point)
        .collect();
    let near = scan_query
        .closest_points(&samples)
        .unwrap()
        .iter()
        .filter(|c| c.distance < 2.0 * options.pitch)
        .count();
    assert!(near * 100 > 90 * samples.len(), "only {near} of 4000 seen");
    // One view sees less than six.
    let one = range_scan(
        &[&body],
        &[],
        &ScanOptions {
            views: 1,
            ..options.clone()
        },
    )
    .unwrap();
    assert!(one.n_vertices() * 3 < scan.n_vertices());
}

#[test]
fn the_depth_noise_has_the_asked_spread_and_the_seed_repeats_it() {
    let body = common::load("data/makehuman/body_apose.obj");
    let query = SurfaceQuery::new(&body).unwrap();
    let options = ScanOptions {
        noise: 0.01,
        pitch: 0.08,
        ..ScanOptions::default()
    };
    let scan = range_scan(&[&body], &[], &options).unwrap();
    let d = query.closest_points(scan.positions.as_slice()).unwrap();
    // Noise is along the ray; the distance to the surface is at most its size, and on surfaces
    // facing the scanner about it: the RMS distance is below sigma but of its order.
    let rms = (d.iter().map(|c| c.distance * c.distance).sum::<f64>() / d.len() as f64).sqrt();
    assert!(
        rms < 1.05 * options.noise && rms > 0.4 * options.noise,
        "rms {rms}"
    );
    let again = range_scan(&[&body], &[], &options).unwrap();
    assert_eq!(again.positions.as_slice(), scan.positions.as_slice());
    let other = range_scan(
        &[&body],
        &[],
        &ScanOptions {
            seed: 2,
            ..options.clone()
        },
    )
    .unwrap();
    assert_ne!(other.positions.as_slice(), scan.positions.as_slice());
}

#[test]
fn bad_scan_options_and_empty_scenes_are_refused() {
    let body = common::load("data/makehuman/body_apose.obj");
    let bad = |o: ScanOptions| range_scan(&[&body], &[], &o).expect_err("must be refused");
    let base = ScanOptions::default();
    for (o, name) in [
        (
            ScanOptions {
                views: 0,
                ..base.clone()
            },
            "views",
        ),
        (
            ScanOptions {
                pitch: 0.0,
                ..base.clone()
            },
            "pitch",
        ),
        (
            ScanOptions {
                pitch: f64::NAN,
                ..base.clone()
            },
            "pitch",
        ),
        (
            ScanOptions {
                pitch: 1e-6,
                ..base.clone()
            },
            "pitch",
        ),
        (
            ScanOptions {
                noise: -0.1,
                ..base.clone()
            },
            "noise",
        ),
        (
            ScanOptions {
                max_jump: 0.0,
                ..base.clone()
            },
            "max_jump",
        ),
        (
            ScanOptions {
                up: Vec3::zeros(),
                ..base.clone()
            },
            "up",
        ),
        (
            ScanOptions {
                elevations: Vec::new(),
                ..base.clone()
            },
            "elevations",
        ),
        (
            ScanOptions {
                elevations: vec![0.0, 90.0],
                ..base.clone()
            },
            "elevations",
        ),
    ] {
        match bad(o) {
            FitError::BadOption { name: n, .. } => assert_eq!(n, name),
            e => panic!("{name}: {e}"),
        }
    }
    assert!(range_scan(&[], &[&body], &base).is_err());
}

#[test]
fn occluders_hide_what_is_behind_them_and_give_no_samples() {
    // A segmented scan: the long-sleeve top is kept, the body only blocks rays.
    let body = common::load("data/makehuman/body_apose.obj");
    let top = darts::template::Template::load(
        &common::repo("data/templates"),
        darts::template::Category::LongSleeveUpper,
    )
    .unwrap()
    .mesh;
    let options = ScanOptions {
        noise: 0.0,
        pitch: 0.06,
        ..ScanOptions::default()
    };
    let scan = range_scan(&[&top], &[&body], &options).unwrap();
    let on_top = SurfaceQuery::new(&top).unwrap();
    let worst = on_top
        .closest_points(scan.positions.as_slice())
        .unwrap()
        .iter()
        .map(|c| c.distance)
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "a sample is {worst} off the visible mesh");
    // Without the body in the way, more of the top is seen (its inside, through the openings,
    // and the parts the arms hide).
    let alone = range_scan(&[&top], &[], &options).unwrap();
    assert!(alone.n_vertices() > scan.n_vertices());
    // Faces of the scan face the scanner: outward, like the top's own normals.
    let normals = darts::mesh::geometry::face_normals(&scan);
    let mut outward = 0;
    for (f, n) in normals.iter() {
        let centre = scan.face_points(f).iter().sum::<Vec3>() / 3.0;
        let c = on_top.signed_distances(&[centre + 0.01 * n]).unwrap()[0];
        if c.signed_distance > 0.0 {
            outward += 1;
        }
    }
    assert!(
        outward * 100 > 95 * scan.n_faces(),
        "{outward} of {}",
        scan.n_faces()
    );
}
