//! Foundation benchmark: darts against libigl (Python bindings) and OpenMesh (C++) on the same meshes,
//! in one run, with ratios.
//!
//! Reads `data/makehuman/body_tpose.obj`, subdivides it with [`darts::mesh::subdivide::upsample`] to
//! levels 2 and 3 (214k and 856k vertices), writes each level as OBJ with darts' writer into
//! `target/bench/`, then times on those files (one untimed warm-up, then the median of `--repeats`):
//!
//! - darts: OBJ load + build (`read_mesh`, broken down into file read, parse and build), the cotangent
//!   Laplacian (rayon pool, and a one-thread pool), all one-rings (sum of neighbour ids, one thread),
//!   and mesh memory per vertex (`TriMesh::heap_bytes() / n`, cross-checked by a counting allocator);
//! - libigl: `bench/libigl_foundation.py` run with `$DARTS_ORACLE_PYTHON` (default
//!   `tests/oracle/.venv/bin/python`): `read_triangle_mesh`, `cotmatrix`, `cotmatrix_entries`;
//! - OpenMesh, if `target/bench/openmesh_foundation` exists (build it with `bench/build_openmesh.sh`,
//!   or point `$DARTS_OPENMESH_BIN` at it): OBJ read, all one-rings (`vv_range`), memory per vertex.
//!
//! Prints the tables and writes them as JSON to `target/bench/foundation.json`. Ratios are
//! `other / darts`: above 1 means darts is faster (or smaller).
//!
//! ```text
//! cargo run --release --example bench_foundation -- --repeats 3
//! ```

use std::alloc::{GlobalAlloc, Layout, System};
use std::error::Error;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use clap::Parser;
use darts::io::{obj, read_mesh, read_trimesh, write_trimesh};
use darts::linalg::triplets;
use darts::mesh::subdivide::upsample;
use darts::mesh::{cotan_laplacian, BuildOptions, TriMesh};
use serde_json::{json, Value};

/// Counts live heap bytes, to check `TriMesh::heap_bytes` against what was really allocated.
struct CountingAlloc;

static LIVE_BYTES: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards every call to the system allocator unchanged; only counts sizes.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = System.alloc(layout);
        if !p.is_null() {
            LIVE_BYTES.fetch_add(layout.size(), Ordering::Relaxed);
        }
        p
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = System.alloc_zeroed(layout);
        if !p.is_null() {
            LIVE_BYTES.fetch_add(layout.size(), Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout);
        LIVE_BYTES.fetch_sub(layout.size(), Ordering::Relaxed);
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = System.realloc(ptr, layout, new_size);
        if !p.is_null() {
            LIVE_BYTES.fetch_sub(layout.size(), Ordering::Relaxed);
            LIVE_BYTES.fetch_add(new_size, Ordering::Relaxed);
        }
        p
    }
}

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

/// darts vs libigl and OpenMesh on subdivided MakeHuman bodies.
#[derive(Parser, Debug)]
struct Args {
    /// Timed runs per measurement (after one untimed warm-up); the median is reported.
    #[arg(long, default_value_t = 5)]
    repeats: usize,
    /// Subdivision levels to benchmark.
    #[arg(long, value_delimiter = ',', default_value = "2,3")]
    levels: Vec<usize>,
    /// Base mesh (relative paths are taken from the crate root).
    #[arg(long, default_value = "data/makehuman/body_tpose.obj")]
    input: PathBuf,
    /// Output directory for the OBJ files and foundation.json (default: <crate>/target/bench).
    #[arg(long)]
    out_dir: Option<PathBuf>,
    /// Skip the libigl oracle.
    #[arg(long)]
    no_libigl: bool,
    /// Skip the OpenMesh oracle.
    #[arg(long)]
    no_openmesh: bool,
}

fn crate_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn from_root(p: &Path) -> PathBuf {
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        crate_root().join(p)
    }
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// One measured operation: median and all runs, in milliseconds.
struct Timing {
    median_ms: f64,
    all_ms: Vec<f64>,
}

impl Timing {
    fn to_json(&self) -> Value {
        json!({"median_ms": self.median_ms, "all_ms": self.all_ms})
    }
}

/// Runs `f` once untimed, then `repeats` times timed; the previous result is dropped before the
/// clock starts. Returns the last result and the timings.
fn timed<T>(repeats: usize, mut f: impl FnMut() -> T) -> (T, Timing) {
    let mut last = black_box(f());
    let mut all_ms = Vec::with_capacity(repeats);
    for _ in 0..repeats {
        drop(last);
        let t0 = Instant::now();
        last = black_box(f());
        all_ms.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    let median_ms = median(&all_ms);
    (last, Timing { median_ms, all_ms })
}

/// Sum of the neighbour ids over every one-ring, single-threaded.
fn one_ring_sum(mesh: &TriMesh) -> u64 {
    let c = &mesh.connectivity;
    let mut sum = 0u64;
    for v in c.vertices() {
        for w in c.one_ring(v) {
            sum += u64::from(w.0);
        }
    }
    sum
}

/// What darts measured on one file.
struct DartsResult {
    vertices: usize,
    faces: usize,
    edges: usize,
    read: Timing,
    read_file: Timing,
    parse: Timing,
    build: Timing,
    laplacian: Timing,
    laplacian_1t: Timing,
    one_rings: Timing,
    one_ring_checksum: u64,
    heap_bytes: usize,
    allocated_bytes: usize,
    nnz: usize,
    trace: f64,
    abs_sum: f64,
}

fn bench_darts(path: &Path, repeats: usize) -> Result<DartsResult, Box<dyn Error>> {
    // Memory: live heap held by a freshly loaded mesh, against what heap_bytes reports.
    let before = LIVE_BYTES.load(Ordering::SeqCst);
    let probe = read_trimesh(path)?;
    let allocated_bytes = LIVE_BYTES.load(Ordering::SeqCst).saturating_sub(before);
    let heap_bytes = probe.heap_bytes();
    drop(probe);

    let (built, read) = timed(repeats, || read_mesh(path, BuildOptions::default()));
    let mesh = built?.mesh;
    // Where the load time goes: file read, OBJ parse, validation + half-edge build.
    let (bytes, read_file) = timed(repeats, || std::fs::read(path));
    let bytes = bytes?;
    let (file, parse) = timed(repeats, || obj::parse_obj(path, &bytes));
    let file = file?;
    let (_, build) = timed(repeats, || file.to_mesh(path, BuildOptions::default()));

    let (lap, laplacian) = timed(repeats, || cotan_laplacian(&mesh));
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let (_, laplacian_1t) = pool.install(|| timed(repeats, || cotan_laplacian(&mesh)));
    let (sum, one_rings) = timed(repeats, || one_ring_sum(black_box(&mesh)));

    let (mut trace, mut abs_sum) = (0.0, 0.0);
    for (i, j, v) in triplets(&lap) {
        if i == j {
            trace += v;
        }
        abs_sum += v.abs();
    }
    Ok(DartsResult {
        vertices: mesh.n_vertices(),
        faces: mesh.n_faces(),
        edges: mesh.n_edges(),
        read,
        read_file,
        parse,
        build,
        laplacian,
        laplacian_1t,
        one_rings,
        one_ring_checksum: sum,
        heap_bytes,
        allocated_bytes,
        nnz: lap.compute_nnz(),
        trace,
        abs_sum,
    })
}

/// Runs an oracle and parses the JSON it prints; `Err` carries a one-line reason.
fn run_oracle(mut cmd: Command, what: &str) -> Result<Value, String> {
    let t0 = Instant::now();
    let out = cmd
        .output()
        .map_err(|e| format!("{what}: cannot start {:?}: {e}", cmd.get_program()))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let tail: Vec<&str> = err.lines().rev().take(5).collect();
        return Err(format!(
            "{what} failed ({}): {}",
            out.status,
            tail.into_iter().rev().collect::<Vec<_>>().join(" | ")
        ));
    }
    let v: Value = serde_json::from_slice(&out.stdout)
        .map_err(|e| format!("{what}: output is not JSON: {e}"))?;
    eprintln!("  {what} finished in {:.1} s", t0.elapsed().as_secs_f64());
    Ok(v)
}

/// The oracle's entry for the mesh at `index`, checked to be for `path`.
fn oracle_mesh<'a>(oracle: &'a Option<Value>, index: usize, path: &Path) -> Option<&'a Value> {
    let m = oracle.as_ref()?.get("meshes")?.get(index)?;
    (m.get("path")?.as_str()? == path.to_string_lossy()).then_some(m)
}

fn num(v: Option<&Value>, key: &str) -> Option<f64> {
    v?.get(key)?.as_f64()
}

fn fmt_ms(x: Option<f64>) -> String {
    match x {
        Some(x) if x >= 100.0 => format!("{x:.0}"),
        Some(x) if x >= 10.0 => format!("{x:.1}"),
        Some(x) => format!("{x:.2}"),
        None => "n/a".into(),
    }
}

fn fmt_ratio(other: Option<f64>, darts: f64) -> String {
    match other {
        Some(o) if darts > 0.0 => format!("{:.2}x", o / darts),
        _ => "n/a".into(),
    }
}

fn ratio(other: Option<f64>, darts: f64) -> Option<f64> {
    other.filter(|_| darts > 0.0).map(|o| o / darts)
}

fn thousands(n: usize) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    out
}

fn main() -> Result<(), Box<dyn Error>> {
    let args = Args::parse();
    let repeats = args.repeats.max(1);
    let out_dir = args
        .out_dir
        .as_deref()
        .map(from_root)
        .unwrap_or_else(|| crate_root().join("target/bench"));
    std::fs::create_dir_all(&out_dir)?;
    let input = from_root(&args.input);
    let mut levels = args.levels.clone();
    levels.sort_unstable();
    levels.dedup();

    // 1. Meshes: subdivide the base body and write every level with darts' OBJ writer.
    let base = read_trimesh(&input)?;
    eprintln!(
        "base {}: {} vertices, {} triangles",
        input.display(),
        thousands(base.n_vertices()),
        thousands(base.n_faces())
    );
    let stem = input
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "mesh".into());
    let stem = stem.strip_suffix("_tpose").unwrap_or(&stem).to_string();
    let mut files: Vec<(String, PathBuf)> = Vec::new();
    let (mut current, mut at) = (base, 0usize);
    for &level in &levels {
        let t0 = Instant::now();
        current = upsample(&current, level - at)?;
        at = level;
        let up_s = t0.elapsed().as_secs_f64();
        let name = format!("{stem}_l{level}");
        let path = out_dir.join(format!("{name}.obj"));
        let t0 = Instant::now();
        write_trimesh(&path, &current)?;
        eprintln!(
            "level {level}: {} vertices, {} triangles; upsample {:.2} s, wrote {} ({:.1} MB) in {:.2} s",
            thousands(current.n_vertices()),
            thousands(current.n_faces()),
            up_s,
            path.display(),
            std::fs::metadata(&path)?.len() as f64 / 1e6,
            t0.elapsed().as_secs_f64()
        );
        files.push((name, path));
    }
    drop(current);

    // 2. darts.
    let threads = rayon::current_num_threads();
    let mut darts = Vec::new();
    for (name, path) in &files {
        eprintln!("darts: {name} ...");
        darts.push(bench_darts(path, repeats)?);
    }

    // 3. Oracles, one process each over all files (after darts, so nothing runs concurrently).
    let paths: Vec<&Path> = files.iter().map(|(_, p)| p.as_path()).collect();
    let mut notes: Vec<String> = Vec::new();
    let libigl = if args.no_libigl {
        notes.push("libigl: skipped (--no-libigl)".into());
        None
    } else {
        let python = std::env::var_os("DARTS_ORACLE_PYTHON")
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from("tests/oracle/.venv/bin/python"));
        let python = if python.components().count() > 1 {
            from_root(&python)
        } else {
            python // a bare name such as `python3`: looked up on PATH
        };
        let mut cmd = Command::new(&python);
        cmd.arg(crate_root().join("bench/libigl_foundation.py"))
            .arg("--repeats")
            .arg(repeats.to_string())
            .args(&paths);
        eprintln!(
            "libigl: {} bench/libigl_foundation.py ...",
            python.display()
        );
        match run_oracle(cmd, "libigl oracle") {
            Ok(v) => Some(v),
            Err(e) => {
                notes.push(e);
                None
            }
        }
    };
    let openmesh = if args.no_openmesh {
        notes.push("OpenMesh: skipped (--no-openmesh)".into());
        None
    } else {
        let bin = std::env::var_os("DARTS_OPENMESH_BIN")
            .map(|p| from_root(Path::new(&p)))
            .unwrap_or_else(|| crate_root().join("target/bench/openmesh_foundation"));
        if bin.is_file() {
            let mut cmd = Command::new(&bin);
            cmd.arg("--repeats").arg(repeats.to_string()).args(&paths);
            eprintln!("OpenMesh: {} ...", bin.display());
            match run_oracle(cmd, "OpenMesh oracle") {
                Ok(v) => Some(v),
                Err(e) => {
                    notes.push(e);
                    None
                }
            }
        } else {
            notes.push(format!(
                "OpenMesh: {} not found; build it with bench/build_openmesh.sh",
                bin.display()
            ));
            None
        }
    };

    // 4. Tables.
    let mut rows: Vec<Value> = Vec::new();
    let mut checks: Vec<String> = Vec::new();
    let mut meshes_json: Vec<Value> = Vec::new();
    println!();
    println!(
        "Foundation benchmark: median of {repeats} runs after 1 warm-up; darts Laplacian on {threads} \
         rayon threads (1-thread figure in brackets); ratio = other / darts, > 1 means darts is faster"
    );
    println!();
    println!(
        "{:<9} {:>9}  {:<20} {:>16} {:>10} {:>13}",
        "mesh", "vertices", "operation", "darts ms", "libigl ms", "libigl/darts"
    );
    for (k, ((name, path), d)) in files.iter().zip(&darts).enumerate() {
        let ig = oracle_mesh(&libigl, k, path);
        let om = oracle_mesh(&openmesh, k, path);
        let ig_read = num(ig, "read_ms");
        let ig_lap = num(ig, "cotmatrix_ms");
        println!(
            "{:<9} {:>9}  {:<20} {:>16} {:>10} {:>13}",
            name,
            thousands(d.vertices),
            "OBJ load + build",
            fmt_ms(Some(d.read.median_ms)),
            fmt_ms(ig_read),
            fmt_ratio(ig_read, d.read.median_ms)
        );
        println!(
            "{:<9} {:>9}  {:<20} {:>16} {:>10} {:>13}",
            name,
            thousands(d.vertices),
            "cotan Laplacian",
            format!(
                "{} [{}]",
                fmt_ms(Some(d.laplacian.median_ms)),
                fmt_ms(Some(d.laplacian_1t.median_ms))
            ),
            fmt_ms(ig_lap),
            fmt_ratio(ig_lap, d.laplacian.median_ms)
        );
        for (op, darts_ms, other_ms) in [
            ("obj_load", d.read.median_ms, ig_read),
            ("cotan_laplacian", d.laplacian.median_ms, ig_lap),
        ] {
            rows.push(json!({"mesh": name, "vertices": d.vertices, "operation": op, "other": "libigl",
                "darts_ms": darts_ms, "other_ms": other_ms, "ratio_other_over_darts": ratio(other_ms, darts_ms)}));
        }
        rows.push(
            json!({"mesh": name, "vertices": d.vertices, "operation": "cotan_laplacian_1_thread",
            "other": "libigl", "darts_ms": d.laplacian_1t.median_ms, "other_ms": ig_lap,
            "ratio_other_over_darts": ratio(ig_lap, d.laplacian_1t.median_ms)}),
        );

        if let Some(ig) = ig {
            let nv = ig.get("vertices").and_then(Value::as_u64).unwrap_or(0) as usize;
            let nnz = ig.get("nnz").and_then(Value::as_u64).unwrap_or(0) as usize;
            let tr = num(Some(ig), "trace").unwrap_or(f64::NAN);
            let abs = num(Some(ig), "abs_sum").unwrap_or(f64::NAN);
            checks.push(format!(
                "{name}: libigl V={} nnz={} vs darts V={} nnz={}; trace rel. diff {:.1e}, sum|L| rel. diff {:.1e}",
                thousands(nv),
                thousands(nnz),
                thousands(d.vertices),
                thousands(d.nnz),
                ((tr - d.trace) / d.trace).abs(),
                ((abs - d.abs_sum) / d.abs_sum).abs()
            ));
        }
        if let Some(om) = om {
            let cs = om.get("one_rings_checksum").and_then(Value::as_u64);
            checks.push(format!(
                "{name}: one-ring checksum darts {} OpenMesh {} ({})",
                d.one_ring_checksum,
                cs.map_or("n/a".into(), |c| c.to_string()),
                if cs == Some(d.one_ring_checksum) {
                    "equal"
                } else {
                    "DIFFERENT"
                }
            ));
        }
        meshes_json.push(json!({
            "mesh": name, "path": path, "vertices": d.vertices, "edges": d.edges, "faces": d.faces,
            "darts": {
                "obj_load": d.read.to_json(),
                "obj_load_breakdown": {"read_file": d.read_file.to_json(), "parse_obj": d.parse.to_json(),
                    "build": d.build.to_json()},
                "cotan_laplacian": d.laplacian.to_json(),
                "cotan_laplacian_1_thread": d.laplacian_1t.to_json(),
                "rayon_threads": threads,
                "one_rings": d.one_rings.to_json(),
                "one_ring_checksum": d.one_ring_checksum,
                "heap_bytes": d.heap_bytes,
                "heap_bytes_per_vertex": d.heap_bytes as f64 / d.vertices as f64,
                "allocator_bytes": d.allocated_bytes,
                "laplacian_nnz": d.nnz, "laplacian_trace": d.trace, "laplacian_abs_sum": d.abs_sum,
            },
            "libigl": ig, "openmesh": om,
        }));
    }

    println!();
    println!(
        "{:<9} {:>9}  {:<20} {:>16} {:>11} {:>15}",
        "mesh", "vertices", "operation", "darts", "OpenMesh", "OpenMesh/darts"
    );
    for (k, ((name, path), d)) in files.iter().zip(&darts).enumerate() {
        let om = oracle_mesh(&openmesh, k, path);
        let om_read = num(om, "read_ms");
        let om_ring = num(om, "one_rings_ms");
        let per_v = |b: Option<f64>| b.map(|b| b / d.vertices as f64);
        let darts_bpv = d.heap_bytes as f64 / d.vertices as f64;
        let om_bpv = per_v(num(om, "heap_bytes"));
        for (label, op, darts_v, other, unit) in [
            (
                "OBJ load + build",
                "obj_load",
                d.read.median_ms,
                om_read,
                "ms",
            ),
            (
                "all one-rings",
                "one_rings",
                d.one_rings.median_ms,
                om_ring,
                "ms",
            ),
            (
                "heap bytes / vertex",
                "heap_bytes_per_vertex",
                darts_bpv,
                om_bpv,
                "B",
            ),
        ] {
            println!(
                "{:<9} {:>9}  {:<20} {:>16} {:>11} {:>15}",
                name,
                thousands(d.vertices),
                label,
                format!("{} {unit}", fmt_ms(Some(darts_v))),
                other.map_or("n/a".into(), |o| format!("{} {unit}", fmt_ms(Some(o)))),
                fmt_ratio(other, darts_v)
            );
            rows.push(
                json!({"mesh": name, "vertices": d.vertices, "operation": op, "other": "openmesh",
                "darts": darts_v, "other_value": other, "unit": unit,
                "ratio_other_over_darts": ratio(other, darts_v)}),
            );
        }
    }

    println!();
    println!("Where the darts time goes (median ms):");
    for ((name, _), d) in files.iter().zip(&darts) {
        println!(
            "  {name}: load {} = read file {} + parse OBJ {} + build {};  one-rings {}",
            fmt_ms(Some(d.read.median_ms)),
            fmt_ms(Some(d.read_file.median_ms)),
            fmt_ms(Some(d.parse.median_ms)),
            fmt_ms(Some(d.build.median_ms)),
            fmt_ms(Some(d.one_rings.median_ms)),
        );
    }
    println!("Memory per vertex (bytes):");
    for (k, ((name, path), d)) in files.iter().zip(&darts).enumerate() {
        let n = d.vertices as f64;
        let om = oracle_mesh(&openmesh, k, path);
        let om_part = |key: &str| num(om, key).map_or("n/a".into(), |b| format!("{:.1}", b / n));
        println!(
            "  {name}: darts heap_bytes {:.1} (allocator-counted {:.1});  OpenMesh live heap {}, RSS growth {}, computed sizes {}",
            d.heap_bytes as f64 / n,
            d.allocated_bytes as f64 / n,
            om_part("heap_bytes"),
            om_part("rss_bytes"),
            om_part("computed_bytes"),
        );
    }
    if libigl.is_some() {
        println!("libigl cotmatrix vs cotmatrix_entries alone (median ms):");
        for (k, (name, path)) in files.iter().enumerate() {
            let m = oracle_mesh(&libigl, k, path);
            println!(
                "  {name}: cotmatrix {} of which per-face cotangents (cotmatrix_entries) {}",
                fmt_ms(num(m, "cotmatrix_ms")),
                fmt_ms(num(m, "cotmatrix_entries_ms"))
            );
        }
    }
    if !checks.is_empty() {
        println!("Checks:");
        for c in &checks {
            println!("  {c}");
        }
    }
    for n in &notes {
        println!("note: {n}");
    }

    let report = json!({
        "benchmark": "foundation",
        "input": input,
        "levels": levels,
        "repeats": repeats,
        "warmup": 1,
        "rayon_threads": threads,
        "ratio": "other / darts (> 1: darts faster or smaller)",
        "libigl_version": libigl.as_ref().and_then(|v| v.get("version")).cloned(),
        "openmesh_version": openmesh.as_ref().and_then(|v| v.get("version")).cloned(),
        "openmesh_memory_method": openmesh.as_ref().and_then(|v| v.get("memory_method")).cloned(),
        "rows": rows,
        "meshes": meshes_json,
        "checks": checks,
        "notes": notes,
    });
    let json_path = out_dir.join("foundation.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&report)? + "\n")?;
    println!("wrote {}", json_path.display());
    Ok(())
}
