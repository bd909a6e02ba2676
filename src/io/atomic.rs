//! Atomic file writes: write a temporary file beside the target, flush it to disk, then rename it
//! over the target, so an interrupted run leaves either the old file or the complete new one.
//!
//! Temporary files are named `.NAME.tmp-PID-N`. They do not outlive their process: a SIGINT or
//! SIGTERM handler (installed on the first write, only where the signal still has its default
//! action) unlinks the ones being written, then re-raises the signal with the default action; and
//! every write first removes the temporary files of the same target left by processes that are no
//! longer alive (after a SIGKILL or a crash).

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::FileError;

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// Writes `path` atomically with the bytes that `fill` writes into a buffered writer.
///
/// # Errors
///
/// [`FileError::Io`] naming `path` when the temporary file cannot be created, written (including
/// any error `fill` returns), flushed to disk or renamed over `path`; the temporary file is then
/// removed and `path` left as it was.
pub fn write_atomic<F>(path: &Path, fill: F) -> Result<(), FileError>
where
    F: FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
{
    remove_stale_temporaries(path);
    let tmp = temporary_path(path);
    let _guard = cleanup::register(&tmp);
    let result = write_synced(&tmp, fill).and_then(|()| std::fs::rename(&tmp, path));
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        FileError::io(path, e)
    })
}

/// The filler of one file of [`write_atomic_all`].
pub type Fill<'a> = Box<dyn FnOnce(&mut BufWriter<File>) -> std::io::Result<()> + 'a>;

/// Writes several files so that either all of them appear or none does: each is written into its
/// temporary file (as [`write_atomic`] does) and only when every one is complete are they renamed
/// over their targets, in order.
///
/// # Errors
///
/// [`FileError::SameOutput`] before anything is written when two entries name the same file;
/// [`FileError::Io`] naming the file whose temporary could not be created, written or flushed, or
/// renamed; every temporary file is then removed and every target is as it was (a target renamed
/// before the failing one gets its old file back, or is removed when it had none).
pub fn write_atomic_all(files: Vec<(&Path, Fill<'_>)>) -> Result<(), FileError> {
    let names: Vec<String> = (1..=files.len()).map(|k| format!("output {k}")).collect();
    let outputs: Vec<(&str, &Path)> = names
        .iter()
        .zip(&files)
        .map(|(n, (p, _))| (n.as_str(), *p))
        .collect();
    check_distinct(&outputs)?;
    let mut staged = Vec::with_capacity(files.len());
    let mut result = Ok(());
    for (path, fill) in files {
        remove_stale_temporaries(path);
        let tmp = temporary_path(path);
        let guard = cleanup::register(&tmp);
        let written = write_synced(&tmp, fill);
        staged.push((tmp, path, guard));
        if let Err(e) = written {
            result = Err(FileError::io(path, e));
            break;
        }
    }
    if result.is_ok() {
        result = rename_all(&staged);
    }
    if result.is_err() {
        for (tmp, _, _) in &staged {
            let _ = std::fs::remove_file(tmp);
        }
    }
    result
}

/// Writes a whole folder atomically: `fill` writes into a fresh temporary folder beside `path`
/// (named like the temporary files, `.NAME.tmp-PID-N`), and only when it returns `Ok` is that
/// folder renamed to `path`, so readers see the complete new folder or none. An existing `path`
/// is replaced only when it is a folder and `may_replace(path)` says so (an empty folder always
/// may be); the old folder is moved aside, then removed once the new one is in place. A
/// temporary folder left by a dead process (SIGKILL, a crash, SIGINT during the fill) is removed
/// by the next write of the same target.
///
/// # Errors
///
/// [`FileError::Io`] naming `path` when it exists and may not be replaced, or when the temporary
/// folder cannot be created or renamed; any error of `fill`. The temporary folder is then
/// removed and `path` left as it was.
pub fn write_atomic_dir<E: From<FileError>>(
    path: &Path,
    may_replace: impl Fn(&Path) -> bool,
    fill: impl FnOnce(&Path) -> Result<(), E>,
) -> Result<(), E> {
    let occupied = path.exists()
        && !(path.is_dir() && std::fs::read_dir(path).is_ok_and(|mut d| d.next().is_none()));
    if occupied && !(path.is_dir() && may_replace(path)) {
        let e = std::io::Error::new(
            std::io::ErrorKind::AlreadyExists,
            "exists and is not a folder this command may replace",
        );
        return Err(FileError::io(path, e).into());
    }
    remove_stale_temporaries(path);
    let tmp = temporary_path(path);
    std::fs::create_dir(&tmp).map_err(|e| FileError::io(path, e))?;
    let result = fill(&tmp).and_then(|()| {
        let old = path.exists().then(|| temporary_path(path));
        if let Some(old) = &old {
            std::fs::rename(path, old).map_err(|e| FileError::io(path, e))?;
        }
        if let Err(e) = std::fs::rename(&tmp, path) {
            if let Some(old) = &old {
                let _ = std::fs::rename(old, path);
            }
            return Err(FileError::io(path, e).into());
        }
        if let Some(old) = &old {
            let _ = std::fs::remove_dir_all(old);
        }
        Ok(())
    });
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    result
}

/// Checks the outputs of one command before any work: no two of them (named by `what`, e.g. the
/// option) are the same file, and the folder of each exists.
///
/// # Errors
///
/// [`FileError::SameOutput`] for two outputs that are one file (also through `.`, `..` or a
/// symbolic link); [`FileError::Io`] (not found) naming an output whose folder does not exist.
pub fn check_outputs(outputs: &[(&str, &Path)]) -> Result<(), FileError> {
    check_distinct(outputs)?;
    for (_, path) in outputs {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        if !dir.is_dir() {
            return Err(FileError::io(
                path,
                std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    format!("the folder {} does not exist", dir.display()),
                ),
            ));
        }
    }
    Ok(())
}

/// [`FileError::SameOutput`] for the first two of `outputs` that are the same file.
fn check_distinct(outputs: &[(&str, &Path)]) -> Result<(), FileError> {
    let ids: Vec<PathBuf> = outputs.iter().map(|(_, p)| file_identity(p)).collect();
    for (k, id) in ids.iter().enumerate() {
        if let Some(j) = ids[..k].iter().position(|other| other == id) {
            return Err(FileError::SameOutput {
                path: outputs[k].1.to_path_buf(),
                first: outputs[j].0.to_string(),
                second: outputs[k].0.to_string(),
            });
        }
    }
    Ok(())
}

/// The absolute path of the file `path` names: canonical where the file or its folder exists
/// (symbolic links resolved), else with `.` components dropped.
fn file_identity(path: &Path) -> PathBuf {
    let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    if let Ok(c) = absolute.canonicalize() {
        return c;
    }
    if let (Some(dir), Some(name)) = (absolute.parent(), absolute.file_name()) {
        if let Ok(d) = dir.canonicalize() {
            return d.join(name);
        }
    }
    absolute
}

/// Renames every staged temporary over its target. An existing target file is first moved aside
/// (to a temporary name); when a rename fails, the targets renamed so far get their old files
/// back (or are removed when they had none), so that either every target is new or none is.
fn rename_all<G>(staged: &[(PathBuf, &Path, G)]) -> Result<(), FileError> {
    let mut done: Vec<(&Path, Option<PathBuf>)> = Vec::with_capacity(staged.len());
    let mut result = Ok(());
    for (tmp, path, _) in staged {
        let backup = if path.is_file() {
            let b = temporary_path(path);
            match std::fs::rename(path, &b) {
                Ok(()) => Some(b),
                Err(e) => {
                    result = Err(FileError::io(path, e));
                    break;
                }
            }
        } else {
            None
        };
        if let Err(e) = std::fs::rename(tmp, path) {
            if let Some(b) = &backup {
                let _ = std::fs::rename(b, path);
            }
            result = Err(FileError::io(path, e));
            break;
        }
        done.push((path, backup));
    }
    for (path, backup) in done.iter().rev() {
        match (result.is_ok(), backup) {
            (true, Some(b)) => {
                let _ = std::fs::remove_file(b);
            }
            (true, None) => {}
            (false, Some(b)) => {
                let _ = std::fs::rename(b, path);
            }
            (false, None) => {
                let _ = std::fs::remove_file(path);
            }
        }
    }
    result
}

/// Creates `tmp`, fills it through a buffered writer and flushes it to disk.
fn write_synced<F>(tmp: &Path, fill: F) -> std::io::Result<()>
where
    F: FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
{
    let file = File::create(tmp)?;
    let mut w = BufWriter::with_capacity(1 << 20, file);
    fill(&mut w)?;
    let file = w.into_inner().map_err(|e| e.into_error())?;
    file.sync_all()
}

/// Removes `.NAME.tmp-PID-N` files beside `path` (NAME its file name) whose process `PID` is no
/// longer alive. Each folder is listed once per process, on its first write: its dead processes'
/// temporaries are remembered by target name and removed when that target is next written, so
/// writing N files into one folder lists it once, not N times. Best effort: a folder that cannot
/// be listed is left alone.
fn remove_stale_temporaries(path: &Path) {
    use std::collections::HashMap;
    use std::sync::{Mutex, OnceLock};
    type ByTarget = HashMap<String, Vec<PathBuf>>;
    static LISTED: OnceLock<Mutex<HashMap<PathBuf, ByTarget>>> = OnceLock::new();
    let Some(name) = path.file_name().map(|n| n.to_string_lossy().into_owned()) else {
        return;
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let key = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
    let mut listed = LISTED
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|p| p.into_inner());
    let stale = listed.entry(key).or_insert_with(|| stale_temporaries(dir));
    for file in stale.remove(&name).unwrap_or_default() {
        // A folder is a dead process's [`write_atomic_dir`] temporary.
        let _ = std::fs::remove_file(&file).or_else(|_| std::fs::remove_dir_all(&file));
    }
}

/// The `.NAME.tmp-PID-N` files of `dir` whose process is not alive (nor this one), by NAME.
fn stale_temporaries(dir: &Path) -> std::collections::HashMap<String, Vec<PathBuf>> {
    let mut found: std::collections::HashMap<String, Vec<PathBuf>> = Default::default();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return found;
    };
    for entry in entries.flatten() {
        let file = entry.file_name();
        let Some((target, rest)) = file
            .to_str()
            .and_then(|f| f.strip_prefix('.'))
            .and_then(|f| f.rsplit_once(".tmp-"))
        else {
            continue;
        };
        let Some((pid, n)) = rest.split_once('-') else {
            continue;
        };
        let (Ok(pid), true) = (pid.parse::<u32>(), n.bytes().all(|b| b.is_ascii_digit())) else {
            continue;
        };
        if pid != std::process::id() && !process_alive(pid) {
            found
                .entry(target.to_string())
                .or_default()
                .push(entry.path());
        }
    }
    found
}

/// Whether a process `pid` exists (`kill(pid, 0)` succeeds or is refused for permission).
fn process_alive(pid: u32) -> bool {
    let Ok(pid) = libc::pid_t::try_from(pid) else {
        return false;
    };
    if pid <= 0 {
        return true;
    }
    // SAFETY: signal 0 only checks that the process exists; no signal is sent.
    let r = unsafe { libc::kill(pid, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
}

fn temporary_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let unique = format!(
        ".{name}.tmp-{}-{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    );
    path.with_file_name(unique)
}

/// The temporary files being written, in static preallocated slots, and the SIGINT/SIGTERM
/// handler that unlinks them (async-signal-safe: it only reads the slots and calls `unlink`,
/// `signal` and `raise`).
mod cleanup {
    use std::cell::UnsafeCell;
    use std::os::unix::ffi::OsStrExt;
    use std::path::Path;
    use std::sync::atomic::{AtomicU8, Ordering};
    use std::sync::Once;

    const SLOTS: usize = 32;
    const PATH_MAX: usize = 4096;
    const FREE: u8 = 0;
    const FILLING: u8 = 1;
    const ACTIVE: u8 = 2;

    struct Slot {
        state: AtomicU8,
        /// A NUL-terminated path, written only by the thread that moved `state` to `FILLING`.
        path: UnsafeCell<[u8; PATH_MAX]>,
    }

    // SAFETY: `path` is written only by the one thread that owns the slot (state FILLING) and
    // read only while the state is ACTIVE (after a release store).
    unsafe impl Sync for Slot {}

    #[allow(clippy::declare_interior_mutable_const)]
    const EMPTY: Slot = Slot {
        state: AtomicU8::new(FREE),
        path: UnsafeCell::new([0; PATH_MAX]),
    };
    static TABLE: [Slot; SLOTS] = [EMPTY; SLOTS];
    static INSTALL: Once = Once::new();

    /// Unregisters its slot when the write ends (renamed or removed).
    pub struct Guard(Option<usize>);

    impl Drop for Guard {
        fn drop(&mut self) {
            if let Some(k) = self.0 {
                TABLE[k].state.store(FREE, Ordering::Release);
            }
        }
    }

    /// Registers `tmp` for removal on SIGINT/SIGTERM (silently not when all slots are taken or the
    /// path is too long: the next write's stale-file sweep still removes it).
    pub fn register(tmp: &Path) -> Guard {
        INSTALL.call_once(install);
        let bytes = tmp.as_os_str().as_bytes();
        if bytes.len() >= PATH_MAX || bytes.contains(&0) {
            return Guard(None);
        }
        for (k, slot) in TABLE.iter().enumerate() {
            if slot
                .state
                .compare_exchange(FREE, FILLING, Ordering::Acquire, Ordering::Relaxed)
                .is_ok()
            {
                // SAFETY: this thread owns the slot (FILLING); the handler skips it until ACTIVE.
                let buf = unsafe { &mut *slot.path.get() };
                buf[..bytes.len()].copy_from_slice(bytes);
                buf[bytes.len()] = 0;
                slot.state.store(ACTIVE, Ordering::Release);
                return Guard(Some(k));
            }
        }
        Guard(None)
    }

    extern "C" fn on_signal(sig: libc::c_int) {
        for slot in &TABLE {
            if slot.state.load(Ordering::Acquire) == ACTIVE {
                // SAFETY: an ACTIVE slot holds a NUL-terminated path; unlink is async-signal-safe.
                unsafe { libc::unlink(slot.path.get().cast::<libc::c_char>()) };
            }
        }
        // SAFETY: restoring the default action and re-raising are async-signal-safe.
        unsafe {
            libc::signal(sig, libc::SIG_DFL);
            libc::raise(sig);
        }
    }

    /// Installs the handler for SIGINT and SIGTERM where their action is still the default.
    fn install() {
        for sig in [libc::SIGINT, libc::SIGTERM] {
            // SAFETY: plain sigaction calls with zeroed, then filled, structures.
            unsafe {
                let mut old: libc::sigaction = std::mem::zeroed();
                if libc::sigaction(sig, std::ptr::null(), &mut old) != 0
                    || old.sa_sigaction != libc::SIG_DFL
                {
                    continue;
                }
                let mut new: libc::sigaction = std::mem::zeroed();
                new.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as usize;
                libc::sigemptyset(&mut new.sa_mask);
                libc::sigaction(sig, &new, std::ptr::null_mut());
            }
        }
    }
}
