//! The output folder's lock (`.vbo.lock`): one run, grid, `vbo observe` or
//! `vbo suggest --count` writes a folder at a time. An OS file lock, so a
//! killed holder releases it; the lock file names its holder, so a refused
//! process can say who holds it and `vbo observe` can wait for another
//! observe but not for a run.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use super::{io, JournalError};

/// Which command holds a folder's lock: written into the lock file, so that
/// a process finding the lock taken can name its holder, and `vbo observe`
/// can tell another observe (done in a moment: worth waiting for) from a run
/// or a grid (which may hold it for hours: refused at once).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Holder {
    Run,
    Observe,
    /// `vbo suggest --count`, recording pending trials.
    Suggest,
    Grid,
}

impl Holder {
    fn command(self) -> &'static str {
        match self {
            Holder::Run => "vbo run",
            Holder::Observe => "vbo observe",
            Holder::Suggest => "vbo suggest",
            Holder::Grid => "vbo grid",
        }
    }
}

/// How long `vbo observe` waits for other observes of the same folder
/// before it gives up: each holds the lock for one read and one append, so
/// even dozens queued behind each other finish well within it.
pub const OBSERVE_WAIT: std::time::Duration = std::time::Duration::from_secs(60);

/// The folder whose lock guards `file`: the real parent, through symlinks,
/// so that a journal reached by a symlink or another path still meets the
/// lock of the run writing it.
pub fn lock_folder(file: &Path) -> PathBuf {
    let real = std::fs::canonicalize(file).unwrap_or_else(|_| file.to_path_buf());
    match real.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// An exclusive lock on an output folder, held for the life of a run, a
/// grid or one `vbo observe` (an OS file lock: released when the process
/// ends, even by SIGKILL).
#[derive(Debug)]
pub struct RunLock {
    file: File,
}

impl RunLock {
    /// Locks `dir` (creating `dir/.vbo.lock`) for `holder`, or says who
    /// holds it.
    pub fn acquire(dir: &Path, holder: Holder) -> Result<Self, JournalError> {
        let (file, lock) = open_lock(dir)?;
        match file.try_lock() {
            Ok(()) => Self::held(file, &lock, holder),
            Err(std::fs::TryLockError::WouldBlock) => Err(locked(dir, &lock)),
            Err(std::fs::TryLockError::Error(e)) => Err(io(&lock)(e)),
        }
    }

    /// Locks `dir` for `holder`, waiting up to `patience` while another
    /// `vbo observe` or `vbo suggest --count` holds it; a run or grid
    /// holding it is refused at once.
    pub fn wait(
        dir: &Path,
        holder: Holder,
        patience: std::time::Duration,
    ) -> Result<Self, JournalError> {
        let (file, lock) = open_lock(dir)?;
        let start = std::time::Instant::now();
        loop {
            match file.try_lock() {
                Ok(()) => return Self::held(file, &lock, holder),
                Err(std::fs::TryLockError::Error(e)) => return Err(io(&lock)(e)),
                Err(std::fs::TryLockError::WouldBlock) => {}
            }
            // The text is the holder's own unless it died and a new holder
            // has not yet rewritten it: only a live non-observe is refused.
            let text = std::fs::read_to_string(&lock).unwrap_or_default();
            if let Some(pid) = holder_pid(&text) {
                let brief = [Holder::Observe, Holder::Suggest]
                    .iter()
                    .any(|h| text.starts_with(h.command()));
                if !brief && alive(pid) {
                    return Err(locked(dir, &lock));
                }
            }
            if start.elapsed() >= patience {
                return Err(JournalError::Busy {
                    path: dir.display().to_string(),
                    holder: holder_text(&text),
                    seconds: patience.as_secs(),
                });
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    }

    fn held(mut file: File, lock: &Path, holder: Holder) -> Result<Self, JournalError> {
        let text = format!("{} (pid {})\n", holder.command(), std::process::id());
        file.set_len(0).map_err(io(lock))?;
        file.write_all(text.as_bytes()).map_err(io(lock))?;
        Ok(Self { file })
    }
}

impl Drop for RunLock {
    /// Clears the holder's name while still holding the lock, so nobody
    /// reads a finished holder as a live one.
    fn drop(&mut self) {
        // Failing to clear it is harmless: the pid it names is checked.
        let _ = self.file.set_len(0);
    }
}

fn open_lock(dir: &Path) -> Result<(File, PathBuf), JournalError> {
    let lock = dir.join(".vbo.lock");
    let file = OpenOptions::new()
        .create(true)
        .truncate(false)
        .read(true)
        .write(true)
        .open(&lock)
        .map_err(io(&lock))?;
    Ok((file, lock))
}

/// How long a refusal waits for the holder's name: a holder writes it just
/// after it locks, so a refusal between the two would otherwise name
/// nobody.
const NAME_PATIENCE: std::time::Duration = std::time::Duration::from_millis(500);

fn locked(dir: &Path, lock: &Path) -> JournalError {
    let read = || std::fs::read_to_string(lock).unwrap_or_default();
    let start = std::time::Instant::now();
    let mut text = read();
    while text.trim().is_empty() && start.elapsed() < NAME_PATIENCE {
        std::thread::sleep(std::time::Duration::from_millis(5));
        text = read();
    }
    JournalError::Locked {
        path: dir.display().to_string(),
        holder: holder_text(&text),
        lock: lock.display().to_string(),
    }
}

/// The holder as the lock file names it, e.g. `vbo run (pid 4242)`.
fn holder_text(text: &str) -> String {
    match text.lines().next().map(str::trim) {
        Some(line) if !line.is_empty() => line.to_owned(),
        _ => "another vbo process".to_owned(),
    }
}

fn holder_pid(text: &str) -> Option<i32> {
    let (_, rest) = text.split_once("(pid ")?;
    rest.split(')').next()?.parse().ok()
}

/// Whether process `pid` exists (signal 0 checks without sending anything).
fn alive(pid: i32) -> bool {
    // SAFETY: kill with signal 0 only checks that `pid` exists and may be
    // signalled; it has no other effect and no memory is involved.
    let status = unsafe { libc::kill(pid, 0) };
    status == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}
