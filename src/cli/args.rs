//! Argument groups shared by several commands, each flattened into them with
//! `#[command(flatten)]`: when a fit stops ([`StopArgs`], with the defaults of the command's own
//! fit) and the folder holding `data/` ([`RootArg`]).

use std::marker::PhantomData;
#[cfg(feature = "nets")]
use std::path::{Path, PathBuf};

use darts::fit::FitOptions;

use super::ranges;

/// The fit a command's [`StopArgs`] stop: the defaults of `--iters` and `--tol`, and their help.
pub trait StopDefaults {
    /// The command's fit options before its own fields: `max_iterations` and `tolerance` are the
    /// defaults of `--iters` and `--tol`, and [`StopArgs::options`] starts from them.
    fn options() -> FitOptions;
    /// The help of `--iters`.
    const ITERS_HELP: &'static str;
    /// The help of `--tol`.
    const TOL_HELP: &'static str;
}

/// When a fit stops: `--iters` (an iteration cap) and `--tol` (a relative energy decrease), with
/// the defaults and help of `D`.
///
/// Its [`clap::Args`] is written out rather than derived: the derive keeps a `default_value_t` in
/// a `static`, which every instantiation of a generic struct shares, so the first command built
/// would give its defaults to the others.
#[derive(Clone, Debug)]
pub struct StopArgs<D> {
    /// Iteration cap.
    pub iters: usize,
    /// Stop when the energy decreased by less than this, relatively, over the fit's window.
    pub tol: f64,
    defaults: PhantomData<D>,
}

impl<D: StopDefaults> StopArgs<D> {
    /// The fit options of `D` with this iteration cap and tolerance.
    pub fn options(&self) -> FitOptions {
        FitOptions {
            max_iterations: self.iters,
            tolerance: self.tol,
            ..D::options()
        }
    }
}

impl<D: StopDefaults> clap::Args for StopArgs<D> {
    fn augment_args(cmd: clap::Command) -> clap::Command {
        let defaults = D::options();
        let iters = defaults.max_iterations.to_string();
        cmd.arg(option("iters", "ITERS", D::ITERS_HELP, iters).value_parser(ranges::iterations))
            .arg(
                option("tol", "TOL", D::TOL_HELP, defaults.tolerance.to_string())
                    .value_parser(ranges::non_negative),
            )
    }

    fn augment_args_for_update(cmd: clap::Command) -> clap::Command {
        Self::augment_args(cmd)
    }
}

/// The option `--<id> <VALUE_NAME>` with `help` and `default` (what the derive makes of a field).
fn option(
    id: &'static str,
    value_name: &'static str,
    help: &'static str,
    default: String,
) -> clap::Arg {
    clap::Arg::new(id)
        .long(id)
        .value_name(value_name)
        .default_value(default)
        .help(help)
}

impl<D> clap::FromArgMatches for StopArgs<D> {
    fn from_arg_matches(matches: &clap::ArgMatches) -> Result<Self, clap::Error> {
        Ok(Self {
            iters: given(matches, "iters")?,
            tol: given(matches, "tol")?,
            defaults: PhantomData,
        })
    }

    fn update_from_arg_matches(&mut self, matches: &clap::ArgMatches) -> Result<(), clap::Error> {
        if let Some(&iters) = matches.get_one("iters") {
            self.iters = iters;
        }
        if let Some(&tol) = matches.get_one("tol") {
            self.tol = tol;
        }
        Ok(())
    }
}

/// The value of option `id`, which has a default (so it is always there once parsed).
fn given<T: Copy + Send + Sync + 'static>(
    matches: &clap::ArgMatches,
    id: &str,
) -> Result<T, clap::Error> {
    matches.get_one::<T>(id).copied().ok_or_else(|| {
        clap::Error::raw(
            clap::error::ErrorKind::MissingRequiredArgument,
            format!("the following required argument was not provided: --{id}"),
        )
    })
}

/// `--root`: the folder holding `data/`, found as [`super::root_path`] says. Dereferences to
/// the folder.
#[cfg(feature = "nets")]
#[derive(clap::Args, Clone, Debug)]
pub struct RootArg {
    /// The folder holding data/ (body, rig, weights, clip, templates); by default the working
    /// folder when its data/ has the body, else the installation's or the source tree's.
    #[arg(long, default_value = ".", value_parser = super::root_path)]
    pub root: PathBuf,
}

#[cfg(feature = "nets")]
impl std::ops::Deref for RootArg {
    type Target = Path;

    fn deref(&self) -> &Path {
        &self.root
    }
}

#[cfg(feature = "nets")]
impl AsRef<Path> for RootArg {
    fn as_ref(&self) -> &Path {
        &self.root
    }
}
