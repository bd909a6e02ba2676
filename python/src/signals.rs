//! Ctrl-C during a long call: the computation runs without the GIL and asks, between iterations,
//! whether Python has a signal pending; the pending exception (`KeyboardInterrupt`) is raised once
//! the call returns.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use darts::interrupt::Interrupt;
use pyo3::prelude::*;

/// Python's signal handlers are run at most this often (each check takes the GIL briefly).
const EVERY: Duration = Duration::from_millis(20);

/// A signal check for one call, and the exception it caught.
pub struct Signals {
    caught: Arc<Mutex<Option<PyErr>>>,
    interrupt: Interrupt,
}

impl Signals {
    /// A fresh check (nothing caught).
    pub fn new() -> Self {
        let caught: Arc<Mutex<Option<PyErr>>> = Arc::default();
        let seen = caught.clone();
        let last = Mutex::new(Instant::now());
        let interrupt = Interrupt::new(move || {
            let mut last = last.lock().unwrap_or_else(|p| p.into_inner());
            if last.elapsed() < EVERY {
                return false;
            }
            *last = Instant::now();
            Python::attach(|py| match py.check_signals() {
                Ok(()) => false,
                Err(e) => {
                    *seen.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
                    true
                }
            })
        });
        Self { caught, interrupt }
    }

    /// The interrupt to give the computation.
    pub fn interrupt(&self) -> Interrupt {
        self.interrupt.clone()
    }

    /// The result of the call, or the caught exception when a signal handler raised one (it wins:
    /// the computation stopped because of it).
    pub fn finish<T>(self, result: PyResult<T>) -> PyResult<T> {
        let caught = self.caught.lock().unwrap_or_else(|p| p.into_inner()).take();
        match caught {
            Some(e) => Err(e),
            None => result,
        }
    }
}
