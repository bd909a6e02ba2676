//! SCALE inference benchmark: darts (candle UNet, packed decoder) against PyTorch eager on the same
//! sizes, in one run, with the ratio.
//!
//! darts: the bundled body at the rest pose (or `--frame` of the bundled clip), K = 637 valid
//! pixels at 32 x 32, [`Sampling::Uniform`]`(12768)` (SCALE's 798 x 16 points); per-phase medians
//! (positional map and frames, UNet, MLP and frame transform) over `--repeats` after two warm-up
//! runs, and the median of [`Sampling::Adaptive`]`(12768)` end to end. Without `--weights` a seeded
//! untrained model (timing does not depend on the weights).
//!
//! PyTorch: `tests/oracle/scale_bench_torch.py` with `tests/oracle/.venv-torch/bin/python` (or
//! `$DARTS_TORCH_PYTHON`) when it exists, at K = 637 and 20 points per patch (12,740 points, the
//! nearest whole count per patch), two threads; skipped otherwise. Ratio = torch / darts: above 1
//! means darts is faster.
//!
//! ```text
//! cargo run --release --example bench_scale [-- --weights W --repeats 15 --frame 120]
//! ```

use std::collections::HashMap;
use std::error::Error;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use clap::Parser;
use darts::anim::Pose;
use darts::io::bundled::MOTION_PATH;
use darts::nets::scale::infer::{BodyFiles, PoseChoice, ScaleBody};
use darts::nets::scale::{FrameConvention, UvRaster};
use darts::nets::scale::{PhaseTimes, Sampling, ScaleConfig, ScaleModel, ScaleNet};
use serde_json::Value;

/// Total points of SCALE's default (798 patches x 16).
const TOTAL: usize = 12768;
/// Warm-up runs before timing.
const WARMUP: usize = 2;

#[derive(Parser, Debug)]
struct Args {
    /// A darts SCALE model file; default: a seeded untrained model.
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Timed repeats.
    #[arg(long, default_value_t = 15)]
    repeats: usize,
    /// A frame of the bundled clip instead of the rest pose.
    #[arg(long)]
    frame: Option<usize>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

fn main() -> Result<(), Box<dyn Error>> {
    let args = Args::parse();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let body = ScaleBody::load(&BodyFiles::bundled(root))?;
    let model = match &args.weights {
        Some(w) => ScaleModel::load(w, &body.layout)?,
        None => {
            let net = ScaleNet::new(ScaleConfig::default(), 2021)?;
            ScaleModel::new(
                net,
                UvRaster::new(&body.layout, 32)?,
                FrameConvention::UnitEdges,
                0.1,
            )?
        }
    };
    let pose = match args.frame {
        Some(frame) => PoseChoice::Frame {
            motion: root.join(MOTION_PATH),
            frame,
        }
        .pose(&body.rig)?,
        None => Pose::rest(body.rig.len()),
    };
    let positions = body.normalized_positions(&pose)?;
    let k = model.raster.flat_indices().len();
    let repeats = args.repeats.max(1);
    println!(
        "darts SCALE inference: K = {k} patches at 32x32, {TOTAL} points (uniform), {} threads (rayon), {repeats} repeats after {WARMUP} warm-up{}",
        rayon::current_num_threads(),
        if args.weights.is_some() { "" } else { "; untrained seeded model" }
    );
    let mut phases: Vec<PhaseTimes> = Vec::new();
    let mut totals = Vec::new();
    for i in 0..WARMUP + repeats {
        let t = Instant::now();
        let p = model.predict(&positions, Sampling::Uniform(TOTAL))?;
        let total = t.elapsed().as_secs_f64();
        assert_eq!(
            p.points.len(),
            TOTAL,
            "uniform sampling gives exactly the total"
        );
        if i >= WARMUP {
            phases.push(p.times);
            totals.push(total);
        }
    }
    let ms = |f: fn(&PhaseTimes) -> f64| 1e3 * median(phases.iter().map(f).collect());
    let (posmap, unet, mlp) = (ms(|t| t.posmap), ms(|t| t.unet), ms(|t| t.mlp));
    let total = 1e3 * median(totals);
    let mut adaptive = Vec::new();
    for i in 0..WARMUP + repeats {
        let t = Instant::now();
        model.predict(&positions, Sampling::Adaptive(TOTAL))?;
        if i >= WARMUP {
            adaptive.push(t.elapsed().as_secs_f64());
        }
    }
    let adaptive = 1e3 * median(adaptive);
    println!(
        "{:<22} {:>10} {:>10} {:>10} {:>10}",
        "", "posmap ms", "UNet ms", "MLP ms", "total ms"
    );
    println!(
        "{:<22} {posmap:>10.2} {unet:>10.2} {mlp:>10.2} {total:>10.2}",
        "darts uniform"
    );
    println!(
        "{:<22} {:>10} {:>10} {:>10} {adaptive:>10.2}",
        "darts adaptive", "", "", ""
    );
    match torch(root, k, repeats)? {
        None => println!(
            "PyTorch: skipped (no tests/oracle/.venv-torch; see tests/oracle/setup_torch.sh)"
        ),
        Some(t) => {
            let get = |key: &str| t.get(key).and_then(Value::as_f64).unwrap_or(f64::NAN);
            let (tu, tm, tt) = (get("unet_ms"), get("mlp_ms"), get("total_ms"));
            println!(
                "{:<22} {:>10} {tu:>10.2} {tm:>10.2} {tt:>10.2}",
                format!(
                    "torch {} ({} pts)",
                    t.get("torch").and_then(Value::as_str).unwrap_or("?"),
                    get("points")
                ),
                ""
            );
            // PyTorch decodes K x ceil(TOTAL / K) points (a few more than darts' TOTAL): its MLP
            // and total times are compared per point.
            let per_point = TOTAL as f64 / get("points");
            println!(
                "{:<22} {:>10} {:>10.2} {:>10.2} {:>10.2}",
                "ratio torch/darts",
                "",
                tu / unet,
                tm * per_point / mlp,
                tt * per_point / total
            );
            println!(
                "(MLP and total ratios per point: torch's times scaled by {TOTAL} / its points)"
            );
        }
    }
    Ok(())
}

/// Runs the PyTorch peer at K patches x 20 points; `None` when its Python does not exist.
fn torch(
    root: &Path,
    k: usize,
    repeats: usize,
) -> Result<Option<HashMap<String, Value>>, Box<dyn Error>> {
    let python = std::env::var_os("DARTS_TORCH_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("tests/oracle/.venv-torch/bin/python"));
    if !python.exists() {
        return Ok(None);
    }
    let per_patch = TOTAL.div_ceil(k);
    let out = Command::new(&python)
        .arg(root.join("tests/oracle/scale_bench_torch.py"))
        .args(["--threads", "2", "--res", "32"])
        .args([
            "--patches",
            &k.to_string(),
            "--points-per-patch",
            &per_patch.to_string(),
        ])
        .args(["--repeats", &repeats.to_string()])
        .output()?;
    if !out.status.success() {
        return Err(format!(
            "{}: {}",
            python.display(),
            String::from_utf8_lossy(&out.stderr)
        )
        .into());
    }
    let line = String::from_utf8_lossy(&out.stdout);
    let last = line.lines().last().unwrap_or("{}");
    Ok(Some(serde_json::from_str(last)?))
}
