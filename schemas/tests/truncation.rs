//! Files of a killed writer: no summary, possibly a partial chunk at the end. The reader must
//! return exactly the messages of the complete chunks and never panic.

use std::path::Path;

use crate::common::*;
use schemas::reader::RunReader;
use schemas::{RunWriter, WriterOptions, topics};

/// Writes diagnostics 0..n, flushing after every `flush_every`, and returns the writer unfinished.
fn write_unfinished(path: &Path, n: u64, flush_every: u64) -> RunWriter {
    let options = WriterOptions {
        // Large enough that only the explicit flushes close chunks.
        chunk_size: 1 << 30,
        flush_interval: None,
        ..WriterOptions::default()
    };
    let mut w = RunWriter::create(path, options, &metadata(), TOML).unwrap();
    w.write_particles(0.0, &particles()).unwrap();
    for k in 0..n {
        w.write_diagnostics(&diagnostics(k)).unwrap();
        w.write_frame(10 * k, k as f64, 0.0, &positions(k), 0.001)
            .unwrap();
        if (k + 1) % flush_every == 0 {
            w.flush().unwrap();
        }
    }
    w
}

fn diagnostics_steps(reader: &RunReader) -> Vec<u64> {
    reader.diagnostics().map(|d| d.unwrap().step / 10).collect()
}

#[test]
fn dropped_writer_keeps_everything_but_is_truncated() {
    let dir = scratch("dropped");
    let path = dir.join("run.mcap");
    let w = write_unfinished(&path, 13, 4);
    drop(w);
    let reader = RunReader::open(&path).unwrap();
    assert!(!reader.is_complete());
    // Drop flushes the open chunk, so nothing is lost; only the summary is missing.
    assert_eq!(diagnostics_steps(&reader), (0..13).collect::<Vec<_>>());
    assert_eq!(reader.message_counts()[topics::FRAME], 13);
    assert_eq!(reader.frames().count(), 13);
    assert_eq!(reader.metadata(), &metadata());
    assert_eq!(reader.run_toml(), Some(TOML));
    assert_eq!(reader.particles().unwrap(), Some(particles()));
    assert_eq!(reader.time_range(), Some((0.0, 12.0)));
}

#[test]
fn killed_writer_loses_only_the_open_chunk() {
    let dir = scratch("killed");
    let path = dir.join("run.mcap");
    let w = write_unfinished(&path, 10, 4);
    // A kill runs no destructor: what is on disk is what was flushed (messages 0..8).
    std::mem::forget(w);
    let reader = RunReader::open(&path).unwrap();
    assert!(!reader.is_complete());
    assert_eq!(diagnostics_steps(&reader), (0..8).collect::<Vec<_>>());
    assert_eq!(reader.message_counts()[topics::DIAGNOSTICS], 8);
    let info = schemas::info::summarize(&path).unwrap();
    assert!(!info.complete);
    assert!(info.to_string().contains("TRUNCATED"));
}

#[test]
fn truncation_at_any_offset_yields_a_prefix_of_whole_chunks() {
    let dir = scratch("cut");
    let path = dir.join("full.mcap");
    let w = write_unfinished(&path, 12, 3);
    w.finish().unwrap();
    let full = std::fs::read(&path).unwrap();
    let reader = RunReader::open(&path).unwrap();
    assert!(reader.is_complete());
    let all = diagnostics_steps(&reader);
    assert_eq!(all, (0..12).collect::<Vec<_>>());

    let cut_path = dir.join("cut.mcap");
    let mut seen_lengths = std::collections::BTreeSet::new();
    let mut first_readable = None;
    let step = (full.len() / 300).max(1);
    for cut in (0..full.len()).step_by(step).chain([full.len() - 1]) {
        std::fs::write(&cut_path, &full[..cut]).unwrap();
        let Ok(reader) = RunReader::open(&cut_path) else {
            // Only a cut before the metadata record (written at creation) may make the file
            // unreadable, so once a cut was readable every longer one must be.
            assert!(
                first_readable.is_none(),
                "cut at {cut} unreadable, {first_readable:?} was"
            );
            continue;
        };
        first_readable.get_or_insert(cut);
        assert!(!reader.is_complete(), "cut at {cut}");
        let got = diagnostics_steps(&reader);
        // Chunks hold 3 messages each, so whole chunks give multiples of 3.
        assert_eq!(got, all[..got.len()], "cut at {cut}");
        assert_eq!(got.len() % 3, 0, "cut at {cut}: {got:?}");
        assert_eq!(reader.frames().count(), got.len());
        assert_eq!(
            reader.message_counts()[topics::DIAGNOSTICS],
            got.len() as u64
        );
        seen_lengths.insert(got.len());
    }
    // The cuts went through every chunk.
    assert_eq!(
        seen_lengths.into_iter().collect::<Vec<_>>(),
        vec![0, 3, 6, 9, 12]
    );
}

#[test]
fn corrupted_bytes_never_panic() {
    let dir = scratch("corrupt");
    let path = dir.join("full.mcap");
    let w = write_unfinished(&path, 6, 2);
    w.finish().unwrap();
    let full = std::fs::read(&path).unwrap();
    let bad_path = dir.join("bad.mcap");
    let mut rng = Lcg(99);
    for round in 0..300 {
        let mut bytes = full.clone();
        let flips = 1 + round % 8;
        for _ in 0..flips {
            let at = (rng.next() * bytes.len() as f64) as usize;
            bytes[at] = (rng.next() * 256.0) as u8;
        }
        std::fs::write(&bad_path, &bytes).unwrap();
        if let Ok(reader) = RunReader::open(&bad_path) {
            // Errors are fine; panics are not.
            let _ = reader.frames().count();
            let _ = reader.diagnostics().count();
            let _ = reader.last_checkpoint();
            let _ = reader.particles();
            let _ = schemas::info::summarize(&bad_path);
        }
    }
    std::fs::write(&bad_path, b"not an mcap file at all").unwrap();
    assert!(RunReader::open(&bad_path).is_err());
    std::fs::write(&bad_path, b"").unwrap();
    assert!(RunReader::open(&bad_path).is_err());
}

#[test]
fn a_file_cut_short_under_an_open_reader_is_an_error_not_a_crash() {
    // A mapped file truncated under its reader killed it with SIGBUS (a new granrot-sim -o
    // over a file being exported); the reader now reads with pread and says what happened.
    let dir = scratch("shrunk");
    let path = dir.join("run.mcap");
    write_unfinished(&path, 12, 4).finish().unwrap();
    let reader = RunReader::open(&path).unwrap();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&path)
        .unwrap()
        .set_len(100)
        .unwrap();
    let err = reader
        .frames()
        .find_map(Result::err)
        .expect("frames of a file cut to 100 bytes");
    let text = err.to_string();
    assert!(
        text.contains("shrank") && text.contains("run.mcap"),
        "{text}"
    );
    assert!(
        reader
            .diagnostics()
            .any(|d| matches!(d, Err(schemas::Error::Shrunk { .. })))
    );
}

#[test]
fn cut_and_garbled_bytes_read_as_far_as_they_are_whole() {
    // The same file as bytes in memory and through a reader: every cut reads the same
    // prefix as the file cut at that byte, and no garbled byte panics.
    let dir = scratch("cut-bytes");
    let path = dir.join("full.mcap");
    write_unfinished(&path, 12, 3).finish().unwrap();
    let full = std::fs::read(&path).unwrap();
    let cut_path = dir.join("cut.mcap");
    let step = (full.len() / 100).max(1);
    let mut readable = 0;
    for cut in (0..full.len()).step_by(step) {
        std::fs::write(&cut_path, &full[..cut]).unwrap();
        let from_file = RunReader::open(&cut_path).map(|r| diagnostics_steps(&r));
        let from_bytes = RunReader::from_bytes(full[..cut].to_vec());
        let from_reader = RunReader::from_reader(std::io::Cursor::new(full[..cut].to_vec()));
        match (from_file, from_bytes, from_reader) {
            (Ok(steps), Ok(bytes), Ok(reader)) => {
                assert!(!bytes.is_complete(), "cut at {cut}");
                assert_eq!(diagnostics_steps(&bytes), steps, "cut at {cut}");
                assert_eq!(diagnostics_steps(&reader), steps, "cut at {cut}");
                readable += 1;
            }
            (Err(_), Err(bytes), Err(_)) => assert!(
                matches!(
                    bytes,
                    schemas::Error::NotMcap { .. } | schemas::Error::Missing(_)
                ),
                "cut at {cut}: {bytes}"
            ),
            (file, bytes, reader) => panic!(
                "cut at {cut}: file {:?}, bytes {:?}, reader {:?}",
                file.err(),
                bytes.err(),
                reader.err()
            ),
        }
    }
    assert!(readable > 50, "{readable} of 100 cuts readable");

    let mut rng = Lcg(7);
    for round in 0..200 {
        let mut bytes = full.clone();
        for _ in 0..1 + round % 8 {
            let at = (rng.next() * bytes.len() as f64) as usize;
            bytes[at] = (rng.next() * 256.0) as u8;
        }
        if let Ok(reader) = RunReader::from_bytes(bytes) {
            // Errors and damage are fine; panics are not.
            let _ = reader.frames().count();
            let _ = reader.diagnostics().count();
            let _ = reader.last_checkpoint();
            let _ = reader.verify();
        }
    }
    let err = RunReader::from_bytes(b"not an mcap file at all".to_vec()).unwrap_err();
    assert!(matches!(&err, schemas::Error::NotMcap { path } if path.to_str() == Some("<bytes>")));
    assert!(matches!(
        RunReader::from_bytes(Vec::new()),
        Err(schemas::Error::NotMcap { .. })
    ));
}

/// A reader that says it is `len` bytes long but ends after `has` of them (a pipe that
/// closed, a file cut under a seekable wrapper).
struct ShortReader {
    bytes: std::io::Cursor<Vec<u8>>,
    len: u64,
}

impl std::io::Read for ShortReader {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.bytes.read(buf)
    }
}

impl std::io::Seek for ShortReader {
    fn seek(&mut self, to: std::io::SeekFrom) -> std::io::Result<u64> {
        match to {
            std::io::SeekFrom::End(d) => {
                let at = self.len.saturating_add_signed(d);
                self.bytes.set_position(at);
                Ok(at)
            }
            other => self.bytes.seek(other),
        }
    }
}

#[test]
fn a_reader_that_ends_early_is_a_shrunk_error() {
    let dir = scratch("short-reader");
    let path = dir.join("run.mcap");
    write_unfinished(&path, 12, 4).finish().unwrap();
    let full = std::fs::read(&path).unwrap();
    // The summary (at the end) was read at opening; the chunks are past what it holds now.
    let reader = RunReader::from_reader(std::io::Cursor::new(full.clone())).unwrap();
    assert_eq!(diagnostics_steps(&reader), (0..12).collect::<Vec<_>>());
    let short = ShortReader {
        len: full.len() as u64,
        bytes: std::io::Cursor::new(full[..200].to_vec()),
    };
    match RunReader::from_reader(short) {
        Ok(reader) => assert!(
            reader
                .diagnostics()
                .any(|d| matches!(d, Err(schemas::Error::Shrunk { .. })))
        ),
        Err(e) => assert!(matches!(e, schemas::Error::Shrunk { .. }), "{e}"),
    }
}
