//! The writer's lock: one writer per file, taken before the file is truncated.
//!
//! The lock is an advisory exclusive `flock` on the output, held for as long as a
//! [`crate::RunWriter`] writes; readers and `--resume` ask [`being_written`] whether a file is
//! still being recorded. The kernel drops the lock when the process ends, however it ends, so
//! no stale lock is ever left behind.

use std::fs::File;
use std::path::{Path, PathBuf};

use crate::{Error, Result};

pub(crate) fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |cause| Error::Io {
        path: path.to_owned(),
        cause,
    }
}

/// An output file opened for writing and locked against other writers, not yet truncated:
/// a caller can take it before long preparations and hand it to [`RunWriter::create_locked`]
/// (so a refused second writer costs nothing and destroys nothing).
#[derive(Debug)]
pub struct LockedOutput {
    pub(crate) file: File,
    pub(crate) path: PathBuf,
    /// Whether the file did not exist before (so a caller that gives up removes it).
    pub created: bool,
    /// A regular file (truncated before writing, removed if the header cannot be written);
    /// otherwise a character or block device, written into as it is and never removed.
    pub regular: bool,
}

impl LockedOutput {
    /// Gives up before writing: removes the file if this lock created it, else leaves the
    /// earlier content as it was.
    pub fn abandon(self) {
        if self.created && self.regular {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// Refuses, before anything is opened for writing, an output that no run can be written
/// into or that is not the caller's to replace: a folder, a FIFO or socket (a run file is
/// written with seeks), and a regular file that belongs to another user (as root a writer
/// could otherwise replace anybody's file on a shared machine).
pub fn check_replaceable(path: &Path) -> Result<()> {
    use std::os::unix::fs::{FileTypeExt, MetadataExt};
    let Ok(m) = std::fs::metadata(path) else {
        return Ok(());
    };
    let t = m.file_type();
    let why = if t.is_dir() {
        "is a folder; give a file path".to_string()
    } else if t.is_fifo() || t.is_socket() {
        "is a FIFO or socket; a run file is written with seeks, so give a regular file".into()
    } else if t.is_file() && m.uid() != effective_uid() {
        format!(
            "belongs to another user (uid {}); a run never replaces another user's file, choose another output",
            m.uid()
        )
    } else {
        return Ok(());
    };
    Err(Error::Refused {
        path: path.to_owned(),
        why,
    })
}

fn effective_uid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

/// Opens `path` for writing (creating it if missing, never truncating) and takes the
/// writer's exclusive lock; [`Error::Locked`] if another process is writing it,
/// [`Error::Refused`] for what [`check_replaceable`] refuses.
pub fn lock_output(path: impl AsRef<Path>) -> Result<LockedOutput> {
    let path = path.as_ref().to_owned();
    check_replaceable(&path)?;
    let created = !path.exists();
    let file = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(io_error(&path))?;
    let regular = file.metadata().map_err(io_error(&path))?.is_file();
    // A device has no run to protect, and two runs written into /dev/null must not exclude
    // each other.
    if !regular {
        return Ok(LockedOutput {
            file,
            path,
            created,
            regular,
        });
    }
    match file.try_lock() {
        Ok(()) => Ok(LockedOutput {
            file,
            path,
            created,
            regular,
        }),
        Err(std::fs::TryLockError::WouldBlock) => Err(Error::Locked {
            path,
            what:
                "another process is writing this file; wait for it to end or choose another output"
                    .into(),
        }),
        Err(std::fs::TryLockError::Error(e)) => Err(io_error(&path)(e)),
    }
}

/// Whether `a` and `b` name the same existing file (same device and inode: through `./`,
/// symlinks and hard links alike). Used to refuse an output that is an input.
pub fn same_file(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => false,
    }
}

/// Checks that the folder `dir` takes new files by creating and removing a probe file
/// (permission bits say nothing for root or a read-only mount).
pub fn probe_dir(dir: &Path) -> std::io::Result<()> {
    let probe = dir.join(format!(".granrot-probe-{}", std::process::id()));
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Whether another process holds the writer's lock on `path` (a run still being recorded).
/// False for files that cannot be opened.
pub fn being_written(path: impl AsRef<Path>) -> bool {
    match File::open(path.as_ref()) {
        Ok(f) => matches!(f.try_lock_shared(), Err(std::fs::TryLockError::WouldBlock)),
        Err(_) => false,
    }
}

/// Whether `path` is a regular file that starts with the MCAP magic: a run file, or the
/// beginning of one being recorded.
pub fn is_mcap_file(path: impl AsRef<Path>) -> bool {
    use std::io::Read;
    let mut head = [0u8; 8];
    File::open(path.as_ref())
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok()
        && head == *mcap::MAGIC
}
