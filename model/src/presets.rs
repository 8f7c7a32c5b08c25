//! The 24 runs of the paper's Table I (A-Y) as presets.
//!
//! The table is embedded as data (`model/data/table1.csv`, a copy of
//! `shared/reference/table1.csv`, checked against the paper) so that the presets and the
//! paper cannot drift apart.

use crate::params::{Ends, InitialState, RunConfig};

const TABLE1: &str = include_str!("../data/table1.csv");

/// One row of Table I.
#[derive(Clone, Debug, PartialEq)]
pub struct Preset {
    pub id: String,
    /// The paper's particle count N.
    pub paper_n: u64,
    /// The paper's band observation, e.g. "8->6" or "-".
    pub paper_bands: String,
    /// The run as the paper describes it.
    pub config: RunConfig,
}

/// Every preset, in table order.
pub fn all() -> Vec<Preset> {
    TABLE1
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|line| {
            parse_row(line).unwrap_or_else(|e| panic!("embedded Table I row {line:?}: {e}"))
        })
        .collect()
}

/// The preset with this id (case-insensitive).
pub fn find(id: &str) -> Option<Preset> {
    all().into_iter().find(|p| p.id.eq_ignore_ascii_case(id))
}

fn parse_row(line: &str) -> Result<Preset, String> {
    let f: Vec<&str> = line.split(',').map(str::trim).collect();
    if f.len() != 15 {
        return Err(format!("expected 15 fields, got {}", f.len()));
    }
    let num = |i: usize| f[i].parse::<f64>().map_err(|e| format!("field {i}: {e}"));
    let config = RunConfig {
        name: f[0].to_string(),
        length: num(1)?,
        diameter: num(2)?,
        density: num(3)?,
        big: num(5)?,
        omega: num(6)?,
        ends: match f[7] {
            "periodic" => Ends::Periodic,
            "capped" => Ends::Capped,
            o => return Err(format!("ends {o}")),
        },
        init: match f[8] {
            "mixed" => InitialState::Mixed,
            "segregated" => InitialState::Segregated,
            o => return Err(format!("init {o}")),
        },
        gamma_bb: num(9)?,
        gamma_ss: num(10)?,
        gamma_bw: num(11)?,
        gamma_sw: num(12)?,
        turns: num(13)?,
        ..RunConfig::default()
    };
    Ok(Preset {
        id: f[0].to_string(),
        paper_n: f[4].parse().map_err(|e| format!("N: {e}"))?,
        paper_bands: f[14].to_string(),
        config,
    })
}

/// The table `granrot-sim presets` prints: Table I with our particle count beside the
/// paper's.
pub fn table() -> String {
    use std::fmt::Write;
    let mut out = String::from(
        "id     L    D  rho     b  omega  ends      init        bb  ss  bw  sw    turns  paper N       N   diff  bands\n",
    );
    for p in all() {
        let n = crate::init::particle_count(&p.config);
        let c = &p.config;
        let diff = 100.0 * (n as f64 - p.paper_n as f64) / p.paper_n as f64;
        let _ = writeln!(
            out,
            "{:<3} {:>4} {:>4} {:>4} {:>5} {:>6}  {:<9} {:<10} {:>3} {:>3} {:>3} {:>3} {:>8} {:>8} {:>7} {:>5.1}%  {}",
            p.id,
            c.length,
            c.diameter,
            c.density,
            c.big,
            c.omega,
            format!("{:?}", c.ends).to_lowercase(),
            format!("{:?}", c.init).to_lowercase(),
            c.gamma_bb,
            c.gamma_ss,
            c.gamma_bw,
            c.gamma_sw,
            c.turns,
            p.paper_n,
            n,
            diff,
            p.paper_bands
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_has_all_24_runs_and_matches_the_paper_spot_checks() {
        let all = all();
        assert_eq!(all.len(), 24);
        let ids: String = all.iter().map(|p| p.id.as_str()).collect();
        assert_eq!(ids, "ABCDEFGHIJKLMNPQRSTUVWXY");
        let t = find("t").unwrap();
        assert_eq!(
            (t.config.length, t.config.diameter, t.paper_n),
            (320.0, 32.0, 62244)
        );
        assert_eq!(t.config.ends, Ends::Capped);
        let y = find("Y").unwrap();
        assert_eq!(y.config.turns, 38000.0);
        assert_eq!(y.config.init, InitialState::Segregated);
        assert_eq!((y.config.gamma_bw, y.config.gamma_sw), (10.0, 10.0));
        let k = find("K").unwrap();
        assert_eq!(k.config.omega, 0.1);
        for p in &all {
            p.config.validate().unwrap();
        }
    }
}
