//! The feature-line regressor's layers and checkpoints: output shapes of the small default and
//! of ResNet-50's layout, identical predictions after save and load, the zero-initialized STMs
//! leaving the template lines where they are, pooling differentiable in the vertex positions,
//! and typed errors (never a panic) for bad images, cameras, lines and weights.
#![cfg(feature = "nets")]

use std::collections::HashMap;
use std::path::PathBuf;

use candle_core::{Device, Tensor, Var};
use darts::camera::Camera;
use darts::lines::FeatureLine;
use darts::math::Vec3;
use darts::nets::regress::{
    pool_features, BackboneConfig, CameraBatch, RegressConfig, RegressError, RegressNet,
    TemplateLines,
};
use darts::nets::NetsError;

/// A small configuration that runs quickly in tests.
fn tiny() -> RegressConfig {
    RegressConfig {
        height: 64,
        width: 64,
        backbone: BackboneConfig {
            widths: vec![8, 8, 16, 16],
            stem: 8,
            ..BackboneConfig::small()
        },
        stm_channels: 8,
        stm_hidden: 16,
        hidden: 16,
        gres_blocks: 2,
        crbs: 2,
        ..RegressConfig::default()
    }
}

fn circle(name: &str, n: usize, radius: f64, y: f64, closed: bool) -> FeatureLine {
    let points = (0..n)
        .map(|i| {
            let t = i as f64 * std::f64::consts::TAU / n as f64;
            Vec3::new(radius * t.cos(), y, radius * t.sin())
        })
        .collect();
    FeatureLine::new(name, points, closed).unwrap()
}

fn template_lines(slots: usize) -> TemplateLines {
    let (hem, neck, strap) = (
        circle("hem", 24, 0.4, -0.3, true),
        circle("neck", 12, 0.15, 0.4, true),
        circle("strap", 9, 0.2, 0.1, false),
    );
    TemplateLines::new(&[(0, &hem), (4, &neck), (12, &strap)], slots).unwrap()
}

fn camera(size: (u32, u32), eye: [f64; 3]) -> Camera {
    Camera::look_at(
        Vec3::from(eye),
        Vec3::zeros(),
        Vec3::new(0.0, 1.0, 0.0),
        1.2 * size.0 as f64,
        1.2 * size.0 as f64,
        size.0,
        size.1,
    )
    .unwrap()
}

fn images(b: usize, c: usize, h: usize, w: usize) -> Tensor {
    Tensor::rand(0f32, 1f32, (b, c, h, w), &Device::Cpu).unwrap()
}

fn cameras(config: &RegressConfig, b: usize) -> Vec<Camera> {
    let size = (config.width as u32, config.height as u32);
    (0..b)
        .map(|i| camera(size, [0.3 * i as f64, 0.5, -2.5]))
        .collect()
}

fn values(t: &Tensor) -> Vec<f32> {
    t.flatten_all().unwrap().to_vec1::<f32>().unwrap()
}

fn temp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("darts-regress-{}-{name}", std::process::id()))
}

#[test]
fn the_small_default_gives_multi_scale_maps_logits_and_moved_lines() {
    let config = RegressConfig::default();
    let net = RegressNet::new(config.clone(), 1).unwrap();
    let lines = template_lines(config.slots);
    let n = lines.n_vertices();
    assert_eq!(n, 24 + 12 + 9);
    let out = net
        .forward(&images(2, 3, 128, 128), &cameras(&config, 2), &lines, false)
        .unwrap();
    let dims: Vec<Vec<usize>> = out.features.iter().map(|f| f.dims().to_vec()).collect();
    assert_eq!(
        dims,
        vec![
            vec![2, 16, 64, 64],
            vec![2, 32, 32, 32],
            vec![2, 64, 16, 16],
            vec![2, 128, 8, 8]
        ]
    );
    assert_eq!(out.logits.dims(), [2, 9]);
    assert_eq!(out.line_translations.dims(), [2, 3, 3]);
    assert_eq!(out.stm.dims(), [2, n, 3]);
    assert_eq!(out.blocks.len(), 3);
    for b in &out.blocks {
        assert_eq!(b.dims(), [2, n, 3]);
    }
    assert_eq!(config.pooled_width(), 3 + 16 + 32 + 64 + 128);
    let total = net.params.count("");
    println!("small default: {total} trainable parameters");
}

#[test]
fn resnet50_layout_has_its_channels_strides_and_parameter_count() {
    // ResNet-50's layout on a 64x64 image (the seed's is 224x224; the layers are the same).
    let config = RegressConfig {
        height: 64,
        width: 64,
        crbs: 1,
        gres_blocks: 1,
        ..RegressConfig::seed()
    };
    let net = RegressNet::new(config.clone(), 2).unwrap();
    // torchvision's resnet50 without its fc layer: 25,557,032 - 2,049,000 parameters.
    assert_eq!(net.params.count("backbone."), 23_508_032);
    let lines = template_lines(config.slots);
    let out = net
        .forward(&images(1, 3, 64, 64), &cameras(&config, 1), &lines, false)
        .unwrap();
    let dims: Vec<Vec<usize>> = out.features.iter().map(|f| f.dims().to_vec()).collect();
    assert_eq!(
        dims,
        vec![
            vec![1, 256, 16, 16],
            vec![1, 512, 8, 8],
            vec![1, 1024, 4, 4],
            vec![1, 2048, 2, 2]
        ]
    );
    assert_eq!(out.logits.dims(), [1, 9]);
    assert_eq!(out.prediction().dims(), [1, lines.n_vertices(), 3]);
    assert_eq!(config.pooled_width(), 3 + 3840);
}

#[test]
fn at_initialization_the_stms_leave_the_template_lines_unchanged() {
    for gcn_stm in [true, false] {
        let config = RegressConfig { gcn_stm, ..tiny() };
        let net = RegressNet::new(config.clone(), 3).unwrap();
        let lines = template_lines(config.slots);
        let out = net
            .forward(&images(2, 3, 64, 64), &cameras(&config, 2), &lines, true)
            .unwrap();
        let template = values(&lines.points);
        assert!(values(&out.line_translations).iter().all(|&t| t == 0.0));
        for (what, t) in
            std::iter::once(("STM", &out.stm)).chain(out.blocks.iter().map(|b| ("block", b)))
        {
            let v = values(t);
            for b in 0..2 {
                assert_eq!(
                    &v[b * template.len()..(b + 1) * template.len()],
                    template.as_slice(),
                    "{what} moved the template (gcn_stm {gcn_stm})"
                );
            }
        }
    }
}

#[test]
fn save_then_load_gives_identical_predictions() {
    let config = tiny();
    let net = RegressNet::new(config.clone(), 4).unwrap();
    // Move the zero-initialized layers so the prediction depends on every tensor.
    for (name, var, _) in net.params.iter() {
        if name.ends_with("fc2.weight") || name.ends_with("fc3.weight") {
            var.set(&(var.as_tensor().ones_like().unwrap() * 0.01).unwrap())
                .unwrap();
        }
    }
    let path = temp("saved.safetensors");
    net.save(&path, HashMap::new()).unwrap();
    let back = RegressNet::load_expecting(&path, &config).unwrap();
    std::fs::remove_file(&path).ok();
    assert_eq!(back.config, config);
    let (x, cams, lines) = (
        images(2, 3, 64, 64),
        cameras(&config, 2),
        template_lines(config.slots),
    );
    let a = net.forward(&x, &cams, &lines, false).unwrap();
    let b = back.forward(&x, &cams, &lines, false).unwrap();
    assert_eq!(values(&a.logits), values(&b.logits));
    assert_eq!(values(a.prediction()), values(b.prediction()));
    assert_ne!(
        values(a.prediction()),
        values(
            &lines
                .points
                .unsqueeze(0)
                .unwrap()
                .repeat((2, 1, 1))
                .unwrap()
        )
    );
}

#[test]
fn pooling_is_differentiable_in_the_vertex_positions() {
    let config = tiny();
    let cams = CameraBatch::new(&cameras(&config, 1), 1, (64, 64)).unwrap();
    let maps = vec![
        Tensor::rand(0f32, 1f32, (1, 4, 32, 32), &Device::Cpu).unwrap(),
        Tensor::rand(0f32, 1f32, (1, 3, 16, 16), &Device::Cpu).unwrap(),
    ];
    let lines = template_lines(config.slots);
    let p = Var::from_tensor(&lines.points.unsqueeze(0).unwrap()).unwrap();
    let loss = |t: &Tensor| pool_features(t, &cams, &maps).unwrap().sum_all().unwrap();
    let grads = loss(p.as_tensor()).backward().unwrap();
    let g = values(grads.get(p.as_tensor()).unwrap());
    // Central differences on a few coordinates (f32: steps of 1e-3 world units, ~0.1 pixel).
    let base = values(p.as_tensor());
    let h = 1e-3f32;
    let mut checked = 0;
    for i in [0, 4, 40, 77, 100, 130] {
        let shifted = |d: f32| {
            let mut v = base.clone();
            v[i] += d;
            let t = Tensor::from_vec(v, p.dims(), &Device::Cpu).unwrap();
            loss(&t).to_scalar::<f32>().unwrap()
        };
        let fd = (shifted(h) - shifted(-h)) / (2.0 * h);
        assert!(
            (fd - g[i]).abs() <= 2e-2 * (1.0 + fd.abs()),
            "coordinate {i}: gradient {} vs finite difference {fd}",
            g[i]
        );
        checked += 1;
    }
    assert_eq!(checked, 6);
    assert!(
        g.iter().any(|&x| x.abs() > 1e-3),
        "no gradient reached the positions"
    );
}

#[test]
fn bad_images_cameras_and_lines_are_typed_errors() {
    let config = tiny();
    let net = RegressNet::new(config.clone(), 5).unwrap();
    let lines = template_lines(config.slots);
    let cams = cameras(&config, 1);
    for x in [
        images(1, 3, 32, 64),
        images(1, 4, 64, 64),
        images(1, 1, 64, 64),
    ] {
        let e = net.forward(&x, &cams, &lines, false).err().unwrap();
        assert!(matches!(e, RegressError::Image { .. }), "{e}");
        assert!(e.to_string().contains("[B, 3, 64, 64]"), "{e}");
    }
    let flat = Tensor::zeros((3, 64, 64), candle_core::DType::F32, &Device::Cpu).unwrap();
    assert!(matches!(
        net.forward(&flat, &cams, &lines, false),
        Err(RegressError::Image { .. })
    ));
    let x = images(1, 3, 64, 64);
    let e = net.forward(&x, &[], &lines, false).err().unwrap();
    assert!(
        matches!(
            e,
            RegressError::CameraCount {
                images: 1,
                cameras: 0
            }
        ),
        "{e}"
    );
    let other = vec![camera((128, 128), [0.0, 0.5, -2.5])];
    let e = net.forward(&x, &other, &lines, false).err().unwrap();
    assert!(matches!(e, RegressError::Camera { index: 0, .. }), "{e}");
    assert!(e.to_string().contains("128x128"), "{e}");
    // An invalid camera is refused when it is read, as a typed error the regressor carries.
    let bad = r#"{"fx": -1, "fy": 10, "cx": 32, "cy": 32, "width": 64, "height": 64,
        "world_to_camera": [[1,0,0,0],[0,1,0,0],[0,0,1,3]]}"#;
    let e: RegressError = Camera::from_json_str(bad, std::path::Path::new("cam.json"))
        .unwrap_err()
        .into();
    assert!(matches!(e, RegressError::CameraFile(_)), "{e}");

    let hem = circle("hem", 8, 0.3, 0.0, true);
    for (slot, what) in [(13, "not in 0..13"), (99, "not in 0..13")] {
        let e = TemplateLines::new(&[(slot, &hem)], config.slots).unwrap_err();
        assert!(
            matches!(&e, RegressError::Lines(m) if m.contains(what)),
            "{e}"
        );
    }
    let e = TemplateLines::new(&[(1, &hem), (1, &hem)], config.slots).unwrap_err();
    assert!(e.to_string().contains("twice"), "{e}");
    assert!(matches!(
        TemplateLines::new(&[], 13),
        Err(RegressError::Lines(_))
    ));
    let mut broken = hem.clone();
    broken.points[2].x = f64::NAN;
    assert!(matches!(
        TemplateLines::new(&[(0, &broken)], 13),
        Err(RegressError::Lines(_))
    ));
    // A network with fewer slots than the lines name.
    let few = RegressNet::new(RegressConfig { slots: 2, ..tiny() }, 0).unwrap();
    let e = few.forward(&x, &cams, &lines, false).err().unwrap();
    assert!(matches!(e, RegressError::Lines(_)), "{e}");
    // Configurations out of range.
    for bad in [
        RegressConfig {
            height: 60,
            ..tiny()
        },
        RegressConfig { crbs: 0, ..tiny() },
        RegressConfig {
            backbone: BackboneConfig {
                depths: vec![1],
                ..BackboneConfig::small()
            },
            ..tiny()
        },
    ] {
        assert!(matches!(
            RegressNet::new(bad, 0),
            Err(RegressError::Config(_))
        ));
    }
}

#[test]
fn weights_for_another_configuration_are_a_typed_error() {
    let config = tiny();
    let net = RegressNet::new(config.clone(), 6).unwrap();
    let path = temp("other.safetensors");
    net.save(&path, HashMap::new()).unwrap();
    let want = RegressConfig {
        hidden: 32,
        ..tiny()
    };
    let e = RegressNet::load_expecting(&path, &want).err().unwrap();
    assert!(matches!(e, RegressError::ConfigMismatch { .. }), "{e}");
    assert!(
        e.to_string().contains("\"hidden\":16") && e.to_string().contains("\"hidden\":32"),
        "{e}"
    );

    // A header that claims another configuration than its tensors: the tensor is named.
    let (tensors, mut meta) = darts::nets::shared::load_safetensors(&path).unwrap();
    meta.insert(
        darts::nets::regress::CONFIG_KEY.into(),
        serde_json::to_string(&want).unwrap(),
    );
    let sorted = tensors.into_iter().collect();
    darts::nets::shared::save_safetensors(&path, &sorted, meta).unwrap();
    let e = RegressNet::load(&path).err().unwrap();
    assert!(
        matches!(&e, RegressError::Nets(NetsError::KeyShape { key, .. }) if key.starts_with("crb.")),
        "{e}"
    );

    // Weights without a regressor configuration (e.g. another network's).
    darts::nets::shared::save_safetensors(&path, &sorted_of(&net), HashMap::new()).unwrap();
    let e = RegressNet::load(&path).err().unwrap();
    assert!(matches!(e, RegressError::NotRegressWeights { .. }), "{e}");
    let mut meta = HashMap::new();
    meta.insert(
        darts::nets::regress::CONFIG_KEY.to_string(),
        "{\"height\": 1".to_string(),
    );
    darts::nets::shared::save_safetensors(&path, &sorted_of(&net), meta).unwrap();
    assert!(matches!(
        RegressNet::load(&path),
        Err(RegressError::NotRegressWeights { .. })
    ));
    std::fs::remove_file(&path).ok();
    assert!(matches!(
        RegressNet::load(std::path::Path::new("/nonexistent/w.safetensors")),
        Err(RegressError::Nets(NetsError::File(_)))
    ));
}

fn sorted_of(net: &RegressNet) -> std::collections::BTreeMap<String, Tensor> {
    net.params.tensors()
}

#[test]
#[ignore = "reason: prints a timing, asserts nothing; run with --ignored"]
fn forward_time_of_one_128_image_with_the_small_backbone() {
    let config = RegressConfig::default();
    let net = RegressNet::new(config.clone(), 7).unwrap();
    let (x, cams) = (images(1, 3, 128, 128), cameras(&config, 1));
    // The test lines, and four loops of 400 vertices (a template's lines upsampled by ~13).
    let loops: Vec<FeatureLine> = (0..4)
        .map(|k| {
            circle(
                "loop",
                400,
                0.2 + 0.05 * k as f64,
                0.1 * k as f64 - 0.2,
                true,
            )
        })
        .collect();
    let dense: Vec<(usize, &FeatureLine)> = loops.iter().enumerate().collect();
    for lines in [
        template_lines(config.slots),
        TemplateLines::new(&dense, config.slots).unwrap(),
    ] {
        net.forward(&x, &cams, &lines, false).unwrap();
        let runs = 5;
        let t = std::time::Instant::now();
        for _ in 0..runs {
            net.forward(&x, &cams, &lines, false).unwrap();
        }
        let ms = t.elapsed().as_secs_f64() * 1e3 / runs as f64;
        println!(
            "forward of one 128x128 image, small backbone, {} vertices: {ms:.1} ms",
            lines.n_vertices()
        );
    }
}

#[test]
fn a_weights_file_whose_configuration_outgrows_its_tensors_is_refused_before_allocating() {
    // The header asks for a network of about 68 billion parameters; the file holds one tensor.
    let huge = RegressConfig {
        hidden: 4096,
        stm_hidden: 4096,
        gres_blocks: 32,
        crbs: 16,
        ..RegressConfig::default()
    };
    // Every size is within its own range, but the whole is refused from its parameter estimate,
    // before anything is allocated.
    match huge.check() {
        Err(RegressError::Config(m)) => assert!(m.contains("parameters, more than"), "{m}"),
        other => panic!("expected a refusal of the parameter count, got {other:?}"),
    }
    let mut tensors = std::collections::BTreeMap::new();
    tensors.insert(
        "classifier.bias".to_string(),
        candle_core::Tensor::zeros(9, candle_core::DType::F32, &candle_core::Device::Cpu).unwrap(),
    );
    let mut meta = std::collections::HashMap::new();
    meta.insert(
        darts::nets::regress::CONFIG_KEY.to_string(),
        serde_json::to_string(&huge).unwrap(),
    );
    let bytes = darts::nets::shared::safetensors_bytes(&tensors, meta).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.safetensors");
    std::fs::write(&path, bytes).unwrap();
    // Refused before the network is allocated: its configuration is checked first.
    match RegressNet::load(&path) {
        Err(e @ RegressError::Config(_)) => {
            assert!(e.to_string().contains("parameters, more than"), "{e}");
        }
        Err(e) => panic!("another error: {e}"),
        Ok(_) => panic!("a 68-billion-parameter network was built"),
    }
}
