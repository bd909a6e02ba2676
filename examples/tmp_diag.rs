use darts::nets::scale::{Sampling, ScaleModel};
use darts::nets::{ScaleDataset, Split, UvLayout, SKIN_COLOR};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let body =
        darts::io::read_trimesh(std::path::Path::new("data/makehuman/body_apose.obj")).unwrap();
    let layout = UvLayout::from_obj(
        std::path::Path::new("data/makehuman/body_apose_uv.obj"),
        &body,
    )
    .unwrap();
    let data = ScaleDataset::load(std::path::Path::new(&args[1])).unwrap();
    let test = data.indices(Split::Test);
    for w in &args[2..] {
        let model = ScaleModel::load(std::path::Path::new(w), &layout).unwrap();
        // [skin, garment]: count, normal err sum, residual length sum, distance to truth sum
        let mut acc = [[0f64; 4]; 2];
        let mut hist = vec![0usize; 10];
        for &i in test.iter().step_by(6) {
            let truth = &data.truth[i];
            let p = model
                .predict(&data.bodies[i], Sampling::Adaptive(10192))
                .unwrap();
            let tree_pts = &truth.points;
            for (k, q) in p.points.points.iter().enumerate() {
                let (mut best, mut bj) = (f64::MAX, 0);
                for (j, t) in tree_pts.iter().enumerate() {
                    let d = (t - q).norm_squared();
                    if d < best {
                        best = d;
                        bj = j;
                    }
                }
                let g = usize::from(truth.colors[bj] != SKIN_COLOR);
                let e = (p.points.normals[k] - truth.normals[bj]).abs().sum() / 3.0;
                acc[g][0] += 1.0;
                acc[g][1] += e;
                acc[g][3] += best.sqrt();
                hist[((e / 0.2) as usize).min(9)] += 1;
            }
        }
        let n = acc[0][0] + acc[1][0];
        println!(
            "{w}: skin share {:.3} err {:.4} dist {:.4} | garment err {:.4} dist {:.4} | all {:.4}",
            acc[0][0] / n,
            acc[0][1] / acc[0][0],
            acc[0][3] / acc[0][0],
            acc[1][1] / acc[1][0],
            acc[1][3] / acc[1][0],
            (acc[0][1] + acc[1][1]) / n
        );
        println!(
            "  hist (0.2 bins) {:?}",
            hist.iter()
                .map(|&h| (h as f64 / n * 1000.0).round() / 1000.0)
                .collect::<Vec<_>>()
        );
    }
}
