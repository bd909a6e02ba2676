//! The SCALE training data: the clothed-surface sampler, pose normalization, the block split, the
//! dataset file (round trip and hostile files).

#![cfg(feature = "nets")]

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Instant;

use darts::anim::{motion_for, pose_frame, Bvh, Dressed, Rig};
use darts::anim::{normalized_pose, root_bone};
use darts::io::bundled::{BODY_PATH, LIBRARY_PATH, MOTION_PATH, RIG_PATH, WEIGHTS_PATH};
use darts::math::Vec3;
use darts::mesh::TriMesh;
use darts::nets::scale::{
    build_dataset, fitted_garment, sample_clothed, sample_surface, simulation_stride, CoverOptions,
    DatasetOptions, OrientedPoints, ScaleDataset, Truth,
};
use darts::nets::shared::{block_split, Split};
use darts::nets::shared::{GARMENT_COLOR, SKIN_COLOR};
use darts::nets::NetsError;
use darts::query::SurfaceQuery;
use darts::template::Category;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A skirt over 6 frames (0, 100, ..., 500), 3 blocks with the last one test, 2,048 points.
fn small_options() -> DatasetOptions {
    DatasetOptions {
        category: Category::Skirt,
        frames: 0..600,
        stride: 100,
        points: 2048,
        blocks: 3,
        test_every: 3,
        ..DatasetOptions::default()
    }
}

fn small_dataset() -> &'static ScaleDataset {
    static DATA: OnceLock<ScaleDataset> = OnceLock::new();
    DATA.get_or_init(|| {
        let start = Instant::now();
        let d = build_dataset(root(), &small_options(), None).expect("the small dataset builds");
        eprintln!(
            "small dataset: {} frames x {} points in {:.2} s",
            d.len(),
            d.points_per_frame(),
            start.elapsed().as_secs_f64()
        );
        d
    })
}

/// A dressed, fitted skirt and the rig's motion over frames 0..600.
struct Scene {
    dressed: Dressed,
    motion: darts::anim::Motion,
}

fn scene() -> &'static Scene {
    static SCENE: OnceLock<Scene> = OnceLock::new();
    SCENE.get_or_init(|| {
        let body_path = root().join(BODY_PATH);
        let body = darts::io::read_trimesh(&body_path).expect("the body loads");
        let garment = fitted_garment(&root().join(LIBRARY_PATH), &body, Category::Skirt)
            .expect("the skirt fits");
        let dressed = Dressed::load(
            &body_path,
            &root().join(RIG_PATH),
            &root().join(WEIGHTS_PATH),
            garment,
        )
        .expect("the dressed body loads");
        let path = root().join(MOTION_PATH);
        let clip = Bvh::from_file(&path).expect("the clip parses");
        let motion =
            motion_for(&clip, &path, &dressed.rig, Some(0..600), None).expect("the clip retargets");
        Scene { dressed, motion }
    })
}

fn check_oriented(p: &OrientedPoints, n: usize) {
    assert_eq!(p.points.len(), n);
    assert_eq!(p.normals.len(), n);
    assert_eq!(p.colors.len(), n);
    for m in &p.normals {
        assert!((m.norm() - 1.0).abs() < 1e-6, "normal length {}", m.norm());
    }
    for c in &p.colors {
        assert!(*c == GARMENT_COLOR || *c == SKIN_COLOR, "color {c:?}");
    }
}

#[test]
fn clothed_samples_are_exact_in_count_unit_and_never_under_the_garment() {
    let s = scene();
    let cover = CoverOptions::default();
    for frame in [0, 300, 599] {
        let pose = normalized_pose(&s.motion.poses[frame], &s.dressed.rig);
        let posed = pose_frame(&s.dressed, &pose, None).expect("the frame poses");
        let garment = s
            .dressed
            .garment
            .mesh
            .with_positions(posed.garment.clone())
            .expect("the posed garment is a mesh");
        let n = 3000;
        let start = Instant::now();
        let p = sample_clothed(&posed.body, &garment, n, 7, &cover).expect("the frame samples");
        eprintln!(
            "sample_clothed {n} points: {:.1} ms",
            1e3 * start.elapsed().as_secs_f64()
        );
        check_oriented(&p, n);
        let garment_points = p.count_colored(GARMENT_COLOR);
        let skin_points = p.count_colored(SKIN_COLOR);
        assert!(garment_points > n / 10 && skin_points > n / 10);
        assert_eq!(garment_points + skin_points, n);
        // No skin sample under the garment.
        let gq = SurfaceQuery::new(&garment).expect("the garment is queryable");
        let bq = SurfaceQuery::new(&posed.body).expect("the body is queryable");
        for ((q, m), c) in p.points.iter().zip(&p.normals).zip(&p.colors) {
            if *c == SKIN_COLOR {
                let d = gq.closest_point(*q).expect("finite").distance;
                assert!(d >= cover.near, "a skin sample {d} dm from the garment");
                let hit = gq
                    .cast_ray(*q + *m * 1e-6, *m, cover.reach)
                    .expect("finite");
                assert!(hit.is_none(), "a skin sample faces the garment from inside");
            }
        }
        // Garment normals face away from the body.
        let garment_samples: Vec<(Vec3, Vec3)> = p
            .points
            .iter()
            .zip(&p.normals)
            .zip(&p.colors)
            .filter(|(_, c)| **c == GARMENT_COLOR)
            .map(|((q, m), _)| (*q, *m))
            .collect();
        let qs: Vec<Vec3> = garment_samples.iter().map(|(q, _)| *q).collect();
        let closest = bq.closest_points(&qs).expect("finite");
        let outward = garment_samples
            .iter()
            .zip(&closest)
            .filter(|((q, m), c)| m.dot(&(q - c.position)) > 0.0)
            .count();
        assert!(
            outward as f64 > 0.9 * garment_samples.len() as f64,
            "{outward} of {} garment normals face away from the body",
            garment_samples.len()
        );
        // Seeded.
        let again = sample_clothed(&posed.body, &garment, n, 7, &cover).expect("the frame samples");
        assert_eq!(p, again);
    }
}

#[test]
fn the_bare_surface_is_skin_colored_and_exact_in_count() {
    let s = scene();
    let p = sample_surface(&s.dressed.body, 1000, 3).expect("the body samples");
    check_oriented(&p, 1000);
    assert_eq!(p.count_colored(SKIN_COLOR), 1000);
}

#[test]
fn the_skirt_stands_off_the_body() {
    let s = scene();
    let q = SurfaceQuery::new(&s.dressed.body).expect("the body is queryable");
    let d = q
        .signed_distances(s.dressed.garment.mesh.positions.as_slice())
        .expect("finite");
    let far = d.iter().filter(|x| x.signed_distance > 0.3).count();
    assert!(
        far as f64 > 0.3 * d.len() as f64,
        "{far} of {} skirt vertices more than 3 cm off the body",
        d.len()
    );
}

#[test]
fn normalized_poses_keep_the_root_at_its_rest_frame() {
    let s = scene();
    let rig: &Rig = &s.dressed.rig;
    let r = root_bone(rig).expect("the rig has a root");
    let rest = rig.bones[r].rest;
    let mut moved = 0;
    for frame in [0, 150, 300, 450, 599] {
        let raw = &s.motion.poses[frame];
        let raw_frame = raw.bone_frames(rig).expect("the pose fits")[r];
        if (raw_frame.translation.vector - rest.translation.vector).norm() > 1e-3
            || raw_frame.rotation.angle_to(&rest.rotation) > 1e-3
        {
            moved += 1;
        }
        let pose = normalized_pose(raw, rig);
        let m = pose.bone_frames(rig).expect("the pose fits")[r];
        assert!((m.translation.vector - rest.translation.vector).norm() < 1e-12);
        assert!(m.rotation.angle_to(&rest.rotation) < 1e-12);
        // Other bones keep their local poses.
        for b in 0..rig.len() {
            if rig.bones[b].parent.is_some() {
                assert_eq!(pose.rotations[b], raw.rotations[b]);
            }
        }
    }
    assert!(
        moved >= 3,
        "the raw clip moves its root in only {moved} of 5 frames"
    );
}

#[test]
fn the_small_dataset_is_consistent_and_normalized() {
    let d = small_dataset();
    let o = small_options();
    assert_eq!(d.frames, vec![0, 100, 200, 300, 400, 500]);
    assert_eq!(d.split, block_split(6, 3, 3));
    assert_eq!(d.indices(Split::Test), vec![4, 5]);
    assert_eq!(d.units, "decimetres");
    for k in 0..d.len() {
        check_oriented(&d.truth[k], o.points);
        check_oriented(&d.skinned[k], o.points);
        assert_eq!(d.bodies[k].len(), d.rest_body.len());
        let g = d.truth[k].count_colored(GARMENT_COLOR) as f64 / o.points as f64;
        eprintln!("frame {}: garment fraction {g:.3}", d.frames[k]);
        assert!(g > 0.1 && g < 0.9);
    }
    // Each body is the normalized pose's, shifted so that the root joint is at the origin, and
    // the root bone's skinning transform is the identity (root at rest place and orientation).
    let s = scene();
    let r = root_bone(&s.dressed.rig).expect("the rig has a root");
    let origin = s.dressed.rig.bones[r].head;
    assert!((d.origin - origin).norm() < 1e-6);
    for (k, &frame) in d.frames.iter().enumerate() {
        let pose = normalized_pose(&s.motion.poses[frame], &s.dressed.rig);
        let root_skin = pose.skinning_transforms(&s.dressed.rig).expect("fits")[r];
        assert!(root_skin.translation.vector.norm() < 1e-12 && root_skin.rotation.angle() < 1e-12);
        let posed = pose_frame(&s.dressed, &pose, None).expect("the frame poses");
        let worst = posed
            .body
            .positions
            .as_slice()
            .iter()
            .zip(&d.bodies[k])
            .map(|(p, q)| (p - origin - q).norm())
            .fold(0.0, f64::max);
        assert!(worst < 1e-5, "frame {frame}: body off by {worst} dm");
        let root_joint = pose.joint_positions(&s.dressed.rig).expect("fits")[r].0 - origin;
        assert!(
            root_joint.norm() < 1e-12,
            "frame {frame}: root joint at {root_joint:?}"
        );
    }
    assert!(
        s.motion.poses[500]
            .skinning_transforms(&s.dressed.rig)
            .expect("fits")[r]
            .translation
            .vector
            .norm()
            > 0.1,
        "the raw clip does not move the root"
    );
    let mesh: TriMesh = d.body_mesh(0).expect("the body is a mesh");
    assert_eq!(mesh.n_vertices(), d.rest_body.len());
}

#[test]
fn the_dataset_file_round_trips_exactly() {
    let d = small_dataset();
    let dir = tempfile::tempdir().expect("a temporary folder");
    let path = dir.path().join("skirt.safetensors");
    d.save(&path).expect("the dataset saves");
    let size = std::fs::metadata(&path).expect("the file exists").len();
    eprintln!("{} frames: {size} bytes", d.len());
    let back = ScaleDataset::load(&path).expect("the dataset loads");
    assert_eq!(&back, d);
}

#[test]
fn the_block_split_keeps_test_blocks_whole() {
    for n in [7, 10, 100, 230, 231] {
        let split = block_split(n, 10, 3);
        let test = split.iter().filter(|&&s| s == Split::Test).count();
        let fraction = test as f64 / n as f64;
        if n >= 10 {
            assert!(
                (0.25..=0.35).contains(&fraction),
                "n {n}: test fraction {fraction}"
            );
        }
        // Every block is all test or all train, and test blocks are 2, 5, 8.
        let mut blocks: HashMap<usize, Vec<Split>> = HashMap::new();
        for (k, s) in split.iter().enumerate() {
            blocks.entry(k * 10 / n).or_default().push(*s);
        }
        for (b, s) in &blocks {
            let expected = if [2, 5, 8].contains(b) {
                Split::Test
            } else {
                Split::Train
            };
            assert!(s.iter().all(|&x| x == expected), "block {b} is mixed");
        }
    }
    assert_eq!(block_split(0, 10, 3), Vec::<Split>::new());
}

/// A hand-made dataset: a tetrahedron body, 2 frames, 4 points each.
fn tiny_dataset() -> ScaleDataset {
    let tetra = vec![
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(0.0, 0.0, 1.0),
    ];
    let points = |s: f64| OrientedPoints {
        points: tetra.iter().map(|p| p * s).collect(),
        normals: vec![Vec3::x(), Vec3::y(), Vec3::z(), -Vec3::x()],
        colors: vec![SKIN_COLOR, GARMENT_COLOR, SKIN_COLOR, GARMENT_COLOR],
    };
    ScaleDataset {
        category: Category::ShortSleeveUpper,
        units: "decimetres".into(),
        origin: Vec3::new(0.0, 9.5, 0.0),
        options: DatasetOptions {
            category: Category::ShortSleeveUpper,
            ..DatasetOptions::default()
        },
        frames: vec![0, 12],
        split: vec![Split::Train, Split::Test],
        body_triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        rest_body: tetra.clone(),
        bodies: vec![tetra.clone(), tetra.iter().map(|p| p * 2.0).collect()],
        truth: vec![points(1.0), points(2.0)],
        skinned: vec![points(0.5), points(0.25)],
    }
}

/// A tensor's dtype, shape and little-endian bytes.
type RawTensor = (Dtype, Vec<usize>, Vec<u8>);

/// The file at `path` rewritten with tensor `name` replaced by `replacement`.
fn rewrite(path: &Path, out: &Path, name: &str, replacement: RawTensor) {
    let bytes = std::fs::read(path).expect("the file reads");
    let (_, header) = SafeTensors::read_metadata(&bytes).expect("a valid file");
    let metadata = header.metadata().clone();
    let st = SafeTensors::deserialize(&bytes).expect("a valid file");
    let mut tensors: Vec<(String, TensorView)> = st
        .tensors()
        .into_iter()
        .filter(|(n, _)| n != name)
        .collect();
    let (dtype, shape, data) = &replacement;
    tensors.push((
        name.to_string(),
        TensorView::new(*dtype, shape.clone(), data).expect("a consistent view"),
    ));
    let out_bytes = safetensors::serialize(tensors, metadata).expect("serializes");
    std::fs::write(out, out_bytes).expect("writes");
}

fn dataset_error(result: darts::Result<ScaleDataset>) -> (PathBuf, String, String) {
    match result {
        Err(darts::Error::Nets(NetsError::DatasetFile { path, item, why })) => (path, item, why),
        Err(e) => panic!("expected a dataset file error, got {e}"),
        Ok(_) => panic!("a bad file loaded"),
    }
}

fn f32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|x| x.to_le_bytes()).collect()
}

#[test]
fn hostile_dataset_files_give_typed_errors() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let good = dir.path().join("tiny.safetensors");
    let d = tiny_dataset();
    d.save(&good).expect("the tiny dataset saves");
    assert_eq!(ScaleDataset::load(&good).expect("it loads"), d);
    let bad = dir.path().join("bad.safetensors");

    // Truncated.
    let bytes = std::fs::read(&good).expect("reads");
    for cut in [0, 4, 8, 100, bytes.len() - 1] {
        std::fs::write(&bad, &bytes[..cut]).expect("writes");
        let (path, item, _) = dataset_error(ScaleDataset::load(&bad));
        assert_eq!((path.as_path(), item.as_str()), (bad.as_path(), "header"));
    }
    // A header claiming a huge length.
    let mut huge = bytes.clone();
    huge[..8].copy_from_slice(&u64::MAX.to_le_bytes());
    std::fs::write(&bad, &huge).expect("writes");
    assert_eq!(dataset_error(ScaleDataset::load(&bad)).1, "header");

    // Shapes that disagree.
    let cases: Vec<(&str, RawTensor)> = vec![
        ("bodies", (Dtype::F32, vec![2, 3, 3], f32_bytes(&[0.0; 18]))),
        (
            "skinned_points",
            (Dtype::F32, vec![2, 5, 3], f32_bytes(&[0.0; 30])),
        ),
        (
            "truth_normals",
            (Dtype::F32, vec![2, 4], f32_bytes(&[1.0; 8])),
        ),
        (
            "split",
            (
                Dtype::I64,
                vec![3],
                [0i64, 1, 0].iter().flat_map(|x| x.to_le_bytes()).collect(),
            ),
        ),
        (
            "split",
            (
                Dtype::I64,
                vec![2],
                [0i64, 7].iter().flat_map(|x| x.to_le_bytes()).collect(),
            ),
        ),
        ("frames", (Dtype::F32, vec![2], f32_bytes(&[0.0, 12.0]))),
        (
            "frames",
            (
                Dtype::I64,
                vec![2],
                [12i64, 0].iter().flat_map(|x| x.to_le_bytes()).collect(),
            ),
        ),
        (
            "body_triangles",
            (
                Dtype::I64,
                vec![1, 3],
                [0i64, 1, 9].iter().flat_map(|x| x.to_le_bytes()).collect(),
            ),
        ),
    ];
    for (name, replacement) in cases {
        rewrite(&good, &bad, name, replacement);
        let (path, item, why) = dataset_error(ScaleDataset::load(&bad));
        assert_eq!(path, bad);
        assert_eq!(item, name, "{why}");
    }

    // Non-finite and out-of-range values.
    let mut values = vec![0.5f32; 24];
    values[5] = f32::NAN;
    rewrite(
        &good,
        &bad,
        "truth_points",
        (Dtype::F32, vec![2, 4, 3], f32_bytes(&values)),
    );
    let (_, item, why) = dataset_error(ScaleDataset::load(&bad));
    assert_eq!(item, "truth_points");
    assert!(why.contains("not finite"), "{why}");
    for (name, value) in [
        ("bodies", f32::INFINITY),
        ("skinned_normals", 0.5),
        ("truth_colors", 2.0),
    ] {
        let replacement = (Dtype::F32, vec![2, 4, 3], f32_bytes(&[value; 24]));
        rewrite(&good, &bad, name, replacement);
        assert_eq!(dataset_error(ScaleDataset::load(&bad)).1, name);
    }

    // A missing tensor.
    let bytes = std::fs::read(&good).expect("reads");
    let (_, header) = SafeTensors::read_metadata(&bytes).expect("valid");
    let st = SafeTensors::deserialize(&bytes).expect("valid");
    let kept: Vec<_> = st
        .tensors()
        .into_iter()
        .filter(|(n, _)| n != "rest_body")
        .collect();
    std::fs::write(
        &bad,
        safetensors::serialize(kept, header.metadata().clone()).expect("serializes"),
    )
    .expect("writes");
    assert_eq!(dataset_error(ScaleDataset::load(&bad)).1, "rest_body");

    // Bad metadata: an unknown category, other units, no metadata at all.
    for (key, value) in [("category", "cape"), ("units", "metres"), ("format", "x")] {
        let tensors = st.tensors();
        let mut metadata = header.metadata().clone().expect("metadata");
        metadata.insert(key.to_string(), value.to_string());
        std::fs::write(
            &bad,
            safetensors::serialize(tensors, Some(metadata)).expect("serializes"),
        )
        .expect("writes");
        assert_eq!(dataset_error(ScaleDataset::load(&bad)).1, key);
    }
    std::fs::write(
        &bad,
        safetensors::serialize(st.tensors(), None).expect("serializes"),
    )
    .expect("writes");
    assert_eq!(dataset_error(ScaleDataset::load(&bad)).1, "format");
}

/// The default dataset (a skirt over the whole clip): build time, file size, point fractions.
/// Slow (minutes): `cargo test --release --test scale_dataset -- --ignored --nocapture`.
#[test]
#[ignore]
fn the_default_dataset_builds() {
    let options = DatasetOptions::default();
    let start = Instant::now();
    let d = build_dataset(root(), &options, None).expect("the default dataset builds");
    let seconds = start.elapsed().as_secs_f64();
    let dir = tempfile::tempdir().expect("a temporary folder");
    let path = dir.path().join("skirt.safetensors");
    d.save(&path).expect("saves");
    let size = std::fs::metadata(&path).expect("exists").len();
    let garment: usize = d.truth.iter().map(|p| p.count_colored(GARMENT_COLOR)).sum();
    let total = d.len() * d.points_per_frame();
    let test = d.indices(Split::Test).len();
    eprintln!(
        "default: {} frames ({test} test) x {} points in {seconds:.1} s ({:.0} ms per frame); \
         {size} bytes; garment fraction {:.3}",
        d.len(),
        d.points_per_frame(),
        1e3 * seconds / d.len() as f64,
        garment as f64 / total as f64
    );
    assert_eq!(ScaleDataset::load(&path).expect("loads"), d);
}

#[test]
fn a_category_the_demo_does_not_fit_builds_too() {
    let options = DatasetOptions {
        category: Category::ShortSleeveUpper,
        frames: 0..200,
        stride: 100,
        points: 1024,
        ..DatasetOptions::default()
    };
    let d = build_dataset(root(), &options, None).expect("a short-sleeve upper dataset builds");
    assert_eq!(d.frames, vec![0, 100]);
    for p in d.truth.iter().chain(&d.skinned) {
        check_oriented(p, 1024);
        assert!(p.count_colored(GARMENT_COLOR) > 100 && p.count_colored(SKIN_COLOR) > 100);
    }
}

/// The garment-colored points of a frame's samples.
fn garment_points(p: &OrientedPoints) -> Vec<Vec3> {
    p.points
        .iter()
        .zip(&p.colors)
        .filter(|(_, c)| **c == GARMENT_COLOR)
        .map(|(x, _)| x.cast::<f64>())
        .collect()
}

#[test]
fn a_simulated_truth_moves_with_the_body_stays_outside_it_and_is_not_skinning() {
    let options = DatasetOptions {
        frames: 1..61,
        stride: 12,
        points: 2048,
        blocks: 5,
        truth: Truth::Simulated,
        ..DatasetOptions::default()
    };
    assert_eq!(
        simulation_stride(12, 1.0 / 120.0),
        4,
        "30 fps for a 120 fps clip"
    );
    let d = build_dataset(root(), &options, None).expect("the simulated dataset builds");
    assert_eq!(d.frames, vec![1, 13, 25, 37, 49]);
    assert_eq!(d.options.truth, Truth::Simulated);
    let mut moved = 0.0;
    for k in 0..d.len() {
        let body = d.body_mesh(k).expect("the body is a mesh");
        let q = SurfaceQuery::new(&body).expect("queryable");
        let truth = garment_points(&d.truth[k]);
        let skinned = garment_points(&d.skinned[k]);
        assert!(truth.len() > 200 && skinned.len() > 200);
        // In the normalized frame, with the body: every simulated point is near the body (a
        // frame left in the world frame would be off by the root's motion, a metre or more) and
        // outside it (1 mm allowed: the samples lie on the triangles between the vertices).
        let signed: Vec<f64> = truth
            .iter()
            .map(|p| q.signed_distance(*p).expect("finite").signed_distance)
            .collect();
        let far = signed.iter().cloned().fold(0.0, f64::max);
        let deepest = signed.iter().cloned().fold(0.0, f64::min);
        let inside = signed.iter().filter(|&&s| s < -0.01).count();
        eprintln!(
            "frame {}: {} garment points, farthest {far:.3} dm, deepest {deepest:.4} dm, {inside} deeper than 1 mm",
            d.frames[k],
            truth.len()
        );
        assert!(
            far < 2.5,
            "frame {}: a point {far} dm from the body",
            d.frames[k]
        );
        // The pinned waist follows skinning, which sinks it a few millimetres into the body.
        assert!(
            deepest > -0.1,
            "frame {}: a point {deepest} dm inside",
            d.frames[k]
        );
        assert!(
            inside * 100 <= truth.len(),
            "frame {}: {inside} points inside",
            d.frames[k]
        );
        // Not the skinned garment: its points' mean distance to the skinned ones.
        let mean = truth
            .iter()
            .map(|p| {
                skinned
                    .iter()
                    .map(|s| (p - s).norm())
                    .fold(f64::INFINITY, f64::min)
            })
            .sum::<f64>()
            / truth.len() as f64;
        moved += mean / d.len() as f64;
    }
    assert!(
        moved > 0.02,
        "the simulated garment is skinning ({moved} dm apart on average)"
    );
    // The options, truth included, go through the file.
    let dir = tempfile::tempdir().expect("a temporary folder");
    let path = dir.path().join("sim.safetensors");
    d.save(&path).expect("saves");
    assert_eq!(ScaleDataset::load(&path).expect("loads").options, d.options);
}

/// A dataset of another body (the tetrahedron of [`tiny_dataset`]) given to `darts scale eval`
/// and `darts scale train` is refused naming the dataset file and its tensor, not with a vertex
/// count of no file.
#[test]
fn a_dataset_of_another_body_is_refused_naming_the_file() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let path = dir.path().join("tetra_body.safetensors");
    tiny_dataset().save(&path).expect("the tiny dataset saves");
    let data = path.to_str().unwrap();
    let model = root().join("data/scale/skirt.safetensors");
    for args in [
        vec![
            "scale",
            "eval",
            "--data",
            data,
            "--weights",
            model.to_str().unwrap(),
        ],
        vec![
            "scale",
            "train",
            "--data",
            data,
            "--steps",
            "1",
            "-o",
            "m.safetensors",
        ],
    ] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_darts"))
            .args(&args)
            .current_dir(dir.path())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} succeeded");
        assert!(
            err.contains(&format!(
                "{data}: rest_body: the dataset's body has 4 vertices"
            )),
            "{args:?}: {err}"
        );
    }
    assert!(!dir.path().join("m.safetensors").exists());
}
