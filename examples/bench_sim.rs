//! How the cloth simulator's per-frame cost grows with the garment: a template, its skinned
//! frames and the body over a stretch of the bundled clip, midpoint-subdivided 0, 1 and 2 times
//! ([`darts::mesh::subdivide::upsample`]: original vertices keep their ids, so the pins and springs
//! are the template's; every frame of the driver is subdivided by the same rule), simulated with the
//! default options (or those given). Prints one row per level: vertices, triangles, the median and largest ms per
//! frame, the median iterations per frame, the longest edge over its rest length and the most
//! vertices inside the body.
//!
//! ```sh
//! cargo run --release --example bench_sim -- [--category skirt] [--frames 1..61] [--levels 0,1,2] \
//!     [--substeps 4] [--iterations 30] [--tolerance 1e-4] [--window 5 (0: plain)]
//! ```

use std::path::Path;

use darts::anim::{motion_for, parse_frame_range, Bvh, Dressed, SimulationInputs};
use darts::mesh::subdivide::upsample;
use darts::mesh::Polygons;
use darts::sim::SimOptions;
use darts::template::{Category, Template};

/// The benchmark's options.
#[derive(clap::Parser, Debug)]
struct Args {
    /// Garment category.
    #[arg(long, default_value = "skirt")]
    category: String,
    /// Source frames of the bundled clip, `A..B`.
    #[arg(long, default_value = "1..61", value_parser = parse_frame_range)]
    frames: std::ops::Range<usize>,
    /// Midpoint-subdivision levels, comma separated.
    #[arg(long, default_value = "0,1,2", value_delimiter = ',')]
    levels: Vec<usize>,
    /// Substeps per frame (default: the simulator's).
    #[arg(long)]
    substeps: Option<usize>,
    /// Local/global iterations per substep at most (default: the simulator's).
    #[arg(long)]
    iterations: Option<usize>,
    /// Relative energy decrease that ends a substep (default: the simulator's).
    #[arg(long)]
    tolerance: Option<f64>,
    /// Anderson window, 0 for plain iterations (default: the simulator's).
    #[arg(long)]
    window: Option<usize>,
}

fn main() -> darts::Result<()> {
    let args = <Args as clap::Parser>::parse();
    let defaults = SimOptions::default();
    let options = SimOptions {
        substeps: args.substeps.unwrap_or(defaults.substeps),
        max_iterations: args.iterations.unwrap_or(defaults.max_iterations),
        tolerance: args.tolerance.unwrap_or(defaults.tolerance),
        anderson_window: args
            .window
            .map_or(defaults.anderson_window, |w| Some(w).filter(|&w| w > 0)),
        ..defaults
    };
    let (category, frames, levels) = (args.category, args.frames, args.levels);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("data");
    let category: Category = category.parse()?;
    let garment = Template::load(&root.join("templates"), category)?;
    let d = Dressed::load(
        &root.join("makehuman/body_apose.obj"),
        &root.join("makehuman/rig.cmu_mb.json"),
        &root.join("makehuman/weights.cmu_mb.json"),
        garment,
    )?;
    let clip_path = root.join("motion/01_01.bvh");
    let clip = Bvh::from_file(&clip_path)?;
    let motion = motion_for(&clip, &clip_path, &d.rig, Some(frames), Some(24.0))?;
    let base = SimulationInputs::of_dressed(&d, &motion)?;
    println!(
        "{:>5} {:>9} {:>9} {:>10} {:>9} {:>11} {:>9} {:>7}",
        "level", "vertices", "triangles", "median ms", "max ms", "iterations", "stretch", "inside"
    );
    for level in levels {
        let rest = upsample(&base.rest, level)?;
        let drivers = base
            .drivers
            .iter()
            .map(|f| {
                Ok(upsample(&base.rest.with_positions(f.clone())?, level)?
                    .positions
                    .into_inner())
            })
            .collect::<darts::Result<Vec<_>>>()?;
        let inputs = SimulationInputs {
            polygons: Polygons::from_triangles(&rest.triangle_indices()),
            rest,
            drivers,
            springs: base.springs.clone(),
            pinned: base.pinned.clone(),
            frame_time: base.frame_time,
            body: base.body.clone(),
            name: base.name.clone(),
        };
        let out = inputs.simulate(&options, None, None)?;
        let mut ms: Vec<f64> = out
            .iter()
            .skip(1)
            .map(|f| 1000.0 * f.stats.seconds)
            .collect();
        ms.sort_by(f64::total_cmp);
        let mut its: Vec<usize> = out.iter().skip(1).map(|f| f.stats.iterations).collect();
        its.sort_unstable();
        let stretch = out
            .iter()
            .skip(1)
            .map(|f| f.stats.worst_stretch)
            .fold(0.0, f64::max);
        let inside = out.iter().map(|f| f.stats.inside).max().unwrap_or(0);
        println!(
            "{:>5} {:>9} {:>9} {:>10.1} {:>9.1} {:>11} {:>9.3} {:>7}",
            level,
            inputs.rest.n_vertices(),
            inputs.rest.n_faces(),
            ms[ms.len() / 2],
            ms[ms.len() - 1],
            its[its.len() / 2],
            stretch,
            inside
        );
    }
    Ok(())
}
