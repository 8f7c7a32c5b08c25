//! Bounds on what a user's input can make a program read or allocate, shared by every
//! crate (they all depend on this one; `sim` does not depend on `tools`).
//!
//! Two kinds of input are bounded here:
//!
//! - **Files read whole** (TOML and JSON descriptions, configs, results): [`read_to_string`]
//!   and [`read`] read at most a given number of bytes and refuse a longer file, so that an
//!   endless input (`/dev/zero`, a FIFO fed forever, a huge sparse file) is refused after a
//!   bounded read instead of growing the process until the system kills it. Devices and
//!   FIFOs are read like files (`--config <(...)` works) but through the same bound.
//! - **Run files** are memory-mapped by the reader, which a device or FIFO cannot be:
//!   [`check_run_file`] refuses those up front with a reason a user can act on (the kernel's
//!   own, "No such device", names nothing).
//!
//! The errors are `std::io::Error`s (kind `FileTooLarge` or `InvalidInput`) so that the
//! helpers replace `std::fs::read_to_string` in place and each caller keeps attaching the
//! path in its own error type.
//!
//! Sizes computed from options (grids, cell counts, seed ranges) are bounded where they are
//! computed, with checked arithmetic; [`count`] turns a computed floating-point count into
//! an integer only when it is finite and within its bound.

use std::io::Read;
use std::path::Path;

/// Most bytes of a TOML or JSON description read whole (a run config, a sweep description,
/// a bench output, a study's `results.json`, a summary): 16 MiB, a thousand times the
/// largest one granrot writes for itself (a full `results.json` is ~100 kB).
pub const MAX_DESCRIPTION_BYTES: u64 = 16 << 20;

/// Most bytes of a sweep's `plan.json`, which holds every run's resolved configuration:
/// 100,000 runs (the most a sweep may have) at ~2 kB each fit within 256 MiB.
pub const MAX_PLAN_BYTES: u64 = 256 << 20;

/// Most bytes of a log read whole (a run's log for its last line, Slurm's job-completion
/// file): 256 MiB, far beyond a run's log (a few MB for hours of progress lines).
pub const MAX_LOG_BYTES: u64 = 256 << 20;

/// Most bytes a file's name may have on the file systems granrot writes to (`NAME_MAX` of
/// Linux's ext4, XFS, Btrfs, tmpfs).
pub const MAX_NAME_BYTES: usize = 255;

/// Bytes the temporary file written beside an output adds to its name
/// (`.<name>.tmp-<pid>`: a dot, `.tmp-` and a process id of at most 7 digits), so that an
/// output whose own name fits but whose temporary one does not is refused up front.
pub const TEMP_NAME_EXTRA: usize = 1 + 5 + 7;

/// A number as people write it in a message: plain for ordinary magnitudes, with an
/// exponent for the absurd ones (`1.3e-18`, not 18 zeros; `1e300`, not 300 digits).
pub fn num(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..1e7).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// `n` bytes as people read them: `16 MiB`, `512 kiB`, `100 bytes`.
pub fn bytes_text(n: u64) -> String {
    if n >= 1 << 20 && n.is_multiple_of(1 << 20) {
        format!("{} MiB", n >> 20)
    } else if n >= 1 << 10 && n.is_multiple_of(1 << 10) {
        format!("{} kiB", n >> 10)
    } else {
        format!("{n} bytes")
    }
}

fn too_large(limit: u64) -> std::io::Error {
    std::io::Error::new(
        std::io::ErrorKind::FileTooLarge,
        format!(
            "longer than {}, the most granrot reads of such a file (an endless input such as /dev/zero or a FIFO is cut off there); give the file itself",
            bytes_text(limit)
        ),
    )
}

/// Reads at most `limit` bytes of `path`; a longer file (or one that never ends) is refused
/// with an error of kind `FileTooLarge` naming the limit, after reading `limit + 1` bytes.
pub fn read(path: impl AsRef<Path>, limit: u64) -> std::io::Result<Vec<u8>> {
    let file = std::fs::File::open(path)?;
    // A regular file's length is known: refuse it before reading anything.
    if let Ok(m) = file.metadata()
        && m.is_file()
        && m.len() > limit
    {
        return Err(too_large(limit));
    }
    let mut bytes = Vec::new();
    file.take(limit.saturating_add(1)).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(too_large(limit));
    }
    Ok(bytes)
}

/// [`read`] as UTF-8 text; other bytes are an error of kind `InvalidData`.
pub fn read_to_string(path: impl AsRef<Path>, limit: u64) -> std::io::Result<String> {
    String::from_utf8(read(path, limit)?).map_err(|_| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "not UTF-8 text (a TOML or JSON file was expected)",
        )
    })
}

/// What a path that is not a regular file is, in words, when it is one of the kinds a
/// memory-mapped run file cannot be.
fn special_kind(m: &std::fs::Metadata) -> Option<&'static str> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = m.file_type();
        if t.is_char_device() {
            return Some("a character device");
        }
        if t.is_block_device() {
            return Some("a block device");
        }
        if t.is_fifo() {
            return Some("a FIFO (named pipe)");
        }
        if t.is_socket() {
            return Some("a socket");
        }
    }
    if m.is_dir() {
        return Some("a directory");
    }
    (!m.is_file()).then_some("not a regular file")
}

/// Checks that `path` is a regular file that a run can be read from (memory-mapped): a
/// directory, a device, a FIFO or a socket is an error of kind `InvalidInput` saying which
/// it is. A missing file is the system's `NotFound`.
pub fn check_run_file(path: impl AsRef<Path>) -> std::io::Result<()> {
    let m = std::fs::metadata(path)?;
    match special_kind(&m) {
        None => Ok(()),
        Some(kind) => Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("{kind}, not a run file: give a .mcap file written by granrot-sim"),
        )),
    }
}

/// Checks that an output's file name, and the temporary name written beside it while it is
/// being written, fit in [`MAX_NAME_BYTES`]; otherwise says how long it is and the most it
/// may be. Paths without a file name (`/`, `..`) pass: they are refused elsewhere as not
/// files.
pub fn check_output_name(path: impl AsRef<Path>) -> Result<(), String> {
    let Some(name) = path.as_ref().file_name() else {
        return Ok(());
    };
    let len = name.as_encoded_bytes().len();
    let most = MAX_NAME_BYTES - TEMP_NAME_EXTRA;
    if len > most {
        return Err(format!(
            "the file name is {len} bytes long; at most {most} fit (with the temporary name beside it, {MAX_NAME_BYTES} is the file systems' limit): choose a shorter name"
        ));
    }
    Ok(())
}

/// The count `x` (a computed number of cells, slices, steps...) as an integer when it is
/// finite, not negative and at most `bound`; `None` otherwise (a NaN or an infinity never
/// becomes a count, and nothing past the bound is ever cast, so no cast saturates).
pub fn count(x: f64, bound: u64) -> Option<u64> {
    // `bound as f64` rounds up for bounds above 2^53; the final comparison in integers
    // keeps such a bound exact.
    // 2^64 and above are past every u64, whatever the bound.
    if !(x >= 0.0 && x <= bound as f64 && x < 18_446_744_073_709_551_616.0) {
        return None;
    }
    let n = x as u64;
    (n <= bound).then_some(n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn scratch(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("granrot-limits-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_file_at_the_limit_is_read_and_one_byte_more_is_refused() {
        let d = scratch("limit");
        let p = d.join("a.toml");
        std::fs::write(&p, vec![b'x'; 100]).unwrap();
        assert_eq!(read(&p, 100).unwrap().len(), 100);
        let e = read(&p, 99).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::FileTooLarge);
        assert!(e.to_string().contains("99 bytes"), "{e}");
        std::fs::remove_dir_all(d).unwrap();
    }

    #[test]
    fn a_huge_sparse_file_is_refused_without_being_read() {
        let d = scratch("sparse");
        let p = d.join("big.json");
        let f = std::fs::File::create(&p).unwrap();
        f.set_len(1 << 40).unwrap();
        let t = std::time::Instant::now();
        let e = read_to_string(&p, MAX_DESCRIPTION_BYTES).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::FileTooLarge);
        assert!(e.to_string().contains("16 MiB"), "{e}");
        assert!(t.elapsed().as_secs_f64() < 1.0);
        std::fs::remove_dir_all(d).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn an_endless_fifo_is_cut_off_at_the_limit() {
        use std::io::Write;
        let d = scratch("fifo");
        let p = d.join("endless");
        let made = std::process::Command::new("mkfifo")
            .arg(&p)
            .status()
            .unwrap();
        assert!(made.success());
        let writer = {
            let p = p.clone();
            std::thread::spawn(move || {
                let mut f = std::fs::OpenOptions::new().write(true).open(p).unwrap();
                let block = [0u8; 4096];
                // Until the reader hangs up (EPIPE): an input that never ends.
                while f.write_all(&block).is_ok() {}
            })
        };
        let e = read(&p, 1 << 20).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::FileTooLarge);
        writer.join().unwrap();
        assert!(check_run_file(&p).unwrap_err().to_string().contains("FIFO"));
        std::fs::remove_dir_all(d).unwrap();
    }

    #[test]
    fn devices_and_folders_are_not_run_files() {
        let e = check_run_file("/dev/null").unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidInput);
        assert!(e.to_string().contains("character device"), "{e}");
        assert!(
            check_run_file("/")
                .unwrap_err()
                .to_string()
                .contains("directory")
        );
        assert_eq!(
            check_run_file("/nonexistent/x.mcap").unwrap_err().kind(),
            std::io::ErrorKind::NotFound
        );
    }

    #[test]
    fn output_names_leave_room_for_the_temporary_name() {
        let most = MAX_NAME_BYTES - TEMP_NAME_EXTRA;
        assert!(check_output_name(format!("/tmp/{}", "a".repeat(most))).is_ok());
        let e = check_output_name(format!("/tmp/{}", "a".repeat(most + 1))).unwrap_err();
        assert!(e.contains(&format!("{} bytes", most + 1)) && e.contains(&most.to_string()));
        assert!(check_output_name("/").is_ok());
    }

    proptest! {
        /// A count is accepted exactly up to its bound, and never from NaN, an infinity or
        /// a negative number (the casts that used to saturate).
        #[test]
        fn count_accepts_exactly_up_to_the_bound(bound in 0u64..(1 << 40), d in -3i64..=3) {
            let x = bound as f64 + d as f64;
            let got = count(x, bound);
            if x >= 0.0 && x <= bound as f64 {
                prop_assert_eq!(got, Some(x as u64));
            } else {
                prop_assert_eq!(got, None);
            }
        }

        #[test]
        fn count_never_casts_past_the_bound(x in proptest::num::f64::ANY, bound in any::<u64>()) {
            if let Some(n) = count(x, bound) {
                prop_assert!(n <= bound);
                prop_assert!(x.is_finite() && x >= 0.0);
                // The integer part, not a saturated cast.
                prop_assert!((n as f64 - x.trunc()).abs() <= x * f64::EPSILON);
            }
        }
    }

    #[test]
    fn count_at_the_top_of_u64() {
        assert_eq!(count(f64::NAN, u64::MAX), None);
        assert_eq!(count(f64::INFINITY, u64::MAX), None);
        assert_eq!(count(-0.5, 10), None);
        // 2^64 as f64 is past u64::MAX: refused, not saturated to u64::MAX.
        assert_eq!(count(18446744073709551616.0, u64::MAX), None);
        assert_eq!(
            count(18446744073709549568.0, u64::MAX),
            Some(18446744073709549568)
        );
        assert_eq!(count(2f64.powi(53), 1 << 53), Some(1 << 53));
        assert_eq!(count(2f64.powi(53) + 2.0, 1 << 53), None);
    }
}
