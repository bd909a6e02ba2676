//! Unit tests of SCALE's inference twin: the packed products against a double-precision product on every
//! edge of the tiling, and the folded, blocked decoder against the network's own decoder in
//! evaluation mode (the shipped model, whose batch norms carry trained statistics).
use std::path::Path;

use super::decoder::BLOCK_ROWS;
use super::packed_gemm::{matmul, PackedWeights, Start};
use crate::nets::scale::infer::{BodyFiles, ScaleBody};
use crate::nets::scale::ScaleModel;
use candle_core::{Device, Tensor};

/// A seeded value in `[-1, 1)`.
fn value(seed: u64, i: usize) -> f32 {
    let mut z = seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(i as u64)
        .wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z ^= z >> 31;
    ((z >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
}

fn values(seed: u64, n: usize) -> Vec<f32> {
    (0..n).map(|i| value(seed, i)).collect()
}

/// Every entry of `got` within `tol` times the sum of `|x| |w|` of its dot product of `want`.
fn assert_product(got: &[f32], want: &[f64], scale: &[f64], tol: f64, what: &str) {
    for (i, ((&g, &w), &s)) in got.iter().zip(want).zip(scale).enumerate() {
        assert!(
            (f64::from(g) - w).abs() <= tol * s.max(1e-30),
            "{what}: entry {i} is {g}, {w} in double precision"
        );
    }
}

/// The shipped skirt model (trained batch-norm statistics).
fn shipped_model() -> ScaleModel {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let body = ScaleBody::load(&BodyFiles::bundled(root)).expect("bundled body");
    ScaleModel::load(&root.join("data/scale/skirt.safetensors"), &body.layout)
        .expect("shipped model")
}

#[test]
fn packed_products_match_a_double_precision_product_on_every_tile_edge() {
    let mut seed = 1;
    for &rows in &[1usize, 5, 6, 7, 13, 96, 101] {
        for &k in &[1usize, 2, 7, 66, 256] {
            for &n in &[1usize, 3, 15, 16, 17, 40] {
                seed += 1;
                let (ldx, ldo) = (k + 3, n + 2);
                let x = values(seed, rows * ldx);
                let w = values(seed + 1000, k * n);
                let bias = values(seed + 2000, n);
                let before = values(seed + 3000, rows * ldo);
                let packed = PackedWeights::new(&w, k, n);
                for accumulate in [false, true] {
                    let mut out = before.clone();
                    let start = if accumulate {
                        Start::Accumulate
                    } else {
                        Start::Bias(&bias)
                    };
                    matmul(&x, ldx, rows, &packed, &mut out, ldo, start);
                    let (mut want, mut scale, mut got) = (vec![], vec![], vec![]);
                    for r in 0..rows {
                        for c in 0..ldo {
                            let o = out[r * ldo + c];
                            if c >= n {
                                assert_eq!(o, before[r * ldo + c], "column {c} past n written");
                                continue;
                            }
                            let first = if accumulate {
                                before[r * ldo + c]
                            } else {
                                bias[c]
                            };
                            let (mut sum, mut abs) = (f64::from(first), f64::from(first.abs()));
                            for p in 0..k {
                                let t = f64::from(x[r * ldx + p]) * f64::from(w[p * n + c]);
                                sum += t;
                                abs += t.abs();
                            }
                            want.push(sum);
                            scale.push(abs);
                            got.push(o);
                        }
                    }
                    let what = format!("rows {rows}, k {k}, n {n}, accumulate {accumulate}");
                    assert_product(&got, &want, &scale, 1e-6, &what);
                }
            }
        }
    }
}

/// The inference UNet (folded batch norms, packed products, pixel-major maps) gives the network's
/// own UNet features in evaluation mode, to 1e-5 of the largest feature: on the body's positional
/// map and on a seeded map with every pixel set; a map it cannot take is refused by shape.
#[test]
fn the_inference_unet_gives_the_networks_features_in_evaluation_mode() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let body = ScaleBody::load(&BodyFiles::bundled(root)).expect("bundled body");
    let model = shipped_model();
    let rest = model
        .inputs(body.body.positions.as_slice())
        .expect("inputs of the rest body")
        .posmap;
    let r = rest.dim(2).expect("a square map");
    let seeded =
        Tensor::from_vec(values(5, 3 * r * r), (1, 3, r, r), &Device::Cpu).expect("a seeded map");
    for (what, posmap) in [("body", &rest), ("seeded", &seeded)] {
        let flat = |t: Tensor| {
            t.flatten_all()
                .and_then(|t| t.to_vec1::<f32>())
                .expect("values")
        };
        let want = flat(model.net.unet.forward(posmap, false).expect("network UNet"));
        let got = flat(model.features(posmap).expect("inference UNet"));
        assert_eq!(got.len(), want.len(), "{what}");
        let scale = want.iter().fold(0f32, |a, v| a.max(v.abs()));
        assert!(scale > 0.0, "{what}: all features zero");
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            assert!(
                (g - w).abs() <= 1e-5 * scale,
                "{what} feature {i}: {g} against the network's {w}"
            );
        }
    }
    let odd = Tensor::zeros((1, 3, 48, 48), candle_core::DType::F32, &Device::Cpu).expect("map");
    assert!(matches!(
        model.features(&odd),
        Err(crate::nets::NetsError::Shape { .. })
    ));
}

#[test]
fn the_inference_decoder_gives_the_networks_values_in_evaluation_mode() {
    let model = shipped_model();
    let decoder = &model.net.decoder;
    let width = decoder.patch_width();
    // More patches than one block of rows, and a point count that leaves a partial last block.
    let (n_patch, m) = (BLOCK_ROWS / 4 + 7, 9);
    let dev = Device::Cpu;
    let patch = Tensor::from_vec(values(11, n_patch * width), (n_patch, width), &dev)
        .expect("patch features");
    let pq: Vec<[f32; 2]> = (0..m)
        .map(|j| [(j % 3) as f32 / 2.0, (j / 3) as f32 / 2.0])
        .collect();
    let pq_t = Tensor::from_vec(pq.concat(), (m, 2), &dev).expect("pq");
    let (res, nrm, col) = decoder
        .forward(&patch, &pq_t, false)
        .expect("network decoder");
    let flat = |t: &Tensor| {
        t.flatten_all()
            .and_then(|t| t.to_vec1::<f32>())
            .expect("values")
    };
    let (res, nrm) = (flat(&res), flat(&nrm));
    let col = col
        .as_ref()
        .map(flat)
        .expect("the shipped model has the color head");

    let rows: Vec<u32> = (0..n_patch as u32)
        .flat_map(|k| std::iter::repeat_n(k, m))
        .collect();
    let points: Vec<[f32; 2]> = (0..n_patch).flat_map(|_| pq.iter().copied()).collect();
    assert!(rows.len() % BLOCK_ROWS != 0 && rows.len() > 2 * BLOCK_ROWS);
    let fast = model
        .decoder()
        .forward(&patch, &rows, &points)
        .expect("inference decoder");
    let colors = fast.colors.as_ref().expect("colors");
    for (what, got, want) in [
        ("residuals", &fast.residuals, &res),
        ("normals", &fast.normals, &nrm),
        ("colors", colors, &col),
    ] {
        assert_eq!(got.len(), want.len(), "{what}");
        let scale = want.iter().fold(0f32, |a, v| a.max(v.abs()));
        for (i, (g, w)) in got.iter().zip(want.iter()).enumerate() {
            assert!(
                (g - w).abs() <= 1e-5 * scale.max(1.0),
                "{what} {i}: {g} against the network's {w}"
            );
        }
    }
}

#[test]
fn the_inference_decoder_refuses_rows_of_a_patch_that_does_not_exist() {
    let model = shipped_model();
    let width = model.net.decoder.patch_width();
    let patch = Tensor::zeros((4, width), candle_core::DType::F32, &Device::Cpu).expect("zeros");
    let err = model
        .decoder()
        .forward(&patch, &[0, 1, 4], &[[0.0; 2]; 3])
        .expect_err("patch 4 of 4");
    assert!(err.to_string().contains("patch 4"), "{err}");
    let err = model
        .decoder()
        .forward(&patch, &[0, 1], &[[0.0; 2]; 3])
        .expect_err("two rows, three points");
    assert!(matches!(err, crate::nets::NetsError::Shape { .. }), "{err}");
}
