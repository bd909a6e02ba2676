//! The shipped SCALE model as its users meet it: on held-out frames of the clip (the dataset's
//! test blocks, never trained on), rebuilt here the way `darts scale data` builds them, its
//! prediction is nearer the clothed body than the undressed body is, on both of the papers'
//! measures.
#![cfg(feature = "nets")]

mod common;

use std::path::Path;

use darts::nets::scale::infer::{BodyFiles, ScaleBody};
use darts::nets::scale::{build_dataset, DatasetOptions};
use darts::nets::scale::{evaluate, Sampling, ScaleModel};
use darts::nets::shared::Split;
use darts::template::Category;

#[test]
fn the_shipped_skirt_model_beats_the_undressed_body_on_held_out_frames() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let body = ScaleBody::load(&BodyFiles::bundled(root)).expect("bundled body");
    let model = ScaleModel::load(&root.join("data/scale/skirt.safetensors"), &body.layout)
        .expect("shipped model");
    // Frames 552, 684 and 816: the first test block (552-816) of `darts scale data`'s split,
    // sampled as it samples them (8,192 points, the default dataset options otherwise).
    let options = DatasetOptions {
        category: Category::Skirt,
        frames: 552..817,
        stride: 132,
        points: 8192,
        ..DatasetOptions::default()
    };
    let mut data = build_dataset(root, &options, None).expect("the held-out frames build");
    assert_eq!(data.frames, vec![552, 684, 816]);
    data.split = vec![Split::Test; 3];
    // The official 4 x 4 grid per patch on both measures, and the same count spread by patch
    // area (S1.5) on Chamfer: this model's leg patches stretch 20-30 cm over the skirt, and its
    // points between the trained samples of those patches are no smooth sheet, so their normals
    // are not yet the body's equal there (see the README).
    let k = model.raster.n_patches();
    let [grid, adaptive] = [Sampling::Grid(4), Sampling::Adaptive(16 * k)].map(|sampling| {
        let t = evaluate(&model, &data, 0, sampling, 1).unwrap();
        eprintln!("{sampling:?}\n{}", t.markdown());
        assert!(
            t.scale.chamfer < t.body.chamfer,
            "{sampling:?}: Chamfer {:e} vs the body's {:e}",
            t.scale.chamfer,
            t.body.chamfer
        );
        t
    });
    assert!(
        grid.scale.normal < grid.body.normal,
        "normal difference {} vs the body's {}",
        grid.scale.normal,
        grid.body.normal
    );
    assert_eq!(
        adaptive.body.chamfer, grid.body.chamfer,
        "one body baseline"
    );
}

#[test]
fn the_readme_picture_of_the_shipped_model_is_its_current_prediction() {
    // The command of `scripts/docs_pictures.sh` that draws `docs/scale_points.png`: frame 600,
    // a test frame of the skirt's dataset.
    let dir = tempfile::tempdir().unwrap();
    let (ply, png) = (dir.path().join("points.ply"), dir.path().join("points.png"));
    let weights = "data/scale/skirt.safetensors";
    let (ok, stderr) = common::darts_cli(common::cli_args![
        "scale",
        "infer",
        "--weights",
        weights,
        "--pose",
        "600",
        "-o",
        ply,
        "--png",
        png
    ]);
    assert!(ok, "{stderr}");
    let share = common::differing_share(&png, &common::repo("docs/scale_points.png"));
    assert!(
        share < 0.01,
        "docs/scale_points.png is stale ({:.2}% of its pixels differ): run scripts/docs_pictures.sh",
        100.0 * share
    );
}
