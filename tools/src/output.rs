//! Writing results without losing anything a user already had.
//!
//! - A regular file (or nothing) at the target is replaced atomically: the output is written
//!   to a temporary file beside it and renamed over it only once complete and synced, so a
//!   failed or interrupted tool leaves the old file (or no file) behind, never half of one;
//!   the temporary file is removed on every failure path.
//! - A symbolic link is written *through*: its final target is replaced, the link kept.
//! - Anything else at the target (a device such as `/dev/null`, a FIFO, `/dev/stdout`) is
//!   written into in place, never renamed over or removed: directly where it can seek, else
//!   (a pipe, a terminal) only once the output is complete, from a temporary copy, so that a
//!   failed tool sends nothing.
//! - [`check_outputs`] refuses, before any work, an output that is one of the inputs by any
//!   path (the same file through `./`, a symlink or a hard link) and an output whose folder
//!   is missing or not writable.
//! - No tool replaces a run file (an MCAP file: the tools write none, so one at the target
//!   is a recording or a piece of one), a file a `granrot-sim` is recording (its writer's
//!   lock), or another user's file; [`check_outputs`] refuses these before any work and
//!   [`AtomicFile`] again before it renames.

use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use crate::error::{Result, ToolsError};

fn io_err(path: &Path, cause: std::io::Error) -> ToolsError {
    ToolsError::Io {
        path: path.to_path_buf(),
        cause,
    }
}

/// Follows symbolic links from `path` to the path that is finally written (which may not
/// exist yet: a dangling link is written through to its target, as `cp` does).
pub fn resolve_links(path: &Path) -> Result<PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let target = std::fs::read_link(&p).map_err(|e| io_err(&p, e))?;
                p = if target.is_absolute() {
                    target
                } else {
                    p.parent().unwrap_or(Path::new(".")).join(target)
                };
            }
            _ => return Ok(p),
        }
    }
    Err(ToolsError::Usage(format!(
        "{}: too many levels of symbolic links",
        path.display()
    )))
}

/// Whether `a` and `b` name the same existing file (see [`schemas::writer::same_file`]).
pub fn same_file(a: &Path, b: &Path) -> bool {
    schemas::writer::same_file(a, b)
}

fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// Checks, before any work, that every input is a readable file and that writing `outputs`
/// cannot destroy an input and can succeed as far as the folders go. Every refusal is a
/// [`ToolsError::Usage`] (exit code 2).
pub fn check_outputs(inputs: &[&Path], outputs: &[&Path]) -> Result<()> {
    for input in inputs {
        check_input(input)?;
    }
    for out in outputs {
        for input in inputs {
            if same_file(out, input) {
                return Err(ToolsError::Usage(format!(
                    "output {} is the input {}: choose another output path",
                    out.display(),
                    input.display()
                )));
            }
        }
        // A device or FIFO, also through links that only the kernel resolves (/dev/stdout
        // -> /proc/self/fd/1 -> "pipe:[..]"): written into, nothing to check in its folder.
        if std::fs::metadata(out).is_ok_and(|m| !m.is_file() && !m.is_dir()) {
            continue;
        }
        let target = resolve_links(out)?;
        refuse_replacing(&target, out)?;
        if let Ok(m) = std::fs::metadata(&target)
            && !m.is_file()
        {
            if m.is_dir() {
                return Err(ToolsError::Usage(format!(
                    "output {} is a directory: give a file path",
                    out.display()
                )));
            }
            // A device or FIFO is written into; nothing to check in its folder.
            continue;
        }
        // A name the file system cannot hold (or whose temporary name it cannot) would
        // fail only once the work is done.
        schemas::limits::check_output_name(&target)
            .map_err(|e| ToolsError::Usage(format!("cannot write {}: {e}", out.display())))?;
        check_dir_writable(parent_dir(&target), out)?;
    }
    Ok(())
}

/// [`check_outputs`] for a tool that reads one run and writes the outputs that were asked
/// for (`None`: not asked).
pub fn check_run_outputs(run: &Path, outputs: &[Option<&PathBuf>]) -> Result<()> {
    let outputs: Vec<&Path> = outputs.iter().flatten().map(|p| p.as_path()).collect();
    check_outputs(&[run], &outputs)
}

/// Checks that `input` exists and is a regular file (a directory or a missing path is a
/// usage error with one clear reason).
pub fn check_input(input: &Path) -> Result<()> {
    match std::fs::metadata(input) {
        Ok(m) if m.is_dir() => Err(ToolsError::Usage(format!(
            "{} is a directory, not a run file",
            input.display()
        ))),
        Ok(_) => Ok(()),
        Err(e) => Err(ToolsError::Usage(format!(
            "cannot open {}: {}",
            input.display(),
            e
        ))),
    }
}

/// Checks that a folder an output goes into exists and accepts new files, by creating and
/// removing a probe file (permission bits alone say nothing for root or read-only mounts).
pub fn check_dir_writable(dir: &Path, out: &Path) -> Result<()> {
    match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => {
            return Err(ToolsError::Usage(format!(
                "cannot write {}: {} is not a folder",
                out.display(),
                dir.display()
            )));
        }
        Err(e) => {
            return Err(ToolsError::Usage(format!(
                "cannot write {}: folder {}: {}",
                out.display(),
                dir.display(),
                e
            )));
        }
    }
    schemas::writer::probe_dir(dir).map_err(|e| {
        ToolsError::Usage(format!(
            "cannot write {} in folder {}: {e}",
            out.display(),
            dir.display()
        ))
    })
}

/// Refuses to replace what a tool must never replace: a run file, a file being recorded,
/// another user's file (see the module docs). Anything else, or nothing, at `target` passes.
pub fn refuse_replacing(target: &Path, shown: &Path) -> Result<()> {
    use std::os::unix::fs::MetadataExt;
    let Ok(m) = std::fs::metadata(target) else {
        return Ok(());
    };
    if !m.is_file() {
        return Ok(());
    }
    let refuse = |why: String| {
        Err(ToolsError::Usage(format!(
            "output {}: {why}",
            shown.display()
        )))
    };
    if schemas::writer::being_written(target) {
        return refuse("a granrot-sim is recording this file; choose another output path".into());
    }
    if schemas::writer::is_mcap_file(target) {
        return refuse(
            "is a run file (MCAP), which no tool replaces; choose another output path".into(),
        );
    }
    // SAFETY: geteuid has no preconditions and cannot fail.
    let me = unsafe { libc::geteuid() };
    if m.uid() != me {
        return refuse(format!(
            "belongs to another user (uid {}), whose file no tool replaces; choose another output path",
            m.uid()
        ));
    }
    Ok(())
}

enum Mode {
    /// A temporary file beside `target`, renamed over it on commit.
    Replace { tmp: PathBuf },
    /// `target` is a device or FIFO that can seek: written into directly.
    Direct,
    /// `target` is a pipe, socket or terminal (it cannot seek, and what is written cannot
    /// be taken back): the output is written to an unlinked temporary file and copied into
    /// `device` only on commit, so a failed tool sends nothing.
    Spool { device: File },
}

/// A file written in a stream and put in place only on [`AtomicFile::commit`] (see the
/// module docs for symlinks and devices). Dropped uncommitted, the temporary file is
/// removed and the target left as it was.
pub struct AtomicFile {
    /// The path the user gave (named in errors).
    shown: PathBuf,
    /// The file finally written (symlinks resolved).
    target: PathBuf,
    mode: Mode,
    file: Option<BufWriter<File>>,
}

impl AtomicFile {
    pub fn create(path: &Path) -> Result<AtomicFile> {
        // Devices and FIFOs are opened by the path given, so that links only the kernel
        // resolves (/dev/stdout -> /proc/self/fd/1 -> "pipe:[..]") reach them.
        let (target, existing) = match std::fs::metadata(path) {
            Ok(m) if !m.is_file() && !m.is_dir() => (path.to_path_buf(), Some(m)),
            _ => {
                let target = resolve_links(path)?;
                let existing = std::fs::metadata(&target).ok();
                (target, existing)
            }
        };
        let (mode, file) = match &existing {
            Some(m) if !m.is_file() && !m.is_dir() => {
                let mut f = std::fs::OpenOptions::new()
                    .write(true)
                    .open(&target)
                    .map_err(|e| io_err(path, e))?;
                if f.stream_position().is_ok() {
                    (Mode::Direct, f)
                } else {
                    let spool = spool_file().map_err(|e| io_err(path, e))?;
                    (Mode::Spool { device: f }, spool)
                }
            }
            Some(m) if m.is_dir() => {
                return Err(ToolsError::Usage(format!(
                    "output {} is a directory: give a file path",
                    path.display()
                )));
            }
            _ => {
                refuse_replacing(&target, path)?;
                let name = target.file_name().ok_or_else(|| {
                    ToolsError::Usage(format!("{} is not a file path", path.display()))
                })?;
                let tmp = parent_dir(&target).join(format!(
                    ".{}.tmp-{}",
                    name.to_string_lossy(),
                    std::process::id()
                ));
                let f = File::create(&tmp).map_err(|e| io_err(path, e))?;
                // A replaced file keeps its permissions.
                if let Some(m) = &existing {
                    let _ = f.set_permissions(m.permissions());
                }
                (Mode::Replace { tmp }, f)
            }
        };
        Ok(AtomicFile {
            shown: path.to_path_buf(),
            target,
            mode,
            file: Some(BufWriter::with_capacity(1 << 20, file)),
        })
    }

    /// The path as given.
    pub fn path(&self) -> &Path {
        &self.shown
    }

    pub fn writer(&mut self) -> &mut BufWriter<File> {
        self.file.as_mut().expect("open until commit")
    }

    /// Writes bytes; errors name the target file.
    pub fn write_all(&mut self, bytes: &[u8]) -> Result<()> {
        let shown = self.shown.clone();
        self.writer()
            .write_all(bytes)
            .map_err(|e| io_err(&shown, e))
    }

    /// Overwrites bytes at `offset` (before the end), then returns to the end.
    pub fn patch(&mut self, offset: u64, bytes: &[u8]) -> Result<()> {
        let shown = self.shown.clone();
        let w = self.writer();
        (|| {
            let end = w.stream_position()?;
            w.seek(std::io::SeekFrom::Start(offset))?;
            w.write_all(bytes)?;
            w.seek(std::io::SeekFrom::Start(end))?;
            Ok(())
        })()
        .map_err(|e| io_err(&shown, e))
    }

    pub fn position(&mut self) -> Result<u64> {
        let shown = self.shown.clone();
        self.writer()
            .stream_position()
            .map_err(|e| io_err(&shown, e))
    }

    /// Flushes, syncs and puts the file in place; returns the path as given.
    pub fn commit(self) -> Result<PathBuf> {
        self.commit_len().map(|(p, _)| p)
    }

    /// [`AtomicFile::commit`], also returning the bytes written (for a seekable device,
    /// its position at the end).
    pub fn commit_len(mut self) -> Result<(PathBuf, u64)> {
        let mut w = self.file.take().expect("open until commit");
        let mut len = 0;
        let result = (|| {
            len = w.stream_position()?;
            let f = w.into_inner().map_err(|e| e.into_error())?;
            match &self.mode {
                Mode::Replace { tmp } => {
                    f.sync_all()?;
                    // A recording may have started on the target while this file was
                    // written; renaming over it would send that run into an unlinked file.
                    if schemas::writer::being_written(&self.target) {
                        return Err(std::io::Error::other(
                            "a granrot-sim started recording this file meanwhile; the output was not written",
                        ));
                    }
                    std::fs::rename(tmp, &self.target)
                }
                // Devices need not support fsync; the data was handed over by the flush.
                Mode::Direct => Ok(()),
                Mode::Spool { device } => {
                    let mut f = f;
                    f.rewind()?;
                    match std::io::copy(&mut f, &mut &*device) {
                        // The reader took what it wanted (`| head`), as for printed text.
                        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
                        other => other.map(|_| ()),
                    }
                }
            }
        })();
        if let (Err(_), Mode::Replace { tmp }) = (&result, &self.mode) {
            let _ = std::fs::remove_file(tmp);
        }
        result.map_err(|e| io_err(&self.shown, e))?;
        Ok((self.shown.clone(), len))
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.file.take().is_some()
            && let Mode::Replace { tmp } = &self.mode
        {
            let _ = std::fs::remove_file(tmp);
        }
    }
}

/// An unlinked temporary file (nothing to clean up, whatever happens to the process).
fn spool_file() -> std::io::Result<File> {
    let dir = std::env::temp_dir();
    for k in 0..100u32 {
        let p = dir.join(format!(".granrot-spool-{}-{k}", std::process::id()));
        match std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .open(&p)
        {
            Ok(f) => {
                std::fs::remove_file(&p)?;
                return Ok(f);
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
    Err(std::io::Error::other(format!(
        "no free temporary file name in {}",
        dir.display()
    )))
}

/// Whether `path` is this process's standard output (`-`, /dev/stdout, or the file or pipe
/// it is by another name).
pub fn is_stdout(path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    if path == Path::new("-") {
        return true;
    }
    let (Ok(out), Ok(p)) = (std::fs::metadata("/dev/stdout"), std::fs::metadata(path)) else {
        return false;
    };
    (out.dev(), out.ino()) == (p.dev(), p.ino())
}

/// Writes `bytes` to `path` as [`AtomicFile`] does: replaced atomically, written through
/// symlinks, written into devices. Standard output (`-`, /dev/stdout, or the file it is
/// redirected to) is written in place, in one piece: the bytes are complete before
/// anything is written, and a file that the shell opened for us must not be replaced.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    if is_stdout(path) {
        let mut out = std::io::stdout().lock();
        return match out.write_all(bytes).and_then(|_| out.flush()) {
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
            other => other.map_err(|e| io_err(path, e)),
        };
    }
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes)?;
    f.commit().map(|_| ())
}

/// Formats an optional number for CSV (empty when absent or not finite).
pub fn csv_num(v: Option<f64>, decimals: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.decimals$}"),
        _ => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("granrot-output-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn replaces_the_whole_file() {
        let dir = scratch("replace");
        let p = dir.join("out.txt");
        write_atomic(&p, b"first, longer content").unwrap();
        write_atomic(&p, b"second").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"second");
        // No temporary file is left.
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn writes_through_a_symlink_and_keeps_it() {
        let dir = scratch("link");
        let real = dir.join("real.txt");
        let link = dir.join("link.txt");
        std::fs::write(&real, b"old").unwrap();
        std::os::unix::fs::symlink("real.txt", &link).unwrap();
        write_atomic(&link, b"new").unwrap();
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(std::fs::read(&real).unwrap(), b"new");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A character device made in a scratch folder (never the system's /dev/null); None
    /// where this user may not make device nodes.
    fn scratch_null(dir: &Path) -> Option<PathBuf> {
        let p = dir.join("null");
        let c = std::ffi::CString::new(p.to_str()?).ok()?;
        // SAFETY: a valid NUL-terminated path; makedev(1, 3) is the null device.
        let r = unsafe { libc::mknod(c.as_ptr(), libc::S_IFCHR | 0o666, libc::makedev(1, 3)) };
        (r == 0).then_some(p)
    }

    #[test]
    fn writes_into_a_device_without_replacing_it() {
        use std::os::unix::fs::FileTypeExt;
        let dir = scratch("device");
        let Some(null) = scratch_null(&dir) else {
            eprintln!("skipped: cannot make a device node here (not root)");
            return;
        };
        write_atomic(&null, b"discarded").unwrap();
        let m = std::fs::symlink_metadata(&null).unwrap();
        assert!(m.file_type().is_char_device());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_pipe_gets_the_output_only_once_it_is_complete() {
        use std::os::unix::fs::FileTypeExt;
        let dir = scratch("fifo");
        let fifo = dir.join("fifo");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: a valid NUL-terminated path in a scratch folder.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let read_all = |p: &Path| {
            let p = p.to_path_buf();
            std::thread::spawn(move || std::fs::read(&p).unwrap())
        };
        // Abandoned (a failed tool): the reader sees the end at once, and nothing before it.
        let reader = read_all(&fifo);
        {
            let mut f = AtomicFile::create(&fifo).unwrap();
            f.write_all(b"half of an output").unwrap();
        }
        assert_eq!(reader.join().unwrap(), b"");
        // Committed: every byte, patches included (a pipe cannot seek; the spool can).
        let reader = read_all(&fifo);
        let mut f = AtomicFile::create(&fifo).unwrap();
        f.write_all(b"abcdef").unwrap();
        f.patch(1, b"XY").unwrap();
        f.write_all(b"g").unwrap();
        assert_eq!(f.commit_len().unwrap().1, 7);
        assert_eq!(reader.join().unwrap(), b"aXYdefg");
        // The FIFO is still there, and nothing else was left in its folder.
        assert!(
            std::fs::symlink_metadata(&fifo)
                .unwrap()
                .file_type()
                .is_fifo()
        );
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn run_files_and_files_being_recorded_are_never_replaced() {
        let dir = scratch("runfile");
        // A run file: the MCAP magic at its start is enough to refuse it.
        let run = dir.join("run.mcap");
        let mut bytes = b"\x89MCAP0\r\n".to_vec();
        bytes.extend_from_slice(b"the rest of a recording");
        std::fs::write(&run, &bytes).unwrap();
        let e = write_atomic(&run, b"an export").unwrap_err();
        assert!(e.to_string().contains("is a run file"), "{e}");
        let e = check_outputs(&[], &[&run]).unwrap_err();
        assert!(matches!(e, ToolsError::Usage(_)), "{e}");
        assert_eq!(std::fs::read(&run).unwrap(), bytes);
        // A file a writer holds the lock of, before it has written anything.
        let fresh = dir.join("fresh.mcap");
        let lock = schemas::writer::lock_output(&fresh).unwrap();
        let e = write_atomic(&fresh, b"an export").unwrap_err();
        assert!(e.to_string().contains("is recording this file"), "{e}");
        assert!(check_outputs(&[], &[&fresh]).is_err());
        drop(lock);
        // Once the writer is gone, an ordinary file is replaced as before.
        write_atomic(&fresh, b"an export").unwrap();
        assert_eq!(std::fs::read(&fresh).unwrap(), b"an export");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failed_stream_leaves_no_temporary_file_and_the_old_content() {
        let dir = scratch("drop");
        let p = dir.join("out.txt");
        std::fs::write(&p, b"kept").unwrap();
        {
            let mut f = AtomicFile::create(&p).unwrap();
            f.write_all(b"half").unwrap();
            // dropped without commit
        }
        assert_eq!(std::fs::read(&p).unwrap(), b"kept");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn outputs_that_are_inputs_by_any_path_are_refused() {
        let dir = scratch("guard");
        let input = dir.join("run.mcap");
        std::fs::write(&input, b"x").unwrap();
        let dotted = dir.join(".").join("run.mcap");
        let link = dir.join("link.mcap");
        let hard = dir.join("hard.mcap");
        std::os::unix::fs::symlink(&input, &link).unwrap();
        std::fs::hard_link(&input, &hard).unwrap();
        for out in [&input, &dotted, &link, &hard] {
            let e = check_outputs(&[&input], &[out]).unwrap_err();
            assert!(matches!(e, ToolsError::Usage(_)), "{e}");
        }
        assert!(check_outputs(&[&input], &[&dir.join("other.png")]).is_ok());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn missing_folders_and_inputs_are_usage_errors() {
        let e = check_outputs(&[], &[Path::new("/nonexistent-granrot-dir/x.png")]).unwrap_err();
        assert!(matches!(e, ToolsError::Usage(_)), "{e}");
        let e = check_input(Path::new("/nonexistent-granrot-run.mcap")).unwrap_err();
        assert!(e.to_string().contains("No such file"), "{e}");
        let e = check_input(Path::new("/tmp")).unwrap_err();
        assert!(e.to_string().contains("is a directory"), "{e}");
    }

    #[test]
    fn missing_directory_is_an_error_not_a_panic() {
        let p = Path::new("/nonexistent-granrot-dir/x.png");
        assert!(write_atomic(p, b"x").is_err());
    }

    #[test]
    fn csv_numbers() {
        assert_eq!(csv_num(Some(1.23456), 2), "1.23");
        assert_eq!(csv_num(Some(f64::NAN), 2), "");
        assert_eq!(csv_num(None, 2), "");
    }
}
