//! Parity of darts' feature-line regressor with PyTorch 2.15 (`tests/oracle/regress_oracle.py`,
//! rerun by CI): with the same seeded weights (darts' weights files written by PyTorch), the graph
//! convolution, GResNet block, both STMs, projection and feature pooling, and a whole forward pass
//! of two networks (basic-block ResNet with GCN-guided STMs, bottleneck ResNet with max pool and
//! a graph-convolution head) agree with PyTorch's float64 reference to `1e-5`, relative to the
//! largest magnitude of the reference tensor.
#![cfg(feature = "nets")]

mod common;

use std::collections::HashMap;
use std::path::PathBuf;

use candle_core::Tensor;
use common::relative;
use darts::camera::Camera;
use darts::lines::FeatureLine;
use darts::math::Vec3;
use darts::nets::regress::{pool_features, CameraBatch, RegressNet, TemplateLines, VertexHead};
use darts::nets::shared::load_safetensors;

const TOLERANCE: f64 = 1e-5;

fn dir() -> PathBuf {
    common::fixture_dir("regress")
}

fn tensors(name: &str) -> HashMap<String, Tensor> {
    load_safetensors(&dir().join(name))
        .unwrap_or_else(|e| panic!("{e} (run tests/oracle/regress_oracle.py)"))
        .0
}

fn get<'a>(map: &'a HashMap<String, Tensor>, key: &str) -> &'a Tensor {
    map.get(key)
        .unwrap_or_else(|| panic!("fixture lacks {key}"))
}

fn json(name: &str) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir().join(name)).unwrap()).unwrap()
}

fn net(name: &str) -> RegressNet {
    RegressNet::load(&dir().join(format!("{name}.safetensors"))).unwrap()
}

fn lines(slots: usize) -> TemplateLines {
    let lines: Vec<(usize, FeatureLine)> = json("lines.json")
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let points = l["points"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| {
                    let c: Vec<f64> = serde_json::from_value(p.clone()).unwrap();
                    Vec3::new(c[0], c[1], c[2])
                })
                .collect();
            let closed = l["closed"].as_bool().unwrap();
            let slot = l["slot"].as_u64().unwrap() as usize;
            (
                slot,
                FeatureLine::new(format!("line {i}"), points, closed).unwrap(),
            )
        })
        .collect();
    let refs: Vec<(usize, &FeatureLine)> = lines.iter().map(|(s, l)| (*s, l)).collect();
    TemplateLines::new(&refs, slots).unwrap()
}

fn cameras() -> Vec<Camera> {
    serde_json::from_value(json("cameras.json")).unwrap()
}

fn check(what: &str, got: &Tensor, want: &Tensor) {
    let e = relative(got, want);
    println!("{what}: {e:.1e} relative");
    assert!(e < TOLERANCE, "{what} differs by {e:e} relative");
}

#[test]
fn graph_convolution_and_gresblock_match_pytorch() {
    let net = net("basic");
    let (x, out) = (
        tensors("inputs.safetensors"),
        tensors("outputs.safetensors"),
    );
    let lines = lines(net.config.slots);
    let hidden = get(&x, "hidden");
    let crb = &net.crbs[0];
    let g = crb.blocks[0].conv1.forward(hidden, &lines).unwrap();
    check("GConv", &g, get(&out, "gconv"));
    let r = crb.blocks[0].forward(hidden, &lines).unwrap();
    check("GResBlock", &r, get(&out, "gresblock"));
}

#[test]
fn spatial_transformers_match_pytorch() {
    let net = net("basic");
    let (x, out) = (
        tensors("inputs.safetensors"),
        tensors("outputs.safetensors"),
    );
    let t = net.stms[3].forward(get(&x, "deep")).unwrap();
    check("image-guided STM", &t, get(&out, "image_stm"));
    let VertexHead::Stm(stms) = &net.crbs[0].head else {
        panic!("the basic network has GCN-guided STMs")
    };
    let t = stms[2].forward(get(&x, "hidden")).unwrap();
    check("GCN-guided STM", &t, get(&out, "gcn_stm"));
}

#[test]
fn projection_and_feature_pooling_match_pytorch() {
    let (x, out) = (
        tensors("inputs.safetensors"),
        tensors("outputs.safetensors"),
    );
    let points = get(&x, "points");
    let cams = CameraBatch::new(&cameras(), 2, (48, 64)).unwrap();
    let uv = cams.project(points).unwrap();
    check("projection", &uv, get(&out, "uv"));
    // Some vertices fall outside the image (zero features there), most inside.
    let flat = uv.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    let outside = flat
        .chunks(2)
        .filter(|p| !(-0.5..63.5).contains(&p[0]) || !(-0.5..47.5).contains(&p[1]))
        .count();
    assert!(
        outside > 0 && outside < flat.len() / 4,
        "{outside} vertices outside"
    );
    let maps: Vec<Tensor> = (0..3)
        .map(|i| get(&x, &format!("map.{i}")).clone())
        .collect();
    let z = pool_features(points, &cams, &maps).unwrap();
    check("pooled features", &z, get(&out, "pool"));
}

#[test]
fn whole_forward_passes_match_pytorch() {
    let (x, out) = (
        tensors("inputs.safetensors"),
        tensors("outputs.safetensors"),
    );
    for name in ["basic", "bottleneck"] {
        let net = net(name);
        let lines = lines(net.config.slots);
        let r = net
            .forward(get(&x, "images"), &cameras(), &lines, false)
            .unwrap();
        for (i, f) in r.features.iter().enumerate() {
            check(
                &format!("{name} feature map {i}"),
                f,
                get(&out, &format!("{name}.features.{i}")),
            );
        }
        check(
            &format!("{name} logits"),
            &r.logits,
            get(&out, &format!("{name}.logits")),
        );
        check(
            &format!("{name} line translations"),
            &r.line_translations,
            get(&out, &format!("{name}.line_translations")),
        );
        check(
            &format!("{name} STM output"),
            &r.stm,
            get(&out, &format!("{name}.stm")),
        );
        assert_eq!(r.blocks.len(), net.config.crbs);
        for (k, b) in r.blocks.iter().enumerate() {
            check(
                &format!("{name} block {k}"),
                b,
                get(&out, &format!("{name}.block.{k}")),
            );
        }
    }
}

/// Gradients are compared at `1e-4` relative, as SCALE's.
const GRADIENT_TOLERANCE: f64 = 1e-4;

#[test]
fn gradients_of_pooling_and_of_a_whole_forward_pass_match_pytorch() {
    let (x, out) = (
        tensors("inputs.safetensors"),
        tensors("outputs.safetensors"),
    );
    let cams = CameraBatch::new(&cameras(), 2, (48, 64)).unwrap();
    let maps: Vec<Tensor> = (0..3)
        .map(|i| get(&x, &format!("map.{i}")).clone())
        .collect();
    let points = candle_core::Var::from_tensor(get(&x, "points")).unwrap();
    let loss = pool_features(points.as_tensor(), &cams, &maps)
        .unwrap()
        .mul(get(&x, "pool_weights"))
        .unwrap()
        .sum_all()
        .unwrap();
    let g = loss.backward().unwrap();
    let e = relative(g.get(points.as_tensor()).unwrap(), get(&out, "pool_grad"));
    assert!(e < GRADIENT_TOLERANCE, "pooling gradient differs by {e:e}");
    let pool_e = e;

    let net = net("basic");
    let lines = lines(net.config.slots);
    let r = net
        .forward(get(&x, "images"), &cameras(), &lines, false)
        .unwrap();
    let mut loss = Tensor::zeros((), candle_core::DType::F32, &candle_core::Device::Cpu).unwrap();
    for (name, t) in [
        ("logits", &r.logits),
        ("stm", &r.stm),
        ("block.0", &r.blocks[0]),
        ("block.1", &r.blocks[1]),
    ] {
        let term = t
            .mul(get(&x, &format!("loss.{name}")))
            .unwrap()
            .sum_all()
            .unwrap();
        loss = (loss + term).unwrap();
    }
    let want = get(&out, "loss").to_vec1::<f32>().unwrap()[0];
    let got = loss.to_scalar::<f32>().unwrap();
    assert!(
        (got - want).abs() <= 1e-5 * want.abs().max(1.0),
        "loss {got} vs {want}"
    );
    let store = loss.backward().unwrap();
    let mut bad = Vec::new();
    let (mut compared, mut worst) = (0, 0f64);
    for (name, var, role) in net.params.iter() {
        if role != darts::nets::shared::Role::Param {
            continue;
        }
        let g = store
            .get(var.as_tensor())
            .cloned()
            .unwrap_or_else(|| var.as_tensor().zeros_like().unwrap());
        let e = relative(&g, get(&out, &format!("grad.{name}")));
        if e >= GRADIENT_TOLERANCE {
            bad.push(format!("{name}: gradient differs by {e:e} relative"));
        }
        worst = worst.max(e);
        compared += 1;
    }
    println!(
        "pooling gradient {pool_e:.1e}, {compared} parameter gradients, worst {worst:.1e} relative"
    );
    assert!(bad.is_empty(), "{}", bad.join("\n"));
    assert!(compared > 80, "only {compared} gradients compared");
}
