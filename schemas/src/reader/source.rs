//! The bytes of a run: a file read with positioned reads and never memory-mapped, bytes in
//! memory, or any [`Read`] + [`Seek`].
//!
//! A mapped file that another program truncates kills its reader with SIGBUS the next time a
//! vanished page is touched (a new `granrot-sim -o` over a file being exported). Positioned
//! reads of the size known at opening instead meet the end early, which is an
//! [`Error::Shrunk`] naming the file. Every length read from the file is checked against
//! that size before a buffer is allocated for it.
//!
//! A file is read with `pread` from any number of threads at once (the tools read chunks in
//! parallel); bytes in memory are copied out of their slice; another reader is seeked and read
//! under a lock, one range at a time. A reader that ends before the length it reported when
//! it was opened is treated like a file that shrank.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::ops::Range;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use crate::{Error, Result};

/// A reader the run reader can share between threads.
pub(crate) trait ReadSeek: Read + Seek + Send {}
impl<T: Read + Seek + Send> ReadSeek for T {}

enum Bytes {
    File(File),
    Memory(Vec<u8>),
    Stream(Mutex<Box<dyn ReadSeek>>),
}

pub(crate) struct Source {
    bytes: Bytes,
    /// The file's path, or what a source in memory or a stream is called in errors.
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
            bytes: Bytes::File(file),
            path: path.to_owned(),
            len,
        })
    }

    pub(crate) fn memory(bytes: Vec<u8>, name: &str) -> Self {
        Self {
            len: bytes.len() as u64,
            bytes: Bytes::Memory(bytes),
            path: PathBuf::from(name),
        }
    }

    pub(crate) fn stream(mut reader: Box<dyn ReadSeek>, name: &str) -> Result<Self> {
        let path = PathBuf::from(name);
        let len = reader.seek(SeekFrom::End(0)).map_err(|cause| Error::Io {
            path: path.clone(),
            cause,
        })?;
        Ok(Self {
            bytes: Bytes::Stream(Mutex::new(reader)),
            path,
            len,
        })
    }

    pub(crate) fn path(&self) -> &Path {
        &self.path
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
        let read = match &self.bytes {
            Bytes::File(file) => file.read_exact_at(&mut out, range.start),
            Bytes::Memory(bytes) => {
                // Within len, checked above.
                out.copy_from_slice(&bytes[range.start as usize..range.end as usize]);
                Ok(())
            }
            Bytes::Stream(reader) => match reader.lock() {
                Ok(mut reader) => reader
                    .seek(SeekFrom::Start(range.start))
                    .and_then(|_| reader.read_exact(&mut out)),
                // A thread panicked while it held the reader: its position is unknown.
                Err(_) => Err(std::io::Error::other("the reader was left mid-read")),
            },
        };
        match read {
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
        let now = match &self.bytes {
            Bytes::File(file) => file.metadata().map(|m| m.len()).unwrap_or(0),
            Bytes::Memory(bytes) => bytes.len() as u64,
            Bytes::Stream(reader) => reader
                .lock()
                .ok()
                .and_then(|mut r| r.seek(SeekFrom::End(0)).ok())
                .unwrap_or(0),
        };
        Error::Shrunk {
            path: self.path.clone(),
            was: self.len,
            now,
        }
    }
}
