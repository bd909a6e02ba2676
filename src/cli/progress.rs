//! The commands' progress bars: one constructor ([`bar`]) and the templates they are drawn with.
//!
//! A bar draws on stderr when stderr is a terminal and is hidden otherwise, so a log file or a
//! pipe gets no bar lines. A bar never makes a command fail: a template indicatif refuses (a
//! mistake in the constants below, which the tests parse) falls back to indicatif's default
//! style.

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Iterations of a fit, its energy as message.
pub const EVALUATIONS: &str = "{prefix:>20} [{bar:30}] {pos}/{len} evaluations  E = {msg}";

/// Frames of an animation or a simulation, a figure of the last frame as message.
pub const FRAMES: &str = "{prefix:>20} [{bar:30}] {pos}/{len} frames  {msg}";

/// The garment categories of `darts eval-fit`, the one being fitted as message.
pub const CATEGORIES: &str = "{prefix:>20} [{bar:30}] {pos}/{len} categories  {msg}";

/// The samples `darts regress data` renders.
#[cfg(feature = "nets")]
pub const REGRESS_DATA: &str = "regress data [{bar:30}] {pos}/{len} samples ({per_sec}, eta {eta})";

/// The samples of a dataset split being read.
#[cfg(feature = "nets")]
pub const READING_SAMPLES: &str = "reading samples [{bar:30}] {pos}/{len}";

/// The steps of `darts regress train`, the losses as message.
#[cfg(feature = "nets")]
pub const REGRESS_TRAIN: &str =
    "regress train [{bar:30}] step {pos}/{len} ({per_sec}, eta {eta}) {msg}";

/// The samples of `darts regress eval-reconstruct`.
#[cfg(feature = "nets")]
pub const EVAL_RECONSTRUCT: &str = "eval-reconstruct [{bar:30}] {pos}/{len} samples (eta {eta})";

/// The steps of `darts scale train`, the losses as message.
#[cfg(feature = "nets")]
pub const SCALE_TRAIN: &str = "{prefix} [{bar:30}] {pos}/{len} steps {msg} ({elapsed}, eta {eta})";

/// A bar over `len` steps drawn with `template` (indicatif's syntax, e.g. [`FRAMES`]) on stderr,
/// hidden when stderr is not a terminal.
pub fn bar(len: usize, template: &str) -> ProgressBar {
    let target = if std::io::stderr().is_terminal() {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    };
    let style = ProgressStyle::with_template(template).map_or_else(
        |_| ProgressStyle::default_bar(),
        |s| s.progress_chars("=> "),
    );
    ProgressBar::with_draw_target(Some(len as u64), target).with_style(style)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_template_parses() {
        let mut templates = vec![EVALUATIONS, FRAMES, CATEGORIES];
        #[cfg(feature = "nets")]
        templates.extend([
            REGRESS_DATA,
            READING_SAMPLES,
            REGRESS_TRAIN,
            EVAL_RECONSTRUCT,
            SCALE_TRAIN,
        ]);
        for t in templates {
            assert!(ProgressStyle::with_template(t).is_ok(), "{t}");
        }
    }

    #[test]
    fn a_bad_template_still_gives_a_bar() {
        let b = bar(3, "{unclosed");
        b.inc(2);
        assert_eq!(b.position(), 2);
        assert_eq!(b.length(), Some(3));
    }
}
