use darts::nets::scale::*;
use darts::nets::*;
use std::path::Path;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let data = ScaleDataset::load(Path::new(&a[1])).unwrap();
    let steps: usize = a[2].parse().unwrap();
    let out = Path::new(&a[3]);
    let body = darts::io::read_trimesh(&root.join("data/makehuman/body_apose.obj")).unwrap();
    let layout = UvLayout::from_obj(&root.join("data/makehuman/body_apose_uv.obj"), &body).unwrap();
    let raster = UvRaster::new(&layout, 32).unwrap();
    let net = ScaleNet::new(ScaleConfig::default(), 7).unwrap();
    let mut model = ScaleModel::new(net, raster, FrameConvention::UnitEdges, 0.1).unwrap();
    let batch: usize = a.get(4).map(|s| s.parse().unwrap()).unwrap_or(4);
    let opts = TrainOptions {
        steps,
        batch,
        ..Default::default()
    };
    let t = std::time::Instant::now();
    let losses = train(
        &mut model,
        &data,
        &opts,
        Some(out),
        Some(&|l: &StepLoss| {
            eprintln!(
                "{} {:.4} s2m {:.3e} m2s {:.3e} n {:.3} {:?}",
                l.step,
                l.total,
                l.s2m,
                l.m2s,
                l.normal,
                t.elapsed()
            )
        }),
    )
    .unwrap();
    println!("{} steps {:?}", losses.len(), t.elapsed());
    for (name, idx) in [("test", data.indices(Split::Test))] {
        let mut m = vec![];
        let mut bo = vec![];
        let mut sk = vec![];
        for &k in idx.iter().take(20) {
            let p = model.predict(&data.bodies[k], Sampling::Grid(4)).unwrap();
            m.push(cloud_metrics(&p.points, &data.truth[k], 0.1).unwrap());
            let b = sample_surface(&data.body_mesh(k).unwrap(), data.truth[k].len(), 1).unwrap();
            bo.push(cloud_metrics(&b, &data.truth[k], 0.1).unwrap());
            sk.push(cloud_metrics(&data.skinned[k], &data.truth[k], 0.1).unwrap());
        }
        println!(
            "{name}: scale {:?}\n body {:?}\n skinned {:?}",
            CloudMetrics::mean(&m),
            CloudMetrics::mean(&bo),
            CloudMetrics::mean(&sk)
        );
    }
}
