//! The cost of ARAP's adjoint ([`darts::arap::Arap::adjoint`]) against the forward solve it
//! differentiates, on the same problem in one run: the bundled T-pose body subdivided `--levels`
//! times, spokes-and-rims, feet fixed (`y < -7.5`), head moved by `(0.5, -0.5, 0.8)` dm (the ARAP
//! benchmark's problem), a random linear loss. The forward solve runs L-BFGS(8) from the rest
//! positions until its relative energy change is below `--tolerance`; the adjoint solves to a
//! relative residual of `--adjoint-tolerance`. Prints the median of `--repeats` runs of each, the
//! adjoint's iterations, and the ratio backward / forward.
//!
//! ```sh
//! cargo run --release --example bench_adjoint -- [--levels 1] [--repeats 3] [--tolerance 1e-10] [--adjoint-tolerance 1e-10]
//! ```

use std::path::Path;
use std::time::Instant;

use darts::arap::{rest_positions, Acceleration, AdjointOptions, Arap, ArapEnergy, SolveOptions};
use darts::io::read_trimesh;
use darts::math::Vec3;
use darts::mesh::subdivide::upsample;
use darts::mesh::VertexId;
use darts::rng::SplitMix64;

/// The benchmark's options.
#[derive(clap::Parser, Debug)]
struct Args {
    /// Midpoint-subdivision levels of the body.
    #[arg(long, default_value_t = 1)]
    levels: usize,
    /// Runs of each side (the median is printed).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..))]
    repeats: u32,
    /// The forward solve's relative energy change at which it stops.
    #[arg(long, default_value_t = 1e-10)]
    tolerance: f64,
    /// The adjoint's relative residual.
    #[arg(long, default_value_t = 1e-10)]
    adjoint_tolerance: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> darts::Result<()> {
    let Args {
        levels,
        repeats,
        tolerance,
        adjoint_tolerance,
    } = <Args as clap::Parser>::parse();
    let body =
        read_trimesh(&Path::new(env!("CARGO_MANIFEST_DIR")).join("data/makehuman/body_tpose.obj"))?;
    let mesh = upsample(&body, levels)?;
    let p = rest_positions(&mesh);
    let mut handles = Vec::new();
    let mut targets = Vec::new();
    for (i, q) in p.iter().enumerate() {
        if q.y < -7.5 {
            handles.push(VertexId(i as u32));
            targets.push(*q);
        } else if q.y > 7.8 {
            handles.push(VertexId(i as u32));
            targets.push(q + Vec3::new(0.5, -0.5, 0.8));
        }
    }
    let mut arap = Arap::with_handles(&mesh, ArapEnergy::SpokesAndRims, &handles)?;
    let options = SolveOptions {
        max_iterations: 5000,
        tolerance,
        acceleration: Acceleration::Lbfgs { memory: 8 },
    };
    let mut rng = SplitMix64::new(1);
    let c: Vec<Vec3> = (0..p.len())
        .map(|_| Vec3::new(rng.gaussian(), rng.gaussian(), rng.gaussian()))
        .collect();
    let adjoint = AdjointOptions {
        tolerance: adjoint_tolerance,
        max_iterations: 5000,
    };
    let (mut forward, mut backward) = (Vec::new(), Vec::new());
    let (mut iterations, mut cg, mut stationarity) = (0, 0, 0.0);
    for _ in 0..repeats {
        let mut x = p.clone();
        let t = Instant::now();
        let report = arap.solve(&targets, &mut x, &options)?;
        forward.push(t.elapsed().as_secs_f64());
        iterations = report.iterations;
        let t = Instant::now();
        let g = arap.adjoint(&x, &targets, &c, &adjoint)?;
        backward.push(t.elapsed().as_secs_f64());
        cg = g.iterations;
        stationarity = g.stationarity;
    }
    let (f, b) = (median(forward), median(backward));
    println!(
        "{} vertices, {} handles: forward {:.1} ms ({iterations} L-BFGS iterations to {tolerance:.0e}), \
         adjoint {:.1} ms ({cg} CG iterations to {adjoint_tolerance:.0e}, stationarity {stationarity:.1e}); \
         backward / forward {:.2}",
        p.len(),
        handles.len(),
        1e3 * f,
        1e3 * b,
        b / f
    );
    Ok(())
}
