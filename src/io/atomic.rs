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
    let mut tx = Transaction::new();
    tx.write(path, fill)?;
    tx.commit()
}

/// The filler of one file of [`write_atomic_all`].
pub type Fill<'a> = Box<dyn FnOnce(&mut BufWriter<File>) -> std::io::Result<()> + 'a>;

/// Writes several files so that either all of them appear or none does (a [`Transaction`] of
/// them, committed).
///
/// # Errors
///
/// As [`Transaction::write`] and [`Transaction::commit`]: every temporary file is then removed
/// and every target is as it was.
pub fn write_atomic_all(files: Vec<(&Path, Fill<'_>)>) -> Result<(), FileError> {
    let mut tx = Transaction::new();
    for (path, fill) in files {
        tx.write(path, fill)?;
    }
    tx.commit()
}

/// The outputs of one command, appearing all together or not at all.
///
/// Each [`write`](Self::write) fills a temporary file beside its target (`.NAME.tmp-PID-N`,
/// flushed to disk) and [`commit`](Self::commit) renames them all over their targets; a
/// transaction dropped without a commit (an error, a panic) removes its temporary files and the
/// folders it created. The temporaries and the new folders are also removed on SIGINT/SIGTERM
/// (however many there are: the handler lists the folders that hold them).
///
/// Files written through a transaction do not exist at their path until the commit: a command
/// that reads back one of its own outputs must keep it in memory instead.
#[derive(Default)]
pub struct Transaction {
    staged: Vec<(PathBuf, PathBuf)>,
    identities: std::collections::HashMap<PathBuf, usize>,
    created: Vec<(PathBuf, cleanup::Guard)>,
    /// The folders holding this transaction's temporaries, registered for the signal handler.
    staging: std::collections::HashMap<PathBuf, cleanup::Guard>,
}

impl Transaction {
    /// An empty transaction.
    pub fn new() -> Self {
        Self::default()
    }

    /// Creates `dir` and its missing parents; the ones it creates are removed again when the
    /// transaction is not committed (if they are still empty).
    ///
    /// # Errors
    ///
    /// [`FileError::Io`] naming the folder that cannot be created.
    pub fn create_dir_all(&mut self, dir: &Path) -> Result<(), FileError> {
        let mut missing = Vec::new();
        let mut d = Some(dir);
        while let Some(p) = d.filter(|p| !p.as_os_str().is_empty() && !p.is_dir()) {
            missing.push(p.to_path_buf());
            d = p.parent();
        }
        for p in missing.into_iter().rev() {
            match std::fs::create_dir(&p) {
                Ok(()) => {
                    let guard = cleanup::register(&p, cleanup::Kind::Folder);
                    self.created.push((p, guard));
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && p.is_dir() => {}
                Err(e) => return Err(FileError::io(&p, e)),
            }
        }
        Ok(())
    }

    /// Stages `path` with the bytes that `fill` writes into a buffered writer. A missing folder of
    /// `path` is created with its missing parents ([`create_dir_all`](Self::create_dir_all):
    /// removed again unless committed).
    ///
    /// # Errors
    ///
    /// [`FileError::SameOutput`] when `path` is a file this transaction already staged;
    /// [`FileError::NotAFolder`] when its folder is a file; [`FileError::Io`] naming `path` when
    /// its temporary cannot be created, written (including any error `fill` returns) or flushed.
    /// The transaction stays usable (to be dropped).
    pub fn write<F>(&mut self, path: &Path, fill: F) -> Result<(), FileError>
    where
        F: FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
    {
        let identity = file_identity(path);
        let k = self.staged.len();
        if let Some(&j) = self.identities.get(&identity) {
            return Err(FileError::SameOutput {
                path: path.to_path_buf(),
                first: format!("output {}", j + 1),
                second: format!("output {}", k + 1),
            });
        }
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        if !dir.is_dir() {
            check_folder_path("output", path, dir)?;
            self.create_dir_all(dir)?;
        }
        remove_stale_temporaries(path);
        let dir = std::path::absolute(dir).unwrap_or_else(|_| dir.to_path_buf());
        if let std::collections::hash_map::Entry::Vacant(e) = self.staging.entry(dir) {
            let guard = cleanup::register(e.key(), cleanup::Kind::Staging);
            e.insert(guard);
        }
        let tmp = temporary_path(path);
        if let Err(e) = write_synced(&tmp, fill) {
            let _ = std::fs::remove_file(&tmp);
            return Err(FileError::io(path, e));
        }
        self.identities.insert(identity, k);
        self.staged.push((tmp, path.to_path_buf()));
        Ok(())
    }

    /// Stages `path` with `bytes` ([`write`](Self::write)).
    ///
    /// # Errors
    ///
    /// As [`write`](Self::write).
    pub fn write_bytes(&mut self, path: &Path, bytes: &[u8]) -> Result<(), FileError> {
        self.write(path, |w| std::io::Write::write_all(w, bytes))
    }

    /// How many files are staged.
    pub fn len(&self) -> usize {
        self.staged.len()
    }

    /// Whether no file is staged.
    pub fn is_empty(&self) -> bool {
        self.staged.is_empty()
    }

    /// Renames every staged file over its target, in the order staged.
    ///
    /// # Errors
    ///
    /// [`FileError::Io`] naming the target that could not be replaced: the targets renamed
    /// before it get their old files back (or are removed when they had none), every temporary
    /// is removed and the folders the transaction created are removed.
    pub fn commit(mut self) -> Result<(), FileError> {
        let result = rename_all(&self.staged);
        if result.is_ok() {
            self.staged.clear();
            self.created.clear();
        }
        result
    }
}

impl Drop for Transaction {
    fn drop(&mut self) {
        for (tmp, _) in &self.staged {
            let _ = std::fs::remove_file(tmp);
        }
        for (dir, _) in self.created.iter().rev() {
            let _ = std::fs::remove_dir(dir);
        }
    }
}

/// Checks before any work that [`write_atomic_dir`] may write the folder `path`: it does not exist,
/// is an empty folder, or is a folder that `may_replace(path)` says may be replaced.
///
/// # Errors
///
/// [`FileError::Io`] (already exists) naming `path` otherwise.
pub fn check_replaceable_dir(
    path: &Path,
    may_replace: impl Fn(&Path) -> bool,
) -> Result<(), FileError> {
    let occupied = path.exists()
        && !(path.is_dir() && std::fs::read_dir(path).is_ok_and(|mut d| d.next().is_none()));
    if occupied && !(path.is_dir() && may_replace(path)) {
        let e = std::io::Error::new(
            std::io::ErrorKind::AlreadyExists,
            "exists and is not a folder this command may replace",
        );
        return Err(FileError::io(path, e));
    }
    Ok(())
}

/// Writes a whole folder atomically: `fill` writes into a fresh temporary folder beside `path`
/// (named like the temporary files, `.NAME.tmp-PID-N`), and only when it returns `Ok` is that
/// folder renamed to `path`, so readers see the complete new folder or none (its missing parents
/// are created, and removed again on failure). An existing `path`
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
    check_replaceable_dir(path, may_replace)?;
    // The missing parents, removed again when the folder does not appear.
    let mut parents = Transaction::new();
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        check_folder_path("output", path, dir)?;
        parents.create_dir_all(dir)?;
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
        return result;
    }
    parents.commit()?;
    result
}

/// The one output-folder rule of every command: a missing folder of an output is created (with
/// its missing parents, by the write: [`Transaction::write`], [`write_atomic`],
/// [`write_atomic_dir`]), and a path whose folder is a file is refused before any work.
/// [`check_files`] applies it to every output; this is the check alone, for each output file's
/// folder.
///
/// # Errors
///
/// [`FileError::NotAFolder`] naming the option, the output and the file in the way.
pub fn check_output_folders(outputs: &[(&str, &Path)]) -> Result<(), FileError> {
    for (what, path) in outputs {
        if let Some(dir) = path.parent() {
            check_folder_path(what, path, dir)?;
        }
    }
    Ok(())
}

/// Checks that the folder `dir`, which the output of `option` is or lies in, is a folder or can be
/// made one: the nearest of it and its parents that exists is a folder.
fn check_folder_path(option: &str, output: &Path, dir: &Path) -> Result<(), FileError> {
    let mut d = Some(dir);
    while let Some(p) = d.filter(|p| !p.as_os_str().is_empty()) {
        if p.is_dir() {
            return Ok(());
        }
        if p.exists() {
            return Err(FileError::NotAFolder {
                option: option.to_string(),
                path: output.to_path_buf(),
                file: p.to_path_buf(),
            });
        }
        d = p.parent();
    }
    Ok(())
}

/// The names a command's run writes into an output folder (`-o DIR`) that, found there, say the
/// folder holds another run's outputs (another fit's `report.json`, say).
pub const RUN_OUTPUTS: &[&str] = &["report.json"];

/// Checks before any work the output folder `dir` of a command that writes a folder of outputs
/// with fixed names (`darts fit -o DIR`, `darts reconstruct -o DIR`): `dir` is missing (it is
/// then created, with its parents), an empty folder, or a folder holding none of `names` (the
/// files this run writes) nor of [`RUN_OUTPUTS`]; with `force`, a folder holding them may be
/// written over.
///
/// # Errors
///
/// [`FileError::NotAFolder`] when `dir` or a parent is a file; [`FileError::OtherRun`] naming
/// `dir`, the file found and `--force` when it holds another run's outputs and `force` is false.
pub fn check_run_folder<S: AsRef<str>>(
    option: &str,
    dir: &Path,
    names: &[S],
    force: bool,
) -> Result<(), FileError> {
    check_folder_path(option, dir, dir)?;
    if force || !dir.is_dir() {
        return Ok(());
    }
    let found = names
        .iter()
        .map(AsRef::as_ref)
        .chain(RUN_OUTPUTS.iter().copied())
        .find(|name| dir.join(name).is_file());
    if let Some(name) = found {
        return Err(FileError::OtherRun {
            option: option.to_string(),
            path: dir.to_path_buf(),
            file: name.to_string(),
        });
    }
    Ok(())
}

/// Checks the outputs of one command against each other and against its inputs before any work,
/// so that no output overwrites another or a file the command reads (the same file also through
/// `.`, `..` or a symbolic link; an output that does not exist yet is compared by its canonical
/// folder and its file name). The folders of the outputs need not exist (the write creates them),
/// but none may be a file ([`check_output_folders`]).
///
/// # Errors
///
/// [`FileError::SameOutput`] naming both options for two outputs that are one file, or for an
/// output that is one of the inputs; [`FileError::NotAFolder`] for an output whose folder is a
/// file.
pub fn check_files(outputs: &[(&str, &Path)], inputs: &[(&str, &Path)]) -> Result<(), FileError> {
    check_output_folders(outputs)?;
    check_distinct(outputs)?;
    let ids: Vec<PathBuf> = inputs.iter().map(|(_, p)| file_identity(p)).collect();
    for (what, path) in outputs {
        let id = file_identity(path);
        if let Some(j) = ids.iter().position(|other| *other == id) {
            return Err(FileError::SameOutput {
                path: path.to_path_buf(),
                first: format!("{} (an input)", inputs[j].0),
                second: format!("{what} (an output)"),
            });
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
fn rename_all(staged: &[(PathBuf, PathBuf)]) -> Result<(), FileError> {
    let mut done: Vec<(&Path, Option<PathBuf>)> = Vec::with_capacity(staged.len());
    let mut result = Ok(());
    for (tmp, path) in staged {
        let backup = if path.is_file() {
            // Not a `.tmp-` name: an interrupt while it is aside must not unlink the old file.
            let b = backup_path(path);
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
        done.push((path.as_path(), backup));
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

/// `.NAME.old-PID-N` beside `path`: where a target's old file waits while a commit renames.
fn backup_path(path: &Path) -> PathBuf {
    let tmp = temporary_path(path);
    let name = tmp
        .file_name()
        .map(|n| n.to_string_lossy().replacen(".tmp-", ".old-", 1))
        .unwrap_or_else(|| ".out.old".into());
    tmp.with_file_name(name)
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

/// The folders holding temporary files being written and the folders being created, in static
/// preallocated slots, and the SIGINT/SIGTERM handler that removes them. The handler is
/// async-signal-safe: it only reads the slots and makes system calls (`open`, `getdents64`,
/// `unlinkat`, `rmdir`, `signal`, `raise`); in each staging folder it unlinks the entries named
/// like this process's temporaries (`.NAME.tmp-PID-N`), however many.
mod cleanup {
    use std::cell::UnsafeCell;
    use std::os::unix::ffi::OsStrExt;
    use std::path::Path;
    use std::sync::atomic::{AtomicU8, Ordering};
    use std::sync::{Once, OnceLock};

    const SLOTS: usize = 256;
    const PATH_MAX: usize = 4096;
    /// Passes of `rmdir` over the folder slots: enough for folders nested this deep.
    const FOLDER_PASSES: usize = 8;
    /// Listings of one staging folder (entries unlinked during a listing may hide others).
    const LISTING_PASSES: usize = 64;
    const FREE: u8 = 0;
    const FILLING: u8 = 1;
    const ACTIVE_STAGING: u8 = 2;
    const ACTIVE_FOLDER: u8 = 3;

    /// What a slot holds.
    #[derive(Clone, Copy)]
    pub enum Kind {
        /// A folder where this process writes temporary files (they are unlinked).
        Staging,
        /// A folder created by a transaction (removed when empty).
        Folder,
    }

    struct Slot {
        state: AtomicU8,
        /// A NUL-terminated path, written only by the thread that moved `state` to `FILLING`.
        path: UnsafeCell<[u8; PATH_MAX]>,
    }

    // SAFETY: `path` is written only by the one thread that owns the slot (state FILLING) and
    // read only while the state is ACTIVE_* (after a release store).
    unsafe impl Sync for Slot {}

    #[allow(clippy::declare_interior_mutable_const)]
    const EMPTY: Slot = Slot {
        state: AtomicU8::new(FREE),
        path: UnsafeCell::new([0; PATH_MAX]),
    };
    static TABLE: [Slot; SLOTS] = [EMPTY; SLOTS];
    static INSTALL: Once = Once::new();
    /// `.tmp-PID-`: what this process's temporary names hold.
    static NEEDLE: OnceLock<Vec<u8>> = OnceLock::new();

    /// Unregisters its slot when dropped.
    #[derive(Default)]
    pub struct Guard(Option<usize>);

    impl Drop for Guard {
        fn drop(&mut self) {
            if let Some(k) = self.0 {
                TABLE[k].state.store(FREE, Ordering::Release);
            }
        }
    }

    /// Registers `path` for the handler (silently not when all slots are taken or the path is
    /// too long: the next write's stale-file sweep still removes the temporaries).
    pub fn register(path: &Path, kind: Kind) -> Guard {
        INSTALL.call_once(install);
        let bytes = path.as_os_str().as_bytes();
        if bytes.len() >= PATH_MAX || bytes.contains(&0) {
            return Guard(None);
        }
        let active = match kind {
            Kind::Staging => ACTIVE_STAGING,
            Kind::Folder => ACTIVE_FOLDER,
        };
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
                slot.state.store(active, Ordering::Release);
                return Guard(Some(k));
            }
        }
        Guard(None)
    }

    /// Whether `name` is one of this process's temporaries: `.` ... `.tmp-PID-` digits.
    fn is_ours(name: &[u8], needle: &[u8]) -> bool {
        if name.first() != Some(&b'.') || name.len() <= needle.len() {
            return false;
        }
        (0..=name.len() - needle.len()).any(|i| {
            name[i..i + needle.len()] == *needle
                && name.len() > i + needle.len()
                && name[i + needle.len()..].iter().all(u8::is_ascii_digit)
        })
    }

    /// Unlinks this process's temporaries in the folder `dir` (NUL-terminated).
    ///
    /// # Safety
    /// `dir` points to a NUL-terminated path. Async-signal-safe: system calls and a stack buffer.
    unsafe fn remove_ours(dir: *const libc::c_char, needle: &[u8]) {
        let fd = libc::open(dir, libc::O_RDONLY | libc::O_DIRECTORY | libc::O_CLOEXEC);
        if fd < 0 {
            return;
        }
        let mut buf = [0u8; 8192];
        for _ in 0..LISTING_PASSES {
            libc::lseek(fd, 0, libc::SEEK_SET);
            let mut removed = 0;
            loop {
                let n = libc::syscall(libc::SYS_getdents64, fd, buf.as_mut_ptr(), buf.len());
                if n <= 0 {
                    break;
                }
                let n = n as usize;
                let mut at = 0;
                // linux_dirent64: d_ino u64, d_off i64, d_reclen u16, d_type u8, d_name.
                while at + 19 < n {
                    let reclen = usize::from(u16::from_ne_bytes([buf[at + 16], buf[at + 17]]));
                    if reclen == 0 || at + reclen > n {
                        break;
                    }
                    let name = &buf[at + 19..at + reclen];
                    let len = name.iter().position(|&b| b == 0).unwrap_or(name.len());
                    if len < name.len() && is_ours(&name[..len], needle) {
                        libc::unlinkat(fd, name.as_ptr().cast::<libc::c_char>(), 0);
                        removed += 1;
                    }
                    at += reclen;
                }
            }
            if removed == 0 {
                break;
            }
        }
        libc::close(fd);
    }

    extern "C" fn on_signal(sig: libc::c_int) {
        if let Some(needle) = NEEDLE.get() {
            for slot in &TABLE {
                if slot.state.load(Ordering::Acquire) == ACTIVE_STAGING {
                    // SAFETY: an ACTIVE slot holds a NUL-terminated path.
                    unsafe { remove_ours(slot.path.get().cast::<libc::c_char>(), needle) };
                }
            }
        }
        for _ in 0..FOLDER_PASSES {
            for slot in TABLE.iter().rev() {
                if slot.state.load(Ordering::Acquire) == ACTIVE_FOLDER {
                    // SAFETY: as above; rmdir is async-signal-safe and fails on a non-empty folder.
                    unsafe { libc::rmdir(slot.path.get().cast::<libc::c_char>()) };
                }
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
        let _ = NEEDLE.set(format!(".tmp-{}-", std::process::id()).into_bytes());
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
