//! Sub-commands of the `darts` tool.

mod animate;
mod args;
mod deform;
mod fit;
mod info;
mod laplacian;
mod names;
mod progress;
mod ranges;
#[cfg(feature = "nets")]
mod reconstruct;
#[cfg(feature = "nets")]
mod regress;
#[cfg(feature = "nets")]
mod scale;
mod simulate;
mod templates;

use std::path::PathBuf;

use clap::{Parser, Subcommand};

/// darts: half-edge meshes, cotangent Laplacians and ARAP for garment templates.
#[derive(Parser, Debug)]
#[command(name = "darts", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Print counts, boundary loops, components, genus, bounds and every validation problem of a mesh.
    Info {
        /// Mesh file: OBJ, OFF or PLY (ASCII or binary).
        #[arg(value_parser = InputPath)]
        mesh: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Write the cotangent Laplacian (libigl convention) and optionally the mass matrix as Matrix Market.
    Laplacian {
        /// Mesh file: OBJ, OFF or PLY (ASCII or binary).
        #[arg(value_parser = InputPath)]
        mesh: PathBuf,
        /// Output .mtx file for L.
        #[arg(short, long)]
        output: PathBuf,
        /// Output .mtx file for the diagonal mass matrix.
        #[arg(long)]
        mass: Option<PathBuf>,
        /// Mass matrix kind.
        #[arg(long, default_value = "voronoi", value_parser = names::named::<darts::mesh::MassKind>())]
        mass_kind: darts::mesh::MassKind,
    },
    /// Deform a mesh with ARAP so handle vertices reach their targets.
    Deform(deform::DeformArgs),
    /// Fit a garment template to target feature lines and a prior.
    Fit(fit::FitArgs),
    /// Synthetic benchmark: fit every template to warped ground truth and report chamfer distances.
    EvalFit(fit::EvalArgs),
    /// Run the bundled demo: fit three garments to the body, then the ARAP examples (cactus, body).
    Demo {
        /// Output folder.
        #[arg(short, long, default_value = "out/demo")]
        output: PathBuf,
        /// Also print every ARAP iteration's energy (by default one line per deformation).
        #[arg(short, long)]
        verbose: bool,
        /// Write into an output folder that holds another run's outputs (its files are replaced).
        #[arg(long)]
        force: bool,
    },
    /// Animate a garment with a BVH clip: skinned OBJ frames, a glTF, a simulation set-up, and an
    /// optional per-frame ARAP pass that pushes the garment out of the body.
    Animate(animate::AnimateArgs),
    /// Simulate a garment over a clip (projective dynamics cloth): `simulation.json` from
    /// `darts animate` in, OBJ frames, a point cache, a glTF, a report and a picture out.
    Simulate(simulate::SimulateArgs),
    /// Build, render or list the garment template library.
    Templates {
        #[command(subcommand)]
        action: templates::TemplatesAction,
    },
    /// The SCALE plug-in: inference on the bundled body, training data.
    #[cfg(feature = "nets")]
    Scale {
        #[command(subcommand)]
        action: scale::ScaleAction,
    },
    /// The feature-line regressor plug-in: its synthetic dataset, training, evaluation, prediction.
    #[cfg(feature = "nets")]
    Regress {
        #[command(subcommand)]
        action: regress::RegressAction,
    },
    /// One garment image and its camera to a fitted template: classify, regress the feature
    /// lines, fit the template to them over the body, matched to the silhouette.
    #[cfg(feature = "nets")]
    Reconstruct(reconstruct::ReconstructArgs),
    /// Triangulate a mesh (darts' rule) and write it as OBJ, OFF or PLY.
    Convert {
        /// Mesh file: OBJ, OFF or PLY (ASCII or binary).
        #[arg(value_parser = InputPath)]
        input: PathBuf,
        /// Output file; the format follows the extension.
        output: PathBuf,
        /// Write PLY as ASCII instead of binary.
        #[arg(long)]
        ascii: bool,
    },
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> darts::Result<()> {
    match cli.command {
        Command::Info { mesh, json } => info::run(&mesh, json),
        Command::Laplacian {
            mesh,
            output,
            mass,
            mass_kind,
        } => laplacian::run(&mesh, &output, mass.as_deref(), mass_kind),
        Command::Deform(args) => deform::run(&args),
        Command::Fit(args) => fit::run(&args).map(|_| ()),
        Command::EvalFit(args) => fit::eval(&args),
        Command::Demo {
            output,
            verbose,
            force,
        } => {
            // The folder whose data/ has the bundled body ($DARTS_DATA, the working folder, the
            // installation's, the source tree's), as --root finds it.
            let Ok(root) = root_path(".");
            let root = root.as_path();
            darts::io::atomic::check_files(&[("-o/--output", output.as_path())], &[])?;
            darts::io::atomic::check_run_folder("-o/--output", &output, &["fits.png"], force)?;
            // Every output of the demo appears at the end, all together, or none does.
            let mut tx = darts::io::atomic::Transaction::new();
            let overview = fit::demo(&mut tx, root, &output)?;
            deform::demo(&mut tx, root, &output.join("arap"), verbose)?;
            tx.commit()?;
            println!(
                "demo: fitted garments in {} (overview {})",
                output.display(),
                overview.display()
            );
            Ok(())
        }
        Command::Animate(args) => animate::run(&args).map(|_| ()),
        Command::Simulate(args) => simulate::run(&args).map(|_| ()),
        Command::Templates { action } => templates::run(&action),
        #[cfg(feature = "nets")]
        Command::Scale { action } => scale::run(&action),
        #[cfg(feature = "nets")]
        Command::Regress { action } => regress::run(&action),
        #[cfg(feature = "nets")]
        Command::Reconstruct(args) => reconstruct::run(&args),
        Command::Convert {
            input,
            output,
            ascii,
        } => laplacian::convert(&input, &output, ascii),
    }
}

/// Parses a `--root` option (a folder holding `data/`): the folder given when its `data/` has the
/// bundled body; for the default `.` without one, [`darts::io::bundled::repository_root`] (the
/// installation's, the source tree's); otherwise the folder given, whose missing files the errors
/// then name.
fn root_path(s: &str) -> Result<PathBuf, std::convert::Infallible> {
    let given = PathBuf::from(s);
    if s != "."
        || given
            .join("data")
            .join(darts::io::bundled::BODY_FILE)
            .exists()
    {
        return Ok(given);
    }
    Ok(darts::io::bundled::repository_root().unwrap_or(given))
}

/// The parser of every input path option: the file from the working folder, or for a path under
/// `data/` from the bundled data folders ([`darts::io::bundled::locate`]: `$DARTS_DATA`, beside
/// the executable, the source tree); refused, naming the option and every place looked, when
/// found nowhere.
#[derive(Clone, Copy, Debug)]
struct InputPath;

impl clap::builder::TypedValueParser for InputPath {
    type Value = PathBuf;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> Result<PathBuf, clap::Error> {
        let option = arg.map_or_else(|| "input".to_string(), option_name);
        darts::io::bundled::locate(&option, std::path::Path::new(value)).map_err(|e| {
            clap::Error::raw(clap::error::ErrorKind::ValueValidation, format!("{e}\n"))
                .with_cmd(cmd)
        })
    }
}

/// How an error names `arg`: `--long`, or `<VALUE>` for a positional argument.
fn option_name(arg: &clap::Arg) -> String {
    if let Some(long) = arg.get_long() {
        return format!("--{long}");
    }
    let value = arg
        .get_value_names()
        .and_then(|names| names.first())
        .map_or_else(|| arg.get_id().as_str().to_uppercase(), ToString::to_string);
    format!("<{value}>")
}
