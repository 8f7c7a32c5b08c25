//! Frame codec: accuracy (including the periodic wrap) and robustness against bad bytes.

use crate::common::{Lcg, max_error};
use proptest::prelude::*;
use schemas::codec::{self, Layout};

const P: f64 = 0.001;

fn coords(n: usize, seed: u64, y_span: f64) -> Vec<f64> {
    let mut rng = Lcg(seed);
    (0..n)
        .flat_map(|_| {
            [
                16.0 * rng.next() - 8.0,
                y_span * (rng.next() - 0.5),
                8.0 * rng.next() - 8.0,
            ]
        })
        .collect()
}

#[test]
fn keyframe_restores_within_half_precision() {
    let xyz = coords(5000, 1, 128.0);
    let enc = codec::encode_positions(&xyz, P, None).unwrap();
    assert_eq!(enc.layout, Layout::Key);
    assert_eq!(enc.count, 5000);
    let dec = codec::decode_positions(&enc.data).unwrap();
    let err = max_error(&xyz, &dec, None);
    assert!(err <= P / 2.0 + 1e-12, "error {err}");
    // Random positions in the bounding box cost about log2(range / P) bits per axis.
    assert!(enc.data.len() < 5000 * 7, "{} bytes", enc.data.len());
}

#[test]
fn periodic_wrap_at_and_beyond_the_ends() {
    let (y_min, length) = (-64.0, 128.0);
    let mut xyz = Vec::new();
    for y in [
        -64.0,
        -64.0 - 1e-12,
        -64.0 - 0.0004,
        -64.0 - 0.0006,
        64.0,
        64.0 - 1e-12,
        64.0 - 0.0004,
        64.0 + 0.0004,
        64.0 + 1e-9,
        191.9996,
        -200.25,
        1000.5,
        0.0,
    ] {
        xyz.extend([0.5, y, -3.0]);
    }
    let enc = codec::encode_positions(&xyz, P, Some((y_min, length))).unwrap();
    let dec = codec::decode_positions(&enc.data).unwrap();
    let err = max_error(&xyz, &dec, Some(length));
    assert!(err <= P / 2.0 + 1e-9, "error {err}");
    for y in dec.iter().skip(1).step_by(3) {
        assert!(
            (y_min..=y_min + length + P / 2.0).contains(y),
            "y {y} outside the box"
        );
    }
    // Without the box the same values come back unwrapped.
    let plain =
        codec::decode_positions(&codec::encode_positions(&xyz, P, None).unwrap().data).unwrap();
    assert!(max_error(&xyz, &plain, None) <= P / 2.0 + 1e-9);
}

#[test]
fn delta_frames_restore_within_half_precision() {
    let key_in = coords(3000, 2, 128.0);
    let key = codec::encode_positions(&key_in, P, Some((-64.0, 128.0))).unwrap();
    let key_out = codec::decode_positions(&key.data).unwrap();
    let mut rng = Lcg(3);
    // Small moves, some crossing the periodic ends.
    let moved: Vec<f64> = key_in
        .iter()
        .map(|c| c + 0.2 * (rng.next() - 0.5))
        .collect();
    let delta = codec::encode_delta(&moved, P, Some((-64.0, 128.0)), &key_out).unwrap();
    assert_eq!(delta.layout, Layout::Delta);
    assert!(
        delta.data.len() < key.data.len(),
        "{} vs {}",
        delta.data.len(),
        key.data.len()
    );
    let dec = codec::decode_delta(&delta.data, &key_out).unwrap();
    let err = max_error(&moved, &dec, Some(128.0));
    assert!(err <= P / 2.0 + 1e-9, "error {err}");
    assert_eq!(codec::decode(&delta.data, Some(&key_out)).unwrap(), dec);
    // A delta frame without (or with the wrong size of) keyframe is an error.
    assert!(codec::decode_positions(&delta.data).is_err());
    assert!(codec::decode(&delta.data, None).is_err());
    assert!(codec::decode_delta(&delta.data, &key_out[3..]).is_err());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn any_finite_positions_round_trip(
        values in prop::collection::vec(-1.0e4f64..1.0e4, 0..300),
        precision in prop_oneof![Just(0.001), Just(0.01), 1e-5f64..1.0],
        periodic in any::<bool>(),
    ) {
        let n = values.len() / 3 * 3;
        let xyz = &values[..n];
        let bx = periodic.then_some((-50.0, 100.0));
        let enc = codec::encode_positions(xyz, precision, bx).unwrap();
        let dec = codec::decode_positions(&enc.data).unwrap();
        let err = max_error(xyz, &dec, bx.map(|b| b.1));
        // Quantised values are exact integers; only the final multiply rounds.
        prop_assert!(err <= precision / 2.0 * (1.0 + 1e-9) + 1e-9, "error {}", err);
    }

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        let _ = codec::decode_positions(&bytes);
        let _ = codec::decode_delta(&bytes, &[0.0; 30]);
    }

    #[test]
    fn random_bytes_after_a_valid_header_never_panic(
        tail in prop::collection::vec(any::<u8>(), 0..400),
        planes in prop::array::uniform3(0u8..=8),
        count in 0u32..64,
    ) {
        let mut data = codec::encode_positions(&[], P, None).unwrap().data;
        data[8..12].copy_from_slice(&count.to_le_bytes());
        data[44..47].copy_from_slice(&planes);
        data.extend(tail);
        let _ = codec::decode_positions(&data);
    }

    #[test]
    fn mutated_frames_never_panic(
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6),
        cut in any::<prop::sample::Index>(),
        truncate in any::<bool>(),
    ) {
        let xyz = coords(40, 5, 20.0);
        let key = codec::encode_positions(&xyz, P, None).unwrap();
        let key_out = codec::decode_positions(&key.data).unwrap();
        for mut data in [key.data.clone(), codec::encode_delta(&xyz, P, None, &key_out).unwrap().data] {
            for (at, value) in &edits {
                let i = at.index(data.len());
                data[i] = *value;
            }
            if truncate {
                data.truncate(cut.index(data.len() + 1));
            }
            if let Ok(out) = codec::decode(&data, Some(&key_out)) {
                prop_assert_eq!(out.len() % 3, 0);
            }
        }
    }
}
