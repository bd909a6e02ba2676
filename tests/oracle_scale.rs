//! Parity of darts' SCALE network with PyTorch 2.15 (`tests/oracle/scale_oracle.py`, rerun by CI
//! at the official size): the same seeded weights in darts' layout and in the official one
//! (checkpoint `.pt` with `model_state`, its latent file, and the same state as safetensors) give
//! the same evaluation-mode outputs, and one training-mode step gives the same loss, gradients
//! and running statistics.
//!
//! Tolerances, relative to the largest magnitude of the reference tensor: `1e-5` for outputs,
//! `1e-4` for gradients (a gradient whose reference is round-off around zero, listed in the
//! fixture's `zero_gradient_params`, is compared absolutely at `1e-6`).

mod common;

use common::relative;

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::{DType, Tensor};
use darts::nets::scale::{FastDecoder, ScaleNet};
use darts::nets::shared::load_safetensors;
use darts::nets::NetsError;

fn dir() -> PathBuf {
    common::fixture_dir("scale")
}

fn tensors(name: &str) -> HashMap<String, Tensor> {
    let path = dir().join(name);
    load_safetensors(&path)
        .unwrap_or_else(|e| panic!("{e} (run tests/oracle/scale_oracle.py)"))
        .0
}

fn get<'a>(map: &'a HashMap<String, Tensor>, key: &str) -> &'a Tensor {
    map.get(key)
        .unwrap_or_else(|| panic!("fixture lacks {key}"))
}

struct Input {
    posmap: Tensor,
    pixels: Tensor,
    uv: Tensor,
    pq: Tensor,
}

fn input() -> (Input, HashMap<String, Tensor>) {
    let t = tensors("input.safetensors");
    let pixels = get(&t, "valid").to_dtype(DType::U32).unwrap();
    let r = get(&t, "posmap").dim(3).unwrap() as f32;
    let flat = pixels.to_vec1::<u32>().unwrap();
    let uv: Vec<f32> = flat
        .iter()
        .flat_map(|&f| {
            let (row, col) = (f / r as u32, f % r as u32);
            [row as f32 / (r - 1.0), col as f32 / (r - 1.0)]
        })
        .collect();
    let k = flat.len();
    let input = Input {
        posmap: get(&t, "posmap").clone(),
        pixels,
        uv: Tensor::from_vec(uv, (k, 2), &candle_core::Device::Cpu).unwrap(),
        pq: get(&t, "pq").clone(),
    };
    (input, t)
}

fn assert_eval_matches(net: &ScaleNet, reference: &str) {
    let (x, _) = input();
    let out = net
        .forward(&x.posmap, &x.pixels, &x.uv, &x.pq, false)
        .unwrap();
    let r = tensors(reference);
    let mut pairs = vec![
        ("features", out.features.clone()),
        ("residuals", out.residuals.clone()),
        ("normals", out.normals.clone()),
    ];
    if let Some(c) = &out.colors {
        pairs.push(("colors", c.clone()));
    }
    for (name, got) in pairs {
        let e = relative(&got, get(&r, name));
        assert!(e < 1e-5, "{reference}: {name} differs by {e:e} relative");
    }
}

#[test]
fn darts_layout_matches_pytorch_in_evaluation_mode() {
    let net = ScaleNet::load(&dir().join("darts.safetensors"), None).unwrap();
    assert!(net.config.color);
    assert_eval_matches(&net, "eval_darts.safetensors");
}

#[test]
fn official_checkpoint_as_pt_or_safetensors_with_its_latent_file_matches_pytorch() {
    for file in ["official.pt", "official.safetensors"] {
        let net =
            ScaleNet::load(&dir().join(file), Some(&dir().join("official_latent.pt"))).unwrap();
        assert!(
            !net.config.color,
            "{file}: the official decoder has no color head"
        );
        assert_eval_matches(&net, "eval_official.safetensors");
    }
}

#[test]
fn folded_fast_decoder_matches_pytorch() {
    let net = ScaleNet::load(&dir().join("darts.safetensors"), None).unwrap();
    let (x, _) = input();
    let (b, _, r, _) = x.posmap.dims4().unwrap();
    let k = x.pixels.dims1().unwrap();
    let m = x.pq.dim(0).unwrap();
    let features = net.unet.forward(&x.posmap, false).unwrap();
    let f = features.dim(1).unwrap();
    let per_pixel = features
        .reshape((b, f, r * r))
        .unwrap()
        .index_select(&x.pixels, 2)
        .unwrap()
        .transpose(1, 2)
        .unwrap()
        .reshape((b * k, f))
        .unwrap();
    let uv =
        x.uv.unsqueeze(0)
            .unwrap()
            .broadcast_as((b, k, 2))
            .unwrap()
            .reshape((b * k, 2))
            .unwrap();
    let patch = Tensor::cat(&[&per_pixel, &uv], 1).unwrap();
    let rows: Vec<u32> = (0..b * k * m).map(|i| (i / m) as u32).collect();
    let pq_m: Vec<[f32; 2]> =
        x.pq.to_vec2::<f32>()
            .unwrap()
            .into_iter()
            .map(|r| [r[0], r[1]])
            .collect();
    let pq: Vec<[f32; 2]> = (0..b * k).flat_map(|_| pq_m.iter().copied()).collect();
    let fast = FastDecoder::new(&net.decoder).unwrap();
    let out = fast.forward(&patch, &rows, &pq).unwrap();
    let dev = candle_core::Device::Cpu;
    let tensor = |v: Vec<f32>| Tensor::from_vec(v, (b * k * m, 3), &dev).unwrap();
    let (res, nrm, col) = (
        tensor(out.residuals),
        tensor(out.normals),
        out.colors.map(tensor),
    );
    let reference = tensors("eval_darts.safetensors");
    let shape = (b, k, m, 3);
    for (name, got) in [
        ("residuals", res),
        ("normals", nrm),
        ("colors", col.unwrap()),
    ] {
        let e = relative(&got.reshape(shape).unwrap(), get(&reference, name));
        assert!(e < 1e-5, "fast decoder: {name} differs by {e:e} relative");
    }
}

#[test]
fn one_training_step_has_pytorchs_loss_gradients_and_running_statistics() {
    let net = ScaleNet::load(&dir().join("darts.safetensors"), None).unwrap();
    let (x, t) = input();
    let out = net
        .forward(&x.posmap, &x.pixels, &x.uv, &x.pq, true)
        .unwrap();
    let colors = out.colors.unwrap();
    let loss = ((out
        .residuals
        .mul(get(&t, "loss_a"))
        .unwrap()
        .mean_all()
        .unwrap()
        + out
            .normals
            .mul(get(&t, "loss_b"))
            .unwrap()
            .mean_all()
            .unwrap())
    .unwrap()
        + (colors.mul(get(&t, "loss_c")).unwrap().mean_all().unwrap()
            + (out.residuals.sqr().unwrap().mean_all().unwrap() * 0.1).unwrap())
        .unwrap())
    .unwrap();
    let grads = tensors("grads_darts.safetensors");
    let want = get(&grads, "loss")
        .to_dtype(DType::F64)
        .unwrap()
        .to_vec1::<f64>()
        .unwrap()[0];
    let got = loss
        .to_dtype(DType::F64)
        .unwrap()
        .to_scalar::<f64>()
        .unwrap();
    assert!(
        (got - want).abs() <= 1e-5 * want.abs(),
        "loss {got} vs {want}"
    );

    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir().join("meta.json")).unwrap()).unwrap();
    let zero: Vec<String> = meta["zero_gradient_params"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|v| v.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default();
    let store = loss.backward().unwrap();
    let mut checked = 0;
    let mut bad = Vec::new();
    for (name, var, role) in net.params.iter() {
        if role != darts::nets::shared::Role::Param {
            continue;
        }
        let reference = get(&grads, name);
        let g = store
            .get(var.as_tensor())
            .cloned()
            .unwrap_or_else(|| var.as_tensor().zeros_like().unwrap());
        if zero.iter().any(|z| z == name) {
            let a = g
                .abs()
                .unwrap()
                .max_all()
                .unwrap()
                .to_dtype(DType::F64)
                .unwrap()
                .to_scalar::<f64>()
                .unwrap();
            assert!(
                a < 1e-6,
                "{name}: gradient {a:e}, PyTorch's is round-off around 0"
            );
        } else {
            let e = relative(&g, reference);
            if e >= 1e-4 {
                bad.push(format!("{name}: gradient differs by {e:e} relative"));
            }
        }
        checked += 1;
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
    assert!(checked > 50, "only {checked} gradients compared");

    let after = tensors("after_step_running.safetensors");
    for (name, var, role) in net.params.iter() {
        if role == darts::nets::shared::Role::Buffer {
            let e = relative(var.as_tensor(), get(&after, name));
            assert!(
                e < 1e-5,
                "{name}: running statistic differs by {e:e} relative"
            );
        }
    }
}

#[test]
fn save_then_load_gives_identical_outputs() {
    let net = ScaleNet::load(&dir().join("darts.safetensors"), None).unwrap();
    let out = std::env::temp_dir().join(format!("darts-scale-{}.safetensors", std::process::id()));
    net.save(&out, HashMap::new()).unwrap();
    let back = ScaleNet::load(&out, None).unwrap();
    std::fs::remove_file(&out).ok();
    assert_eq!(back.config, net.config);
    let (x, _) = input();
    let a = net
        .forward(&x.posmap, &x.pixels, &x.uv, &x.pq, false)
        .unwrap();
    let b = back
        .forward(&x.posmap, &x.pixels, &x.uv, &x.pq, false)
        .unwrap();
    let same = |p: &Tensor, q: &Tensor| {
        p.flatten_all().unwrap().to_vec1::<f32>().unwrap()
            == q.flatten_all().unwrap().to_vec1::<f32>().unwrap()
    };
    assert!(same(&a.residuals, &b.residuals) && same(&a.normals, &b.normals));
}

fn write_modified(name: &str, edit: impl FnOnce(&mut HashMap<String, Tensor>)) -> PathBuf {
    let mut t = tensors(name);
    edit(&mut t);
    let out = std::env::temp_dir().join(format!("darts-scale-bad-{}-{name}", std::process::id()));
    let sorted: std::collections::BTreeMap<String, Tensor> = t.into_iter().collect();
    darts::nets::shared::save_safetensors(&out, &sorted, HashMap::new()).unwrap();
    out
}

fn load_err(path: &Path) -> NetsError {
    let e = match ScaleNet::load(path, None) {
        Ok(_) => panic!("{} loaded", path.display()),
        Err(e) => e,
    };
    std::fs::remove_file(path).ok();
    e
}

#[test]
fn a_checkpoint_that_does_not_fit_names_the_key_and_both_shapes() {
    let p = write_modified("darts.safetensors", |t| {
        t.remove("map2Dto3D.bn3.running_var");
    });
    let e = load_err(&p);
    assert!(
        matches!(&e, NetsError::MissingKey { key, .. } if key == "map2Dto3D.bn3.running_var"),
        "{e}"
    );

    let hidden = tensors("darts.safetensors")["map2Dto3D.conv2.weight"].dims()[0];
    let p = write_modified("darts.safetensors", |t| {
        let w = t["map2Dto3D.conv2.weight"].narrow(1, 0, 3).unwrap();
        t.insert("map2Dto3D.conv2.weight".into(), w);
    });
    let e = load_err(&p);
    let msg = e.to_string();
    assert!(
        matches!(&e, NetsError::KeyShape { key, got, .. } if key == "map2Dto3D.conv2.weight" && got[1] == 3),
        "{msg}"
    );
    let (got, want) = (
        format!("[{hidden}, 3, 1]"),
        format!("[{hidden}, {hidden}, 1]"),
    );
    assert!(
        msg.contains("map2Dto3D.conv2.weight") && msg.contains(&got) && msg.contains(&want),
        "{msg}"
    );

    let p = write_modified("darts.safetensors", |t| {
        let w = (t["unet.conv3.conv.weight"].clone() * f64::NAN).unwrap();
        t.insert("unet.conv3.conv.weight".into(), w);
    });
    assert!(load_err(&p).to_string().contains("non-finite"));

    let p = std::env::temp_dir().join(format!(
        "darts-scale-garbage-{}.safetensors",
        std::process::id()
    ));
    std::fs::write(&p, b"\xff\xff\xff\xff\xff\xff\xff\x7fnot a header").unwrap();
    assert!(matches!(load_err(&p), NetsError::BadFile { .. }));
    assert!(matches!(
        ScaleNet::load(Path::new("/nonexistent/w.safetensors"), None),
        Err(NetsError::File(_))
    ));
}
