use darts::arap::{Arap, ArapEnergy, SolveOptions};
use darts::io::read_trimesh;
use darts::mesh::{subdivide::upsample, Vec3, VertexId};
use std::time::Instant;
fn med(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}
fn main() {
    let lv: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(2);
    let reps: usize = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(7);
    let m = read_trimesh(std::path::Path::new("data/makehuman/body_tpose.obj")).unwrap();
    let m = upsample(&m, lv).unwrap();
    let mut h = Vec::new();
    let mut tg = Vec::new();
    for (i, p) in m.positions.as_slice().iter().enumerate() {
        if p.y < -7.5 {
            h.push(VertexId(i as u32));
            tg.push(*p);
        } else if p.y > 7.8 {
            h.push(VertexId(i as u32));
            tg.push(p + Vec3::new(0.5, -0.5, 0.8));
        }
    }
    let (mut ts, mut ti, mut tl, mut tgl, mut tsv) = (vec![], vec![], vec![], vec![], vec![]);
    for _ in 0..reps {
        let t = Instant::now();
        let mut a = Arap::new(&m, ArapEnergy::SpokesAndRims, &h, &[]).unwrap();
        ts.push(t.elapsed().as_secs_f64());
        let mut x = m.positions.as_slice().to_vec();
        let it = 10;
        let t = Instant::now();
        let r = a
            .solve(
                &tg,
                &mut x,
                &SolveOptions {
                    max_iterations: it,
                    tolerance: 0.0,
                    anderson: None,
                },
            )
            .unwrap();
        ti.push(t.elapsed().as_secs_f64() / it as f64);
        tl.push(r.times.local.as_secs_f64() / it as f64);
        tgl.push(r.times.global.as_secs_f64() / it as f64);
        tsv.push(r.times.solve.as_secs_f64() / it as f64);
    }
    eprintln!(
        "setup {:.3} per-it {:.4} local {:.4} global {:.4} solve {:.4}",
        med(ts),
        med(ti),
        med(tl),
        med(tgl),
        med(tsv)
    );
}
