//! Where a surface-basis SCALE model moves its points, on a dataset's test frames: each point of
//! the 4 x 4 grid per patch against the same point of the zero-residual model (the undressed body
//! under its own UV, with the face's normal), split by what its start is nearest to in the
//! ground truth (skin the garment leaves bare, or the garment).
//!
//! Per group: the share of points, the mean length of the residual's tangential part (in the
//! face's plane), its mean normal part (outward positive), and the normal difference of the papers'
//! table (mean absolute difference per component against the nearest ground-truth point's
//! normal), for the model and for its start. A point on bare skin should not move, so tangential
//! drift there is pure error, which the point-to-plane model-to-scan term does not see.
//!
//! ```text
//! cargo run --release --example scale_drift -- --data DATA.safetensors --weights MODEL.safetensors [--every 6]
//! ```

use std::error::Error;
use std::path::PathBuf;

use clap::Parser;
use darts::lines::nearest_indices;
use darts::nets::scale::{Basis, Sampling, ScaleModel};
use darts::nets::scale::{ScaleDataset, UvLayout};
use darts::nets::shared::Split;
use darts::nets::shared::SKIN_COLOR;

#[derive(Parser, Debug)]
struct Args {
    /// The dataset (`darts scale data`).
    #[arg(long)]
    data: PathBuf,
    /// A surface-basis model.
    #[arg(long)]
    weights: PathBuf,
    /// Measure every this many test frames.
    #[arg(long, default_value_t = 6)]
    every: usize,
    /// The body with its UV layout.
    #[arg(long, default_value = "data/makehuman/body_apose_uv.obj")]
    uv: PathBuf,
    /// The body in the rig's rest pose.
    #[arg(long, default_value = "data/makehuman/body_apose.obj")]
    body: PathBuf,
}

/// Sums of one group: points, tangential length, normal part, normal difference of the model and
/// of its start.
#[derive(Default)]
struct Group {
    n: f64,
    tangent: f64,
    normal_part: f64,
    normal_diff: f64,
    start_normal_diff: f64,
}

fn main() -> Result<(), Box<dyn Error>> {
    let a = Args::parse();
    let body = darts::io::read_trimesh(&a.body)?;
    let layout = UvLayout::from_obj(&a.uv, &body)?;
    let model = ScaleModel::load(&a.weights, &layout)?;
    if model.basis != Basis::Surface {
        return Err(format!("{} is not a surface-basis model", a.weights.display()).into());
    }
    let data = ScaleDataset::load(&a.data)?;
    let test = data.indices(Split::Test);
    let mm = model.meters_per_unit * 1e3;
    let mut groups = [Group::default(), Group::default()];
    let diff = |a: &darts::math::Vec3, b: &darts::math::Vec3| (a - b).abs().sum() / 3.0;
    for &i in test.iter().step_by(a.every.max(1)) {
        let truth = &data.truth[i];
        let prediction = model.predict(&data.bodies[i], Sampling::Grid(4))?;
        let (p, s) = (&prediction.points, &prediction.start);
        let from_start = nearest_indices(&s.points, &truth.points)?;
        let from_pred = nearest_indices(&p.points, &truth.points)?;
        for k in 0..p.len() {
            let g = &mut groups[usize::from(truth.colors[from_start[k]] != SKIN_COLOR)];
            let (r, n) = (p.points[k] - s.points[k], s.normals[k]);
            let along = r.dot(&n);
            g.n += 1.0;
            g.tangent += (r - n * along).norm() * mm;
            g.normal_part += along * mm;
            g.normal_diff += diff(&p.normals[k], &truth.normals[from_pred[k]]);
            g.start_normal_diff += diff(&s.normals[k], &truth.normals[from_start[k]]);
        }
    }
    let total = groups[0].n + groups[1].n;
    if total == 0.0 {
        return Err("the dataset has no test frame".into());
    }
    println!("| start nearest to | points | tangential mm | normal mm | normal diff (1e-1) | start's (1e-1) |");
    println!("|---|---|---|---|---|---|");
    for (name, g) in ["bare skin", "garment"].iter().zip(&groups) {
        let m = g.n.max(1.0);
        println!(
            "| {name} | {:.3} | {:.2} | {:.2} | {:.3} | {:.3} |",
            g.n / total,
            g.tangent / m,
            g.normal_part / m,
            g.normal_diff / m * 10.0,
            g.start_normal_diff / m * 10.0
        );
    }
    Ok(())
}
