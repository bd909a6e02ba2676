//! The commands' progress bars: one constructor ([`bar`]) and the templates they are drawn with.
//!
//! A bar draws on stderr when stderr is a terminal. Otherwise (a log file, a pipe) it prints a
//! plain line, without the bar or any terminal code, at most every [`PLAIN_EVERY`] and only once
//! the task has run that long (e.g. `skirt 12/60 frames  (20%), 31 seconds`), so short tasks print
//! nothing and long ones show they are alive. A bar never makes a command fail: a template indicatif refuses (a
//! mistake in the constants below, which the tests parse) falls back to indicatif's default
//! style.

use std::io::{IsTerminal, Write};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle, TermLike};

/// How often a bar prints its plain line when stderr is not a terminal.
pub const PLAIN_EVERY: Duration = Duration::from_secs(5);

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

/// A bar over `len` steps drawn with `template` (indicatif's syntax, e.g. [`FRAMES`]) on stderr;
/// when stderr is not a terminal, plain lines every [`PLAIN_EVERY`] instead ([`plain_template`]).
pub fn bar(len: usize, template: &str) -> ProgressBar {
    let (target, template) = if std::io::stderr().is_terminal() {
        (ProgressDrawTarget::stderr(), template.to_string())
    } else {
        let lines = PlainLines::new(PLAIN_EVERY, Box::new(std::io::stderr()));
        (
            ProgressDrawTarget::term_like_with_hz(Box::new(lines), 1),
            plain_template(template),
        )
    };
    let style = ProgressStyle::with_template(&template).map_or_else(
        |_| ProgressStyle::default_bar(),
        |s| s.progress_chars("=> "),
    );
    ProgressBar::with_draw_target(Some(len as u64), target).with_style(style)
}

/// `template` without its bar and with the share done and the time so far:
/// `{prefix} {pos}/{len} frames  {msg} ({percent}%), {elapsed}`.
fn plain_template(template: &str) -> String {
    let without_bar = template
        .replace("[{bar:30}] ", "")
        .replace("{prefix:>20}", "{prefix}");
    format!("{without_bar} ({{percent}}%), {{elapsed}}")
}

/// A [`TermLike`] that keeps what indicatif draws and writes it as one plain line (no cursor
/// movement, no padding) at most every `every`, the first once the bar is `every` old.
struct PlainLines {
    every: Duration,
    start: Instant,
    /// The text of the current draw, and when a line was last written.
    state: Mutex<(String, Option<Instant>)>,
    out: Mutex<Box<dyn Write + Send>>,
}

impl std::fmt::Debug for PlainLines {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlainLines")
            .field("every", &self.every)
            .finish_non_exhaustive()
    }
}

impl PlainLines {
    fn new(every: Duration, out: Box<dyn Write + Send>) -> Self {
        Self {
            every,
            start: Instant::now(),
            state: Mutex::new((String::new(), None)),
            out: Mutex::new(out),
        }
    }
}

impl TermLike for PlainLines {
    fn width(&self) -> u16 {
        // Wide enough that indicatif never wraps or cuts a line.
        1000
    }
    fn height(&self) -> u16 {
        1000
    }
    fn move_cursor_up(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_down(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_right(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_left(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn write_line(&self, s: &str) -> std::io::Result<()> {
        self.write_str(s)
    }
    fn write_str(&self, s: &str) -> std::io::Result<()> {
        // A poisoned lock only means another draw panicked: its text is still usable.
        let mut state = self
            .state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        state.0.push_str(s);
        Ok(())
    }
    fn clear_line(&self) -> std::io::Result<()> {
        Ok(())
    }
    fn flush(&self) -> std::io::Result<()> {
        let mut state = self
            .state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let text = std::mem::take(&mut state.0);
        let line = text.replace('\r', "");
        let line = line.trim();
        let now = Instant::now();
        let due = match state.1 {
            Some(last) => now.duration_since(last) >= self.every,
            None => now.duration_since(self.start) >= self.every,
        };
        if line.is_empty() || !due {
            return Ok(());
        }
        state.1 = Some(now);
        let mut out = self
            .out
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        writeln!(out, "{line}")?;
        out.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A shared buffer standing for stderr.
    #[derive(Clone, Default)]
    struct Shared(std::sync::Arc<Mutex<Vec<u8>>>);

    impl Write for Shared {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn off_a_terminal_a_bar_prints_plain_lines_only_once_it_has_run_long_enough() {
        let every = Duration::from_millis(200);
        let out = Shared::default();
        let lines = PlainLines::new(every, Box::new(out.clone()));
        let style = ProgressStyle::with_template(&plain_template(FRAMES)).unwrap();
        let bar = ProgressBar::with_draw_target(
            Some(60),
            ProgressDrawTarget::term_like_with_hz(Box::new(lines), 100),
        )
        .with_style(style)
        .with_prefix("scale data");
        bar.set_position(3);
        bar.tick();
        assert!(out.0.lock().unwrap().is_empty(), "nothing before `every`");
        std::thread::sleep(every + Duration::from_millis(50));
        bar.set_position(12);
        bar.tick();
        let text = String::from_utf8(out.0.lock().unwrap().clone()).unwrap();
        assert!(
            text.starts_with("scale data 12/60 frames") && text.contains("(20%), "),
            "{text:?}"
        );
        assert!(!text.contains('\u{1b}') && !text.contains('['), "{text:?}");
        assert_eq!(text.lines().count(), 1, "{text:?}");
    }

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
