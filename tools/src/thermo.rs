//! The diagnostics of a run as a thermo table, the way a LAMMPS user reads `log.lammps`:
//! one row per diagnostics message (every `--diag-every` turns), one column per quantity,
//! named with its unit. [`table`] aligns the columns for reading; [`csv`] writes every value
//! in full precision (shortest text that reads back to the same f64) for plotting.
//!
//! Units are the simulation's reduced ones: length d = the small species' nominal diameter,
//! mass m = that of a small grain (m = d^3 for a grain of diameter d), time t such that
//! g = 5; energies are in m d^2 / t^2 (written E).

use std::fmt::Write as _;

use schemas::pb::Diagnostics;

/// One value of a row.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Value {
    Int(u64),
    Real(f64),
}

/// A column: its name in the table, its unit (`-` for counts), its CSV name, the value.
struct Column {
    name: &'static str,
    unit: &'static str,
    csv: &'static str,
    value: fn(&Diagnostics) -> Value,
}

const COLUMNS: [Column; 14] = [
    Column {
        name: "Step",
        unit: "-",
        csv: "step",
        value: |d| Value::Int(d.step),
    },
    Column {
        name: "Turn",
        unit: "turns",
        csv: "turn",
        value: |d| Value::Real(d.turn),
    },
    Column {
        name: "Time",
        unit: "t",
        csv: "time [t]",
        value: |d| Value::Real(d.time),
    },
    Column {
        name: "KinTrans",
        unit: "E",
        csv: "kinetic_translational [E]",
        value: |d| Value::Real(d.kinetic_translational),
    },
    Column {
        name: "KinRot",
        unit: "E",
        csv: "kinetic_rotational [E]",
        value: |d| Value::Real(d.kinetic_rotational),
    },
    Column {
        name: "PotEng",
        unit: "E",
        csv: "potential [E]",
        value: |d| Value::Real(d.potential),
    },
    Column {
        name: "TotEng",
        unit: "E",
        csv: "total [E]",
        value: |d| Value::Real(d.kinetic_translational + d.kinetic_rotational + d.potential),
    },
    Column {
        name: "MaxOverlap",
        unit: "d",
        csv: "max_overlap [d]",
        value: |d| Value::Real(d.max_overlap),
    },
    Column {
        name: "MeanOverlap",
        unit: "d",
        csv: "mean_overlap [d]",
        value: |d| Value::Real(d.mean_overlap),
    },
    Column {
        name: "Contacts",
        unit: "-",
        csv: "contacts",
        value: |d| Value::Int(d.contacts),
    },
    Column {
        name: "Rebuilds",
        unit: "-",
        csv: "rebuilds",
        value: |d| Value::Int(d.rebuilds),
    },
    Column {
        name: "Speed",
        unit: "p-steps/s",
        csv: "particle_steps_per_second [1/s]",
        value: |d| Value::Real(d.particle_steps_per_second),
    },
    Column {
        name: "Wall",
        unit: "s",
        csv: "wall_seconds [s]",
        value: |d| Value::Real(d.wall_seconds),
    },
    // `--live`: data messages slow viewers lost so far (0 in a run nobody watched).
    Column {
        name: "LiveLost",
        unit: "-",
        csv: "live_lost",
        value: |d| Value::Int(d.live_lost),
    },
];

/// What the unit letters of the table mean.
pub const LEGEND: &str = "# units: d = small diameter, m = its mass, t = time (g = 5), \
E = m d^2/t^2; TotEng = KinTrans + KinRot + PotEng";

/// `v` with `sig` significant digits, in fixed notation unless it is very large or small
/// (C's `%g`, which LAMMPS's thermo output uses).
fn fmt_g(v: f64, sig: usize) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 {
        return "0".into();
    }
    let sig = sig.max(1);
    // The exponent after rounding to `sig` digits (9.9999995 becomes 1.0e1).
    let e: i32 = format!("{v:.*e}", sig - 1)
        .rsplit('e')
        .next()
        .and_then(|x| x.parse().ok())
        .unwrap_or(0);
    if e < -4 || e >= sig as i32 {
        let text = format!("{v:.*e}", sig - 1);
        let (mantissa, exp) = text.split_once('e').unwrap_or((&text, "0"));
        format!("{}e{exp}", trim_zeros(mantissa))
    } else {
        let decimals = (sig as i32 - 1 - e).max(0) as usize;
        trim_zeros(&format!("{v:.decimals$}")).to_string()
    }
}

fn trim_zeros(s: &str) -> &str {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        s
    }
}

/// Significant digits of the table's real columns (LAMMPS prints about as many).
const TABLE_DIGITS: usize = 8;

/// The aligned table: a legend line, the column names, their units, then one line per row.
pub fn table(rows: &[Diagnostics]) -> String {
    let cells: Vec<Vec<String>> = rows
        .iter()
        .map(|d| {
            COLUMNS
                .iter()
                .map(|c| match (c.value)(d) {
                    Value::Int(n) => n.to_string(),
                    Value::Real(x) => fmt_g(x, TABLE_DIGITS),
                })
                .collect()
        })
        .collect();
    let widths: Vec<usize> = COLUMNS
        .iter()
        .enumerate()
        .map(|(k, c)| {
            cells
                .iter()
                .map(|r| r[k].len())
                .chain([c.name.len(), c.unit.len() + 2])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let line = |items: &mut dyn Iterator<Item = String>| -> String {
        let mut s = String::new();
        for (k, item) in items.enumerate() {
            let _ = write!(
                s,
                "{}{item:>w$}",
                if k > 0 { " " } else { "" },
                w = widths[k]
            );
        }
        s.push('\n');
        s
    };
    let mut out = format!("{LEGEND}\n");
    out += &line(&mut COLUMNS.iter().map(|c| c.name.to_string()));
    out += &line(&mut COLUMNS.iter().map(|c| format!("[{}]", c.unit)));
    for r in &cells {
        out += &line(&mut r.iter().cloned());
    }
    out
}

/// CSV: a header of names with units, then every row in full precision (integers as
/// integers; reals in Rust's shortest round-trip form, which Python's `float()` and
/// pandas read back exactly).
pub fn csv(rows: &[Diagnostics]) -> String {
    let mut out = COLUMNS.iter().map(|c| c.csv).collect::<Vec<_>>().join(",");
    out.push('\n');
    for d in rows {
        let fields: Vec<String> = COLUMNS
            .iter()
            .map(|c| match (c.value)(d) {
                Value::Int(n) => n.to_string(),
                Value::Real(x) => format!("{x:?}"),
            })
            .collect();
        out += &fields.join(",");
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(k: u64) -> Diagnostics {
        Diagnostics {
            step: 251 * k,
            time: 1.255 * k as f64,
            turn: 0.1 * k as f64,
            kinetic_translational: 1234.5678912 / (k as f64 + 1.0),
            kinetic_rotational: 1e-7,
            potential: -52_340.25,
            max_overlap: 0.0123,
            mean_overlap: 0.00321,
            contacts: 10_000 + k,
            rebuilds: 3 * k,
            particle_steps_per_second: 1.5e7,
            wall_seconds: 0.25 * k as f64,
            live_lost: 7 * k,
        }
    }

    #[test]
    fn g_format_is_fixed_or_exponent_like_c() {
        assert_eq!(fmt_g(1234.5678912, 8), "1234.5679");
        assert_eq!(fmt_g(-52340.25, 8), "-52340.25");
        assert_eq!(fmt_g(0.0123, 8), "0.0123");
        assert_eq!(fmt_g(1e-7, 8), "1e-7");
        assert_eq!(fmt_g(1.5e7, 8), "15000000");
        assert_eq!(fmt_g(1.5e9, 8), "1.5e9");
        assert_eq!(fmt_g(9.99999999, 8), "10");
        assert_eq!(fmt_g(0.0, 8), "0");
        assert_eq!(fmt_g(f64::NAN, 8), "NaN");
    }

    #[test]
    fn table_columns_are_aligned_and_carry_units() {
        let rows: Vec<Diagnostics> = (0..12).map(row).collect();
        let t = table(&rows);
        let lines: Vec<&str> = t.lines().collect();
        assert!(lines[0].starts_with("# units:"));
        assert_eq!(lines.len(), 3 + rows.len());
        // Every line after the legend has the same width and right-aligned fields.
        let width = lines[1].len();
        assert!(lines[1..].iter().all(|l| l.len() == width), "{t}");
        assert_eq!(lines[1].split_whitespace().count(), COLUMNS.len());
        assert!(lines[2].contains("[E]") && lines[2].contains("[turns]"));
        let last: Vec<&str> = lines.last().unwrap().split_whitespace().collect();
        assert_eq!(last[0], "2761");
        assert_eq!(last[9], "10011");
        // TotEng is the sum of the three energies.
        let d = &rows[11];
        let total = d.kinetic_translational + d.kinetic_rotational + d.potential;
        assert_eq!(last[6], fmt_g(total, TABLE_DIGITS));
        assert_eq!(table(&[]).lines().count(), 3);
    }

    #[test]
    fn csv_values_read_back_exactly() {
        let rows: Vec<Diagnostics> = (0..3).map(row).collect();
        let text = csv(&rows);
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(header.len(), COLUMNS.len());
        assert_eq!(header[3], "kinetic_translational [E]");
        assert_eq!(header[13], "live_lost");
        for (d, line) in rows.iter().zip(lines) {
            let f: Vec<&str> = line.split(',').collect();
            assert_eq!(f[0].parse::<u64>().unwrap(), d.step);
            assert_eq!(
                f[3].parse::<f64>().unwrap().to_bits(),
                d.kinetic_translational.to_bits()
            );
            assert_eq!(f[9].parse::<u64>().unwrap(), d.contacts);
            assert_eq!(f[13].parse::<u64>().unwrap(), d.live_lost);
        }
    }
}
