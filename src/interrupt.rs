//! A caller's request to stop a long computation early (Ctrl-C in an embedding interpreter, a
//! deadline, a cancelled job).
//!
//! Long loops ([`crate::arap::Arap::solve`], [`crate::fit::fit`]) ask an [`Interrupt`] once per
//! iteration; when it answers `true` they stop and return their module's `Interrupted` error with
//! the iterations done, leaving the positions at the last iterate.

use std::fmt;
use std::sync::Arc;

/// A shared predicate that answers "stop now?"; cheap to clone.
///
/// ```
/// use std::sync::atomic::{AtomicBool, Ordering};
/// use std::sync::Arc;
/// let flag = Arc::new(AtomicBool::new(false));
/// let seen = flag.clone();
/// let stop = darts::interrupt::Interrupt::new(move || seen.load(Ordering::Relaxed));
/// assert!(!stop.requested());
/// flag.store(true, Ordering::Relaxed);
/// assert!(stop.requested());
/// ```
#[derive(Clone)]
pub struct Interrupt(Arc<dyn Fn() -> bool + Send + Sync>);

impl Interrupt {
    /// Wraps `check`, which is called once per iteration of the loops that take it (so it should
    /// cost microseconds, not milliseconds).
    pub fn new(check: impl Fn() -> bool + Send + Sync + 'static) -> Self {
        Self(Arc::new(check))
    }

    /// Whether the caller asks to stop.
    pub fn requested(&self) -> bool {
        (self.0)()
    }
}

impl fmt::Debug for Interrupt {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("Interrupt(..)")
    }
}
