//! Measures bytes per particle per frame of the frame codec and of the alternatives it was chosen
//! over, on a synthetic bed like a real run's: 4,664 spheres of diameter 0.8-1.3 (half small,
//! half big) filling the lower 40% of a periodic cylinder D = 16, L = 128 by random sequential
//! placement with rejection, particle ids in random spatial order (a mixed state).
//!
//! `cargo run --release -p granrot-lab --example frame_size`
use std::time::Instant;

use schemas::codec;

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn uniform(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let u = self.uniform().max(1e-300);
        let v = self.uniform();
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

fn bed(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let r_cyl = 8.0;
    let len = 128.0;
    // Lower 40% of the cross-section: the circular segment below z_top.
    let area = |h: f64| {
        // segment area of circle radius R below height h (h in [-R,R])
        let r = r_cyl;
        let c = (h / r).clamp(-1.0, 1.0);
        r * r * (c.acos() - c * (1.0 - c * c).sqrt())
    };
    let total = std::f64::consts::PI * r_cyl * r_cyl;
    let mut lo = -r_cyl;
    let mut hi = r_cyl;
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        // area above mid is area(mid); below is total - area(mid)
        if total - area(mid) < 0.4 * total {
            lo = mid
        } else {
            hi = mid
        }
    }
    let z_top = lo;
    let mut rng = Rng(seed | 1);
    let mut diam: Vec<f64> = (0..n)
        .map(|i| {
            if i % 2 == 0 {
                0.8 + 0.2 * rng.uniform()
            } else {
                1.1 + 0.2 * rng.uniform()
            }
        })
        .collect();
    // place big ones first (RSA works better)
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| diam[b].partial_cmp(&diam[a]).unwrap());
    let cell = 1.3;
    let nx = (2.0 * r_cyl / cell).ceil() as usize + 1;
    let ny = (len / cell).floor() as usize;
    let cy = len / ny as f64;
    let mut grid: Vec<Vec<usize>> = vec![Vec::new(); nx * nx * ny];
    let mut pos = vec![0.0; 3 * n];
    let key = |x: f64, y: f64, z: f64| -> (usize, usize, usize) {
        (
            ((x + r_cyl) / cell) as usize,
            (((y + len / 2.0) / cy) as usize).min(ny - 1),
            ((z + r_cyl) / cell) as usize,
        )
    };
    let mut attempts = 0u64;
    for &i in &order {
        let d = diam[i];
        loop {
            attempts += 1;
            let x = (2.0 * rng.uniform() - 1.0) * r_cyl;
            let z = -r_cyl + rng.uniform() * (z_top + r_cyl);
            let y = (rng.uniform() - 0.5) * len;
            let rr = r_cyl - d / 2.0;
            if x * x + z * z > rr * rr {
                continue;
            }
            let (kx, ky, kz) = key(x, y, z);
            let mut ok = true;
            'o: for dx in -1i64..=1 {
                for dy in -1i64..=1 {
                    for dz in -1i64..=1 {
                        let gx = kx as i64 + dx;
                        let gz = kz as i64 + dz;
                        if gx < 0 || gz < 0 || gx >= nx as i64 || gz >= nx as i64 {
                            continue;
                        }
                        let gy = (ky as i64 + dy).rem_euclid(ny as i64) as usize;
                        for &j in &grid[(gx as usize * ny + gy) * nx + gz as usize] {
                            let mut ddy = y - pos[3 * j + 1];
                            if ddy > len / 2.0 {
                                ddy -= len
                            }
                            if ddy < -len / 2.0 {
                                ddy += len
                            }
                            let ddx = x - pos[3 * j];
                            let ddz = z - pos[3 * j + 2];
                            let s = 0.5 * (d + diam[j]);
                            if ddx * ddx + ddy * ddy + ddz * ddz < s * s {
                                ok = false;
                                break 'o;
                            }
                        }
                    }
                }
            }
            if ok {
                pos[3 * i] = x;
                pos[3 * i + 1] = y;
                pos[3 * i + 2] = z;
                grid[(kx * ny + ky) * nx + kz].push(i);
                break;
            }
        }
    }
    eprintln!("bed: z_top {z_top:.3}, attempts {attempts}");
    // random id order: shuffle ids
    let mut perm: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = (rng.next() % (i as u64 + 1)) as usize;
        perm.swap(i, j);
    }
    let mut p2 = vec![0.0; 3 * n];
    let mut d2 = vec![0.0; n];
    for (new, &old) in perm.iter().enumerate() {
        p2[3 * new..3 * new + 3].copy_from_slice(&pos[3 * old..3 * old + 3]);
        d2[new] = diam[old];
    }
    diam = d2;
    (p2, diam)
}

fn zstd_len(data: &[u8], level: i32) -> usize {
    zstd::bulk::compress(data, level).unwrap().len()
}

/// Byte planes of `vals`, most significant first.
fn planes(vals: &[u64], nbytes: usize) -> Vec<Vec<u8>> {
    (0..nbytes)
        .rev()
        .map(|b| vals.iter().map(|v| (v >> (8 * b)) as u8).collect())
        .collect()
}

fn nbytes(vals: &[u64]) -> usize {
    let max = vals.iter().copied().max().unwrap_or(0);
    (8 - max.leading_zeros() / 8) as usize
}

/// Compressed size of planes: all in one zstd frame, or one frame each (+4 length bytes).
fn planes_len(planes: &[Vec<u8>], separate: bool) -> usize {
    if separate {
        planes.iter().map(|p| 4 + zstd_len(p, 9)).sum()
    } else {
        zstd_len(&planes.concat(), 9)
    }
}

fn main() {
    let n = 4664;
    let p = codec::DEFAULT_PRECISION;
    let (pos, _diameters) = bed(n, 7);
    let nf = n as f64;
    let report = |name: &str, bytes: usize| println!("{:>6.3} B  {name}", bytes as f64 / nf);

    let q: Vec<i64> = pos.iter().map(|c| (c / p).round() as i64).collect();
    let axis = |a: usize| -> Vec<i64> { (0..n).map(|i| q[3 * i + a]).collect() };
    let rel: Vec<Vec<u64>> = (0..3)
        .map(|a| {
            let v = axis(a);
            let min = *v.iter().min().unwrap();
            v.iter().map(|x| (x - min) as u64).collect()
        })
        .collect();

    println!("keyframes at precision {p} ({n} particles)");
    report("raw f32", 12 * n);
    let f32s: Vec<u8> = pos.iter().flat_map(|&c| (c as f32).to_le_bytes()).collect();
    report("f32 + zstd", zstd_len(&f32s, 9));
    let i32s: Vec<u8> = q.iter().flat_map(|&c| (c as i32).to_le_bytes()).collect();
    report("quantised i32, interleaved + zstd", zstd_len(&i32s, 9));
    let id_planes: Vec<Vec<u8>> = rel.iter().flat_map(|v| planes(v, nbytes(v))).collect();
    report(
        "quantised offsets, byte planes in one zstd frame",
        planes_len(&id_planes, false),
    );
    let t = Instant::now();
    let enc = codec::encode_positions(&pos, p, Some((-64.0, 128.0))).unwrap();
    let t_enc = t.elapsed();
    let t = Instant::now();
    let dec = codec::decode_positions(&enc.data).unwrap();
    let t_dec = t.elapsed();
    assert_eq!(dec.len(), pos.len());
    report(
        "quantised offsets, one zstd frame per byte plane (the codec)",
        enc.data.len(),
    );

    // Spatially sorted variants: the order must be stored as ids.
    let sorted_len = |order: &[usize], coded: &[Vec<u64>]| -> usize {
        let ids: Vec<u64> = order.iter().map(|&i| i as u64).collect();
        let mut all = planes(&ids, nbytes(&ids));
        for c in coded {
            all.extend(planes(c, nbytes(c)));
        }
        planes_len(&all, true)
    };
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&i| (rel[1][i], i));
    let mut prev = 0;
    let dy: Vec<u64> = order
        .iter()
        .map(|&i| {
            let d = rel[1][i] - prev;
            prev = rel[1][i];
            d
        })
        .collect();
    let xs: Vec<u64> = order.iter().map(|&i| rel[0][i]).collect();
    let zs: Vec<u64> = order.iter().map(|&i| rel[2][i]).collect();
    report(
        "sorted along y: y deltas, x, z planes + ids, frame per plane",
        sorted_len(&order, &[dy, xs, zs]),
    );
    for cell in [1.0f64, 2.0] {
        let s = (cell / p) as u64;
        let ncz = rel[2].iter().max().unwrap() / s + 1;
        let ncx = rel[0].iter().max().unwrap() / s + 1;
        let column = |i: usize| (rel[0][i] / s) * ncz + rel[2][i] / s;
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by_key(|&i| (column(i), rel[1][i], i));
        let mut counts = vec![0u64; (ncx * ncz) as usize];
        for i in 0..n {
            counts[column(i) as usize] += 1;
        }
        let (mut last_col, mut prev) = (u64::MAX, 0);
        let dy: Vec<u64> = order
            .iter()
            .map(|&i| {
                if column(i) != last_col {
                    last_col = column(i);
                    prev = 0;
                }
                let d = rel[1][i] - prev;
                prev = rel[1][i];
                d
            })
            .collect();
        let xs: Vec<u64> = order.iter().map(|&i| rel[0][i] % s).collect();
        let zs: Vec<u64> = order.iter().map(|&i| rel[2][i] % s).collect();
        report(
            &format!("x-z columns of {cell}: counts, y deltas, in-column x, z + ids"),
            sorted_len(&order, &[counts, dy, xs, zs]),
        );
    }

    let bed_volume = 0.4 * std::f64::consts::PI * 64.0 * 128.0;
    let position_bits = (bed_volume / nf / (p * p * p)).log2();
    let permutation_bits: f64 = (1..=n).map(|k| (k as f64).log2()).sum::<f64>() / nf;
    println!(
        "bound for uniform positions in the bed: {:.3} B positions (sorted) + {:.3} B ids = {:.3} B",
        position_bits / 8.0,
        permutation_bits / 8.0,
        (position_bits + permutation_bits) / 8.0
    );
    println!("codec speed: encode {t_enc:?}, decode {t_dec:?}");
    for coarser in [0.002, 0.005, 0.01] {
        let enc = codec::encode_positions(&pos, coarser, Some((-64.0, 128.0))).unwrap();
        report(&format!("the codec at precision {coarser}"), enc.data.len());
    }

    println!("delta frames against the previous keyframe (toy motion: rigid turn + noise)");
    let mut rng = Rng(99);
    for tau in [0.001f64, 0.01, 0.1] {
        let angle = 2.0 * std::f64::consts::PI * tau;
        let sigma = 0.05 * (tau / 0.01).sqrt();
        let moved: Vec<f64> = pos
            .chunks_exact(3)
            .flat_map(|c| {
                let (x, y, z) = (c[0], c[1], c[2]);
                [
                    x * angle.cos() - z * angle.sin() + sigma * rng.normal(),
                    y + sigma * rng.normal(),
                    x * angle.sin() + z * angle.cos() + sigma * rng.normal(),
                ]
            })
            .collect();
        let delta = codec::encode_delta(&moved, p, Some((-64.0, 128.0)), &dec).unwrap();
        report(
            &format!(
                "{tau} turn later (moves up to ~{:.2})",
                8.0 * angle + 3.0 * sigma
            ),
            delta.data.len(),
        );
    }
}
