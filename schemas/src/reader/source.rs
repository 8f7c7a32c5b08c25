//! The bytes of a run file, read with positioned reads and never memory-mapped.
//!
//! A mapped file that another program truncates kills its reader with SIGBUS the next time a
//! vanished page is touched (a new `granrot-sim -o` over a file being exported). Positioned
//! reads of the size known at opening instead meet the end early, which is an
//! [`Error::Shrunk`] naming the file. Every length read from the file is checked against
//! that size before a buffer is allocated for it.

use std::fs::File;
use std::ops::Range;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

use crate::{Error, Result};

pub(crate) struct Source {
    file: File,
    path: PathBuf,
    len: u64,
}

impl Source {
    pub(crate) fn open(path: &Path) -> Result<Self> {
        let io = |cause| Error::Io {
            path: path.to_owned(),
            cause,
        };
        let file = File::open(path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        Ok(Self {
            file,
            path: path.to_owned(),
            len,
        })
    }

    /// Size of the file when it was opened; nothing past it is ever read.
    pub(crate) fn len(&self) -> u64 {
        self.len
    }

    /// The bytes in `range`, which must lie within [`Self::len`]; a file that shrank since it
    /// was opened gives [`Error::Shrunk`].
    pub(crate) fn bytes(&self, range: Range<u64>) -> Result<Vec<u8>> {
        if range.start > range.end || range.end > self.len {
            return Err(Error::Missing(format!(
                "bytes {}..{} (past the end of the {}-byte file)",
                range.start, range.end, self.len
            )));
        }
        let mut out = vec![0; (range.end - range.start) as usize];
        match self.file.read_exact_at(&mut out, range.start) {
            Ok(()) => Ok(out),
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => Err(self.shrunk()),
            Err(cause) => Err(Error::Io {
                path: self.path.clone(),
                cause,
            }),
        }
    }

    /// The bytes in `range` if it lies within the file (None past its end).
    pub(crate) fn get(&self, range: Range<u64>) -> Result<Option<Vec<u8>>> {
        if range.start > range.end || range.end > self.len {
            return Ok(None);
        }
        self.bytes(range).map(Some)
    }

    fn shrunk(&self) -> Error {
        let now = self.file.metadata().map(|m| m.len()).unwrap_or(0);
        Error::Shrunk {
            path: self.path.clone(),
            was: self.len,
            now,
        }
    }
}
