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
    let zero = ScaleModel::load(std::path::Path::new(&args[2]), &layout).unwrap();
    for w in &args[3..] {
        let model = ScaleModel::load(std::path::Path::new(w), &layout).unwrap();
        let mut acc = [[0f64; 4]; 2];
        for &i in test.iter().step_by(6) {
            let truth = &data.truth[i];
            let z = zero.predict(&data.bodies[i], Sampling::Grid(4)).unwrap();
            let p = model.predict(&data.bodies[i], Sampling::Grid(4)).unwrap();
            for (k, q) in p.points.points.iter().enumerate() {
                let z0 = z.points.points[k];
                // group by truth color nearest to the START point
                let (mut best, mut bj) = (f64::MAX, 0);
                for (j, t) in truth.points.iter().enumerate() {
                    let d = (t - z0).norm_squared();
                    if d < best {
                        best = d;
                        bj = j;
                    }
                }
                let g = usize::from(truth.colors[bj] != SKIN_COLOR);
                let d = q - z0;
                let rn = d.dot(&z.points.normals[k]);
                let r = (d - z.points.normals[k] * rn).norm();
                acc[g][3] += rn;
                acc[g][0] += 1.0;
                acc[g][1] += r;
                acc[g][2] += r * r;
            }
        }
        for g in 0..2 {
            println!(
                "{w} {}: n {} mean |r_tan| {:.2} mm rms {:.2} mm mean r_normal {:.2} mm",
                ["skin", "garment"][g],
                acc[g][0],
                acc[g][1] / acc[g][0] * 100.0,
                (acc[g][2] / acc[g][0]).sqrt() * 100.0,
                acc[g][3] / acc[g][0] * 100.0
            );
        }
    }
}
