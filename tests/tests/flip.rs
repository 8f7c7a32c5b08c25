//! One flipped byte costs at most the record it is in (README "Guarantees"): every byte of a
//! small run file (its magic, header, the metadata record and its copy, the run.toml
//! attachment, every chunk, the message indexes, the summary and the footer; of the
//! summary's six copies of one protobuf descriptor, one byte in 16) is flipped in turn, and
//! after each flip the reader:
//! - opens the file (a single flip never makes a run unreadable: the summary falls back to a
//!   scan, the parameters to their CRC-checked copy, the particles message to its copies
//!   beside the checkpoints, the leading magic to the footer's);
//! - reads back the run's parameters (metadata and run.toml) unchanged;
//! - reads every message outside a damaged chunk, and lists what it lost as damage;
//! - never panics, and never aborts under a 1 GiB address-space limit (a length field is
//!   not trusted for an allocation).
//!
//! `granrot-info` runs under the same limit on the flips of every record header and on a
//! seeded sample of the rest: it exits 0 with a warning for each damaged record, or 1 with
//! one line, and never dies of a signal. python/tests/test_flip.py is the Python package's
//! twin of this test.

use std::collections::BTreeMap;
use std::process::Command;

use granrot_e2e::{bin, scratch};
use schemas::RunReader;

/// Everything a reader can get out of a file, to compare a flipped copy with the original.
#[derive(Debug, PartialEq)]
struct Contents {
    metadata: schemas::RunMetadata,
    run_toml: Option<String>,
    /// Messages read per topic.
    read: BTreeMap<String, u64>,
    particles: Option<schemas::pb::Particles>,
    checkpoints: u64,
}

fn contents(r: &RunReader) -> Contents {
    let mut read = BTreeMap::new();
    for topic in r.message_counts().keys() {
        let mut n = 0;
        for m in r.raw_messages(topic, 0, u64::MAX) {
            m.expect("only I/O errors end a message stream");
            n += 1;
        }
        read.insert(topic.clone(), n);
    }
    for f in r.frames() {
        f.expect("frames outside a damaged chunk decode");
    }
    let checkpoints = r.checkpoints().filter(|c| c.is_ok()).count() as u64;
    Contents {
        metadata: r.metadata().clone(),
        run_toml: r.run_toml().map(str::to_owned),
        read,
        particles: r.particles().expect("particles decode"),
        checkpoints,
    }
}

/// The top-level records of an MCAP file: (opcode, start, end).
fn records(bytes: &[u8]) -> Vec<(u8, usize, usize)> {
    let mut out = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        out.push((bytes[pos], pos, pos + 9 + len));
        if bytes[pos] == 0x02 {
            break;
        }
        pos += 9 + len;
    }
    out
}

fn limit_address_space(bytes: u64) {
    let lim = libc::rlimit {
        rlim_cur: bytes,
        rlim_max: bytes,
    };
    // SAFETY: setrlimit with a valid struct; it only lowers this process's limit (and its
    // children's, which inherit it).
    assert_eq!(unsafe { libc::setrlimit(libc::RLIMIT_AS, &lim) }, 0);
}

/// Flips byte `at` in a scratch copy of the file and checks what the reader gets; true when
/// some messages were lost (always with a warning).
fn check_flip(
    copy: &mut [u8],
    at: usize,
    layout: &[(u8, usize, usize)],
    want: &Contents,
    flipped: &std::path::Path,
) -> bool {
    // A different, nonzero pattern per byte.
    let x = 1 + (at * 37 % 255) as u8;
    copy[at] ^= x;
    std::fs::write(flipped, &*copy).unwrap();
    copy[at] ^= x;
    let record = layout.iter().find(|r| (r.1..r.2).contains(&at));
    let what = format!("byte {at} (record {record:?})");
    let r = RunReader::open(flipped).unwrap_or_else(|e| panic!("{what}: refused: {e}"));
    let got = contents(&r);
    let damage = r.damage();
    assert_eq!(got.metadata, want.metadata, "{what}");
    assert_eq!(got.run_toml, want.run_toml, "{what}");
    assert_eq!(got.particles, want.particles, "{what}");
    // What is lost is at most one chunk's messages, and is listed.
    let lost: BTreeMap<String, u64> =
        damage
            .iter()
            .flat_map(|d| d.lost.clone())
            .fold(BTreeMap::new(), |mut m, (t, n)| {
                *m.entry(t).or_default() += n;
                m
            });
    assert!(
        damage.iter().filter(|d| d.is_chunk()).count() <= 1,
        "{what}: {damage:?}"
    );
    let mut any = false;
    for (topic, &n) in &want.read {
        let g = got.read.get(topic).copied().unwrap_or(0);
        assert!(g <= n, "{what}: {topic} grew");
        if g < n {
            any = true;
            assert!(
                damage.iter().any(|d| d.is_chunk()),
                "{what}: {} of {n} {topic} messages lost without a warning",
                n - g
            );
            if let Some(&l) = lost.get(topic) {
                assert!(g + l >= n, "{what}: {topic}: {g} read + {l} lost < {n}");
            }
        }
    }
    assert!(got.checkpoints + 1 >= want.checkpoints, "{what}");
    any
}

/// Set in the copy of this test binary that runs the flip test's body (see below).
const CHILD: &str = "GRANROT_FLIP_CHILD";

#[test]
fn one_flipped_byte_costs_at_most_its_record() {
    // The body lowers the address-space limit of its process for good, and under `cargo test`
    // every test of this binary shares one process: so it runs in a copy of the binary of its
    // own (nextest already gives it one; a copy more costs a spawn).
    if std::env::var_os(CHILD).is_none() {
        let name = "flip::one_flipped_byte_costs_at_most_its_record";
        let o = Command::new(std::env::current_exe().unwrap())
            .args(["--exact", name, "--nocapture", "--test-threads", "1"])
            .env(CHILD, "1")
            .output()
            .unwrap();
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success() && out.contains("1 passed"),
            "{out}\n{}",
            String::from_utf8_lossy(&o.stderr)
        );
        return;
    }
    let d = scratch("flip");
    let original = d.join("run.mcap");
    // A few hundred grains, a checkpoint (and so a chunk) every 0.01 turns.
    let o = Command::new(bin("granrot-sim"))
        .args([
            "--preset",
            "A",
            "--length",
            "8",
            "--diameter",
            "6",
            "--turns",
            "0.03",
        ])
        .args([
            "--threads",
            "1",
            "--checkpoint-every",
            "0.01",
            "--frame-every",
            "0.005",
        ])
        .args(["-q", "-o"])
        .arg(&original)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(&original).unwrap();
    let layout = records(&bytes);
    let chunks = layout.iter().filter(|r| r.0 == 0x06).count();
    assert!(chunks >= 4, "{chunks} chunks");
    assert!(layout.iter().any(|r| r.0 == 0x0c), "no metadata record");
    let want = {
        let r = RunReader::open(&original).unwrap();
        assert!(r.damage().is_empty());
        contents(&r)
    };
    assert!(want.checkpoints >= 3 && want.particles.is_some());
    limit_address_space(1 << 30);

    // Every byte, but of the summary's schema records (six copies of the same 7 KB protobuf
    // descriptor, each flip of which fails the summary CRC alike) one in 16 past their fields.
    let summary_at = layout
        .iter()
        .find(|r| r.0 == 0x0f)
        .map_or(bytes.len(), |r| r.2);
    let targets: Vec<usize> = (0..bytes.len())
        .filter(|&at| {
            let record = layout.iter().find(|r| (r.1..r.2).contains(&at));
            let schema_data =
                record.is_some_and(|r| r.0 == 0x03 && r.1 >= summary_at && at >= r.1 + 64);
            !schema_data || at % 16 == 0
        })
        .collect();
    // Every record header, and one byte in 97 of the rest, for granrot-info.
    let for_info: Vec<usize> = targets
        .iter()
        .copied()
        .filter(|&at| {
            let record = layout.iter().find(|r| (r.1..r.2).contains(&at));
            record.is_none_or(|r| at < r.1 + 9) || at % 97 == 0
        })
        .collect();
    // Two workers, each with its own copy of the file.
    let losses = std::sync::atomic::AtomicUsize::new(0);
    std::thread::scope(|s| {
        for worker in 0..2 {
            let (bytes, layout, want, losses, targets) =
                (&bytes, &layout, &want, &losses, &targets);
            let flipped = d.join(format!("flipped-{worker}.mcap"));
            s.spawn(move || {
                let mut copy = bytes.clone();
                for &at in targets.iter().skip(worker).step_by(2) {
                    if check_flip(&mut copy, at, layout, want, &flipped) {
                        losses.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    }
                }
            });
        }
    });
    // The chunks' bytes are nearly all CRC-checked: most of their flips lose that chunk.
    let losses = losses.into_inner();
    assert!(losses > 1000, "only {losses} flips lost anything");

    let flipped = d.join("flipped.mcap");
    let mut copy = bytes.clone();
    // granrot-info on the sample, under the same limit (inherited).
    for &at in &for_info {
        let x = 1 + (at * 37 % 255) as u8;
        copy[at] ^= x;
        std::fs::write(&flipped, &copy).unwrap();
        copy[at] ^= x;
        let o = Command::new(bin("granrot-info"))
            .arg(&flipped)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        let code = o.status.code();
        assert!(
            code == Some(0) || (code == Some(1) && err.trim().lines().count() == 1),
            "granrot-info, byte {at}: {:?} {err}",
            o.status
        );
        let r = RunReader::open(&flipped).unwrap();
        r.verify().unwrap();
        if !r.damage().is_empty() {
            assert!(
                err.contains("warning"),
                "byte {at}: damage without a warning: {err}"
            );
        }
    }
    assert!(for_info.len() > 100, "{}", for_info.len());
    assert!(targets.len() > 10_000, "{}", targets.len());
}
