use super::*;

#[test]
fn npy_headers_are_padded_to_64_bytes_and_end_in_a_newline() {
    let h = npy_header("<f8", &[3, 4], None);
    assert_eq!(h.len() % 64, 0);
    assert_eq!(*h.last().unwrap(), b'\n');
    let text = String::from_utf8_lossy(&h[10..]);
    assert!(text.contains("'shape': (3, 4)"), "{text}");
    assert!(String::from_utf8_lossy(&npy_header("<f8", &[5], None)).contains("(5,)"));
    assert!(String::from_utf8_lossy(&npy_header("<f8", &[], None)).contains("()"));
    // Rewritten with a short shape into the room reserved for the longest.
    let room = npy_header("<f8", &[usize::MAX, 7, 3], None).len();
    assert_eq!(npy_header("<f8", &[2, 7, 3], Some(room)).len(), room);
}

/// A zip entry's fields, read back by hand and inflated.
fn entries(bytes: &[u8]) -> Vec<(String, u32, Vec<u8>)> {
    let u16_at = |o: usize| u16::from_le_bytes([bytes[o], bytes[o + 1]]) as usize;
    let u32_at = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
    let eocd = bytes.len() - 22;
    assert_eq!(u32_at(eocd), END_OF_CENTRAL);
    let n = u16_at(eocd + 10);
    let mut at = u32_at(eocd + 16) as usize;
    assert_eq!(
        at + u32_at(eocd + 12) as usize,
        eocd,
        "central directory size"
    );
    let mut out = Vec::new();
    for _ in 0..n {
        assert_eq!(u32_at(at), CENTRAL_HEADER);
        assert_eq!(u16_at(at + 10) as u16, DEFLATE);
        let crc = u32_at(at + 16);
        let compressed = u32_at(at + 20) as usize;
        let size = u32_at(at + 24) as usize;
        let name_len = u16_at(at + 28);
        let local = u32_at(at + 42) as usize;
        let name = String::from_utf8(bytes[at + 46..at + 46 + name_len].to_vec()).unwrap();
        assert_eq!(u32_at(local), LOCAL_HEADER);
        assert_eq!(u32_at(local + 14), crc, "local and central CRC differ");
        assert_eq!(u32_at(local + 18) as usize, compressed, "compressed size");
        let data_at = local + 30 + u16_at(local + 26);
        let mut data = Vec::new();
        std::io::Read::read_to_end(
            &mut flate2::read::DeflateDecoder::new(&bytes[data_at..data_at + compressed]),
            &mut data,
        )
        .unwrap();
        assert_eq!(data.len(), size, "{name}: uncompressed size");
        out.push((name, crc, data));
        at += 46 + name_len;
    }
    out
}

#[test]
fn streamed_arrays_get_their_final_header_and_crc() {
    let dir = std::env::temp_dir().join(format!("granrot-npz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("t.npz");
    let mut w = NpzWriter::create(&p).unwrap();
    w.begin("a", "<f8", 8, &[2]).unwrap();
    for k in 0..3 {
        w.write(&f64_bytes([k as f64, -1.0])).unwrap();
    }
    w.end(3).unwrap();
    w.array("s", "<f8", 8, &[], &2.5f64.to_le_bytes()).unwrap();
    w.finish().unwrap();
    let bytes = std::fs::read(&p).unwrap();
    let e = entries(&bytes);
    assert_eq!(e.len(), 2);
    for (name, crc, data) in &e {
        assert_eq!(crc32fast::hash(data), *crc, "{name}");
        assert_eq!(&data[..6], b"\x93NUMPY");
    }
    let header = String::from_utf8_lossy(&e[0].2[10..]);
    assert!(header.contains("'shape': (3, 2)"), "{header}");
    assert_eq!(e[0].0, "a.npy");
    assert!(String::from_utf8_lossy(&e[1].2).contains("'shape': ()"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_wrong_row_count_is_an_error() {
    let dir = std::env::temp_dir().join(format!("granrot-npz-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut w = NpzWriter::create(&dir.join("t.npz")).unwrap();
    w.begin("a", "<f8", 8, &[2]).unwrap();
    w.write(&f64_bytes([1.0])).unwrap();
    assert!(w.end(1).is_err());
    drop(w);
    // Nothing was left behind.
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
    std::fs::remove_dir_all(&dir).unwrap();
}
