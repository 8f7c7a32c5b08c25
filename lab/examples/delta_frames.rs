//! Measures what delta frames (`keyframe_interval > 1` of the schemas writer) would save on a
//! real run: every frame of the file is re-encoded as a keyframe and as a delta to the last
//! keyframe of an interval of k frames, each compressed with zstd at the chunks' level 3 (as
//! the MCAP chunks are), and the mean bytes per particle per frame reported per k, with the
//! frames' share of the whole file, and the CPU time per particle per frame of the codec:
//! encoding (for k > 1 with the decode of each keyframe the writer keeps as the reference) and
//! decoding (a keyframe alone, a delta against the cached keyframe, as the reader does); zstd
//! is timed apart, it is the same for both kinds. One thread, best of 3 passes.
//!
//! `cargo run --release -p granrot-lab --example delta_frames -- RUN.mcap [FRAMES]`
use schemas::RunReader;
use schemas::codec;

fn main() {
    let path = std::env::args()
        .nth(1)
        .expect("usage: delta_frames RUN.mcap");
    let run = RunReader::open(&path).expect("open the run");
    let box_y = schemas::writer::periodic_y(run.metadata());
    let limit: usize = std::env::args()
        .nth(2)
        .map_or(usize::MAX, |n| n.parse().expect("FRAMES is a count"));
    let frames: Vec<_> = run
        .frames()
        .take(limit)
        .map(|f| f.expect("frame"))
        .collect();
    let n = frames.first().map_or(0, |f| f.positions.len());
    let file = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    println!(
        "{path}: {} frames of {n} grains, {:.3} turns apart; file {file} bytes",
        frames.len(),
        frames.get(1).map_or(0.0, |f| f.turn - frames[0].turn)
    );
    for k in [1usize, 2, 4, 8, 16] {
        let mut best = [f64::INFINITY; 3];
        let mut bytes = 0usize;
        for _ in 0..3 {
            let mut took = [std::time::Duration::ZERO; 3];
            bytes = 0;
            let mut key: Option<Vec<f64>> = None;
            for (i, f) in frames.iter().enumerate() {
                let xyz: Vec<f64> = f.positions.iter().flatten().copied().collect();
                let t = std::time::Instant::now();
                let enc = if i % k == 0 {
                    let e = codec::encode_positions(&xyz, f.precision, box_y).expect("encode");
                    if k > 1 {
                        key = Some(codec::decode_positions(&e.data).expect("decode"));
                    }
                    e
                } else {
                    codec::encode_delta(&xyz, f.precision, box_y, key.as_deref().unwrap())
                        .expect("encode delta")
                };
                took[0] += t.elapsed();
                let t = std::time::Instant::now();
                let decoded = if i % k == 0 {
                    codec::decode_positions(&enc.data).expect("decode")
                } else {
                    codec::decode_delta(&enc.data, key.as_deref().unwrap()).expect("decode delta")
                };
                took[1] += t.elapsed();
                assert_eq!(decoded.len(), xyz.len());
                let t = std::time::Instant::now();
                bytes += zstd::bulk::compress(&enc.data, 3).expect("zstd").len();
                took[2] += t.elapsed();
            }
            for (b, t) in best.iter_mut().zip(took) {
                *b = b.min(t.as_secs_f64() * 1e9 / (frames.len() * n) as f64);
            }
        }
        let per = bytes as f64 / (frames.len() * n) as f64;
        println!(
            "keyframe every {k:>2}: {per:.3} bytes/particle/frame, frames {bytes} bytes = {:.1}% of the file; \
             ns/particle/frame: encode {:.1}, decode {:.1}, zstd {:.1}",
            100.0 * bytes as f64 / file as f64,
            best[0],
            best[1],
            best[2]
        );
    }
}
