//! Training the feature-line regressor: the line losses inside candle's autograd carry the
//! `lines` module's analytic gradients (checked against it and against finite differences), a
//! few steps on a tiny seeded batch lower the loss, training is reproducible from its seed, a
//! resumed run continues exactly like an uninterrupted one, the circularity term is on only in
//! its epochs, and bad samples give typed errors.
//!
//! The tiny data: a loop (slot 0) and an open line (slot 3) in front of the camera; each sample
//! moves them by a translation in the image plane and shows a disc at the moved centre, red for
//! category 0 and green for category 1.
#![cfg(feature = "nets")]

use candle_core::{DType, Device, Tensor, Var};
use darts::camera::Camera;
use darts::lines::{chamfer, circularity_loss, edge_loss, ChamferOptions, FeatureLine, Reduction};
use darts::math::Vec3;
use darts::nets::regress::{
    evaluate, line_losses, train, BackboneConfig, LineTerm, RegressConfig, RegressError,
    RegressNet, RegressTrainOptions, StepLoss, TrainSample, WeightedTerm,
};
use darts::rng::SplitMix64;

const SIDE: usize = 32;

/// Two categories, four slots, a narrow backbone and one GResNet block in each of two CRBs.
fn tiny_config() -> RegressConfig {
    let backbone = BackboneConfig {
        widths: vec![8, 8, 16, 16],
        stem: 8,
        ..BackboneConfig::small()
    };
    RegressConfig {
        categories: 2,
        slots: 4,
        gres_blocks: 1,
        crbs: 2,
        height: SIDE,
        width: SIDE,
        hidden: 16,
        stm_hidden: 16,
        stm_channels: 8,
        backbone,
        ..RegressConfig::default()
    }
}

fn loop_line(n: usize, radius: f64, centre: Vec3) -> FeatureLine {
    let points = (0..n)
        .map(|i| {
            let t = i as f64 * std::f64::consts::TAU / n as f64;
            // A slightly irregular loop, in the plane z = centre.z, facing the camera.
            let r = radius * (1.0 + 0.1 * (3.0 * t).sin());
            centre + Vec3::new(r * t.cos(), r * t.sin(), 0.1 * r * (2.0 * t).cos())
        })
        .collect();
    FeatureLine::new("loop", points, true).unwrap()
}

fn open_line(centre: Vec3) -> FeatureLine {
    let points = (0..6)
        .map(|i| centre + Vec3::new(-0.25 + 0.1 * i as f64, -0.3, 0.0))
        .collect();
    FeatureLine::new("strap", points, false).unwrap()
}

fn template(centre: Vec3) -> Vec<(usize, FeatureLine)> {
    vec![(0, loop_line(10, 0.3, centre)), (3, open_line(centre))]
}

fn templates() -> Vec<Vec<(usize, FeatureLine)>> {
    vec![template(Vec3::zeros()), template(Vec3::new(0.0, 0.1, 0.0))]
}

/// A camera 2.5 in front of the origin looking at it, for `side` x `side` images.
fn camera(side: usize) -> Camera {
    Camera::look_at(
        Vec3::new(0.0, 0.0, -2.5),
        Vec3::zeros(),
        Vec3::new(0.0, 1.0, 0.0),
        1.2 * side as f64,
        1.2 * side as f64,
        side as u32,
        side as u32,
    )
    .unwrap()
}

/// An image `[3, side, side]` with a disc of `color` at pixel `(u, v)` on grey.
fn disc_image(side: usize, u: f64, v: f64, color: [f32; 3]) -> Tensor {
    let mut px = vec![0.5f32; 3 * side * side];
    let r = side as f64 / 5.0;
    for y in 0..side {
        for x in 0..side {
            if (x as f64 + 0.5 - u).hypot(y as f64 + 0.5 - v) < r {
                for (c, value) in color.iter().enumerate() {
                    px[(c * side + y) * side + x] = *value;
                }
            }
        }
    }
    Tensor::from_vec(px, (3, side, side), &Device::Cpu).unwrap()
}

/// `n` samples drawn from `seed`: category `i % 2`, the template moved by a random translation
/// the disc's position shows.
fn samples(n: usize, seed: u64) -> Vec<TrainSample> {
    let mut rng = SplitMix64::new(seed);
    let templates = templates();
    let cam = camera(SIDE);
    (0..n)
        .map(|i| {
            let category = i % 2;
            let t = Vec3::new(rng.range(-0.2, 0.2), rng.range(-0.2, 0.2), 0.0);
            let (u, v) = cam.project(t).unwrap_or((16.0, 16.0));
            let color = if category == 0 {
                [0.9, 0.1, 0.1]
            } else {
                [0.1, 0.9, 0.1]
            };
            let targets = templates[category]
                .iter()
                .map(|(slot, l)| {
                    let moved = l.points.iter().map(|p| p + t).collect();
                    (*slot, FeatureLine::new(&l.name, moved, l.closed).unwrap())
                })
                .collect();
            TrainSample {
                image: disc_image(SIDE, u, v, color),
                camera: cam.clone(),
                category,
                targets,
            }
        })
        .collect()
}

fn options() -> RegressTrainOptions {
    RegressTrainOptions {
        epochs: 100,
        max_steps: Some(4),
        batch: 3,
        learning_rate: 1e-3,
        seed: 7,
        checkpoint_every: 0,
        ..RegressTrainOptions::default()
    }
}

fn run(
    net: &mut RegressNet,
    data: &[TrainSample],
    options: &RegressTrainOptions,
    checkpoint: Option<&std::path::Path>,
) -> Result<Vec<StepLoss>, RegressError> {
    train(net, data, &templates(), options, checkpoint, &mut |_| {})
}

fn weights(net: &RegressNet) -> Vec<(String, Vec<f32>)> {
    net.params
        .tensors()
        .into_iter()
        .map(|(k, t)| (k, t.flatten_all().unwrap().to_vec1::<f32>().unwrap()))
        .collect()
}

fn to_vec3(v: &[f64]) -> Vec<Vec3> {
    v.chunks_exact(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect()
}

#[test]
fn the_custom_op_carries_the_lines_gradients_and_agrees_with_finite_differences() {
    let line = loop_line(9, 0.3, Vec3::new(0.05, -0.02, 0.1)).points;
    let target = loop_line(14, 0.25, Vec3::new(0.1, 0.05, 0.0)).points;
    let n = line.len();
    let flat: Vec<f64> = line.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    let weight = 0.7;
    let cases: Vec<(LineTerm, Vec<Vec3>)> = vec![
        (
            LineTerm::Chamfer(target.clone()),
            chamfer(&line, &target, &ChamferOptions::default())
                .unwrap()
                .grad_a,
        ),
        (
            LineTerm::Edge { closed: true },
            edge_loss(&line, true, Reduction::Mean).unwrap().grad,
        ),
        (LineTerm::Circularity, circularity_loss(&line).unwrap().grad),
    ];
    for (term, lines_grad) in cases {
        // Two batch items: the term is on item 1 only, so item 0 gets no gradient.
        let terms = [WeightedTerm {
            batch: 1,
            range: 0..n,
            term: term.clone(),
            weight,
        }];
        let both: Vec<f64> = flat.iter().map(|x| x + 1.0).chain(flat.clone()).collect();
        let points =
            Var::from_tensor(&Tensor::from_vec(both, (2, n, 3), &Device::Cpu).unwrap()).unwrap();
        let out = line_losses(points.as_tensor(), &terms).unwrap();
        let grads = out.loss.backward().unwrap();
        let g = grads.get(points.as_tensor()).unwrap();
        let g = g.to_dtype(DType::F64).unwrap();
        let g0 = g
            .get(0)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f64>()
            .unwrap();
        let g1 = to_vec3(
            &g.get(1)
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1::<f64>()
                .unwrap(),
        );
        assert!(
            g0.iter().all(|x| *x == 0.0),
            "{term:?}: item 0 has a gradient"
        );
        // The op's gradient is the lines module's, times the weight.
        for (a, b) in g1.iter().zip(&lines_grad) {
            assert!((a - b * weight).norm() <= 1e-12, "{term:?}: {a} vs {b}");
        }
        // ... and the derivative of the op's own value.
        let value = |p: &[f64]| {
            let both: Vec<f64> = flat
                .iter()
                .map(|x| x + 1.0)
                .chain(p.iter().copied())
                .collect();
            let t = Tensor::from_vec(both, (2, n, 3), &Device::Cpu).unwrap();
            let l = line_losses(&t, &terms).unwrap();
            l.loss.to_scalar::<f64>().unwrap()
        };
        let h = 1e-6;
        for k in 0..3 * n {
            let (mut plus, mut minus) = (flat.clone(), flat.clone());
            plus[k] += h;
            minus[k] -= h;
            let fd = (value(&plus) - value(&minus)) / (2.0 * h);
            let analytic = g1[k / 3][k % 3];
            assert!(
                (fd - analytic).abs() <= 1e-6 * (1.0 + analytic.abs()),
                "{term:?} coordinate {k}: finite difference {fd}, gradient {analytic}"
            );
        }
    }
}

#[test]
fn a_few_steps_on_a_tiny_batch_lower_the_loss() {
    let data = samples(6, 1);
    let mut net = RegressNet::new(tiny_config(), 3).unwrap();
    // The whole set every step and no random upsampling: the same objective every step.
    let options = RegressTrainOptions {
        max_steps: Some(15),
        batch: 6,
        circularity_epochs: 0,
        upsample_min: 1,
        upsample_max: 1,
        learning_rate: 3e-3,
        ..options()
    };
    let before = evaluate(&net, &data, &templates(), 1, 4).unwrap();
    let losses = run(&mut net, &data, &options, None).unwrap();
    assert_eq!(losses.len(), 15);
    let (first, last) = (losses[0].terms.total, losses[14].terms.total);
    assert!(last < 0.7 * first, "loss {first} -> {last}");
    let after = evaluate(&net, &data, &templates(), 1, 4).unwrap();
    assert_eq!(after.lines, 12);
    assert_eq!(after.categories.len(), 2);
    assert_eq!(after.categories.iter().map(|c| c.samples).sum::<usize>(), 6);
    // The untranslated template does not depend on the network.
    assert_eq!(before.template, after.template);
    assert!(
        after.prediction < before.prediction,
        "prediction chamfer {} -> {}",
        before.prediction,
        after.prediction
    );
}

#[test]
fn training_is_reproducible_from_the_seed() {
    let data = samples(8, 2);
    let losses = |seed: u64| {
        let mut net = RegressNet::new(tiny_config(), 5).unwrap();
        let l = run(
            &mut net,
            &data,
            &RegressTrainOptions { seed, ..options() },
            None,
        )
        .unwrap();
        (l, weights(&net))
    };
    let (a, wa) = losses(7);
    let (b, wb) = losses(7);
    assert_eq!(a, b);
    assert_eq!(wa, wb);
    let (c, _) = losses(8);
    assert_ne!(a, c, "another seed shuffles and upsamples differently");
}

#[test]
fn save_then_resume_continues_exactly_like_an_uninterrupted_run() {
    let data = samples(8, 3);
    let dir = std::env::temp_dir().join(format!("darts-rtrain-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("regress.safetensors");
    let six = RegressTrainOptions {
        max_steps: Some(6),
        checkpoint_every: 2,
        ..options()
    };
    let mut whole = RegressNet::new(tiny_config(), 9).unwrap();
    let all = run(&mut whole, &data, &six, None).unwrap();

    let mut first = RegressNet::new(tiny_config(), 9).unwrap();
    let three = RegressTrainOptions {
        max_steps: Some(3),
        ..six.clone()
    };
    let head = run(&mut first, &data, &three, Some(&path)).unwrap();
    assert!(path.is_file());
    assert!(dir.join("regress.safetensors.adam").is_file());
    // A network of other initial weights: everything comes from the checkpoint.
    let mut resumed = RegressNet::new(tiny_config(), 10).unwrap();
    let tail = run(&mut resumed, &data, &six, Some(&path)).unwrap();
    assert_eq!(head, all[..3]);
    assert_eq!(tail, all[3..]);
    assert_eq!(weights(&resumed), weights(&whole));

    // A checkpoint of another seed is refused.
    let other = RegressTrainOptions { seed: 99, ..six };
    let mut net = RegressNet::new(tiny_config(), 9).unwrap();
    let e = run(&mut net, &data, &other, Some(&path)).unwrap_err();
    assert!(matches!(e, RegressError::Train(_)), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_circularity_weight_is_applied_only_in_the_configured_epochs() {
    let data = samples(4, 4);
    let mut net = RegressNet::new(tiny_config(), 11).unwrap();
    // Two steps per epoch, circularity in epochs 0 and 1 of 0..3.
    let options = RegressTrainOptions {
        epochs: 3,
        max_steps: None,
        batch: 2,
        circularity_epochs: 2,
        ..options()
    };
    let losses = run(&mut net, &data, &options, None).unwrap();
    assert_eq!(losses.len(), 6);
    for l in &losses {
        assert_eq!(l.epoch, (l.step - 1) / 2);
        let w = options.weights;
        if l.epoch < 2 {
            assert_eq!(l.w_circ, 1.0);
            assert!(l.terms.circularity > 0.0, "{l:?}");
        } else {
            assert_eq!(l.w_circ, 0.0);
            assert_eq!(l.terms.circularity, 0.0, "{l:?}");
        }
        // The total is Eq. 5 plus the classifier's cross-entropy.
        let t = &l.terms;
        let expected = w.w_ce * (t.chamfer + w.lambda_edge * t.edge)
            + l.w_circ * t.circularity
            + w.w_class * t.classification;
        assert!(
            (t.total - expected).abs() <= 1e-4 * expected.abs(),
            "{t:?} vs {expected}"
        );
    }
}

#[test]
fn bad_samples_give_typed_errors() {
    let net_config = tiny_config();
    let mut net = RegressNet::new(net_config, 1).unwrap();
    let good = samples(2, 5);

    // No sample.
    let e = run(&mut net, &[], &options(), None).unwrap_err();
    assert!(matches!(e, RegressError::NoSamples), "{e}");
    let e = evaluate(&net, &[], &templates(), 1, 4).unwrap_err();
    assert!(matches!(e, RegressError::NoSamples), "{e}");

    // A category without template lines.
    let mut only_first = templates();
    only_first[1].clear();
    let e = train(&mut net, &good, &only_first, &options(), None, &mut |_| {}).unwrap_err();
    assert!(
        matches!(
            e,
            RegressError::NoTemplate {
                sample: 1,
                category: 1
            }
        ),
        "{e}"
    );
    // A category beyond the classifier.
    let mut far = good.clone();
    far[0].category = 5;
    let e = run(&mut net, &far, &options(), None).unwrap_err();
    assert!(
        matches!(
            e,
            RegressError::NoTemplate {
                sample: 0,
                category: 5
            }
        ),
        "{e}"
    );

    // A NaN in an image.
    let mut nan = good.clone();
    let mut px = vec![0.5f32; 3 * SIDE * SIDE];
    px[17] = f32::NAN;
    nan[1].image = Tensor::from_vec(px, (3, SIDE, SIDE), &Device::Cpu).unwrap();
    let e = run(&mut net, &nan, &options(), None).unwrap_err();
    assert!(
        matches!(&e, RegressError::Sample { sample: 1, why } if why.contains("NaN")),
        "{e}"
    );

    // An image of another size, a missing ground-truth line, bad options.
    let mut small = good.clone();
    small[0].image = disc_image(16, 8.0, 8.0, [1.0, 0.0, 0.0]);
    let e = run(&mut net, &small, &options(), None).unwrap_err();
    assert!(matches!(e, RegressError::Sample { sample: 0, .. }), "{e}");
    let mut missing = good.clone();
    missing[0].targets.pop();
    let e = run(&mut net, &missing, &options(), None).unwrap_err();
    assert!(matches!(e, RegressError::Sample { sample: 0, .. }), "{e}");
    let zero = RegressTrainOptions {
        batch: 0,
        ..options()
    };
    let e = run(&mut net, &good, &zero, None).unwrap_err();
    assert!(matches!(e, RegressError::Train(_)), "{e}");
}

/// Training throughput of the small default network (128x128, batch 8) with a template of the
/// size of the short-sleeve upper's lines (42, 20, 20 and 46 points). Run with
/// `cargo test --release --test regress_train -- --ignored --nocapture`.
#[test]
#[ignore = "reason: prints a timing, asserts nothing; run with --ignored"]
fn throughput_of_the_default_network() {
    let config = RegressConfig::default();
    let side = config.height;
    let cam = camera(side);
    let lines: Vec<(usize, FeatureLine)> = [
        (0, 42, 0.15, 0.4),
        (1, 20, 0.08, 0.2),
        (2, 20, 0.08, 0.1),
        (3, 46, 0.3, -0.3),
    ]
    .iter()
    .map(|&(slot, n, r, y)| (slot, loop_line(n, r, Vec3::new(0.0, y, 0.0))))
    .collect();
    let mut rng = SplitMix64::new(1);
    let data: Vec<TrainSample> = (0..16)
        .map(|_| {
            let t = Vec3::new(rng.range(-0.1, 0.1), rng.range(-0.1, 0.1), 0.0);
            TrainSample {
                image: disc_image(side, 64.0, 64.0, [0.8, 0.2, 0.2]),
                camera: cam.clone(),
                category: 0,
                targets: lines
                    .iter()
                    .map(|(s, l)| {
                        let moved = l.points.iter().map(|p| p + t).collect();
                        (*s, FeatureLine::new(&l.name, moved, true).unwrap())
                    })
                    .collect(),
            }
        })
        .collect();
    let mut net = RegressNet::new(config, 1).unwrap();
    // Where the time goes: one forward pass of a batch of 8 in training mode, and its backward.
    let images = Tensor::stack(&data[..8].iter().map(|s| &s.image).collect::<Vec<_>>(), 0).unwrap();
    let cams = vec![cam.clone(); 8];
    let graph_lines: Vec<(usize, FeatureLine)> =
        lines.iter().map(|(s, l)| (*s, l.upsample(13))).collect();
    let refs: Vec<(usize, &FeatureLine)> = graph_lines.iter().map(|(s, l)| (*s, l)).collect();
    let graph = darts::nets::regress::TemplateLines::new(&refs, net.config.slots).unwrap();
    let t = std::time::Instant::now();
    let out = net.forward(&images, &cams, &graph, true).unwrap();
    let forward = t.elapsed().as_secs_f64();
    let t = std::time::Instant::now();
    let sum = (out.prediction().sum_all().unwrap() + out.logits.sum_all().unwrap()).unwrap();
    sum.backward().unwrap();
    eprintln!(
        "{} line vertices: forward {forward:.2} s, backward {:.2} s",
        graph.n_vertices(),
        t.elapsed().as_secs_f64()
    );
    let steps = 4;
    let options = RegressTrainOptions {
        max_steps: Some(steps),
        batch: 8,
        ..RegressTrainOptions::default()
    };
    let start = std::time::Instant::now();
    train(&mut net, &data, &[lines], &options, None, &mut |l| {
        eprintln!("step {} loss {:.4}", l.step, l.terms.total)
    })
    .unwrap();
    let s = start.elapsed().as_secs_f64();
    eprintln!(
        "{} images in {s:.2} s: {:.2} images/s",
        steps * 8,
        (steps * 8) as f64 / s
    );
}
