//! [`RunMetadata`]: what a tool needs to interpret a file without the simulation crate, stored as
//! the MCAP metadata record `granrot.run` (a string map).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// Run parameters, converted to and from the `granrot.run` metadata record.
///
/// Numbers are written with Rust's shortest round-trip formatting, so `from_map(to_map(m)) == m`
/// bit for bit (NaN and infinities included) and Python's `float()` reads them back exactly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunMetadata {
    /// Preset id (a Table I run letter) or `"custom"`.
    pub name: String,
    pub n_particles: u64,
    /// Cylinder length L.
    pub length: f64,
    /// Cylinder diameter D.
    pub diameter: f64,
    /// Periodic along the axis (no end caps).
    pub periodic: bool,
    /// Angular velocity Omega of the cylinder.
    pub omega: f64,
    /// Integration time step.
    pub dt: f64,
    /// Nominal diameter b of the big species.
    pub big_diameter: f64,
    pub seed: u64,
    /// 2 pi / (Omega dt).
    pub steps_per_turn: f64,
    /// Width of the axial slices on `/granrot/slices`.
    pub slice_width: f64,
    /// Quantisation step of `/granrot/frame`.
    pub frame_precision: f64,
    /// Version of the program that wrote the file.
    pub granrot_version: String,
    /// Anything else, stored under its own key (which must not be one of the keys above).
    pub extra: BTreeMap<String, String>,
}

const KEYS: [&str; 13] = [
    "name",
    "n_particles",
    "length",
    "diameter",
    "periodic",
    "omega",
    "dt",
    "big_diameter",
    "seed",
    "steps_per_turn",
    "slice_width",
    "frame_precision",
    "granrot_version",
];

/// Shortest text that parses back to the same f64 (`{:?}` keeps a `.0` or an exponent, so the
/// value reads as a float in any language).
fn fmt_f64(v: f64) -> String {
    format!("{v:?}")
}

impl RunMetadata {
    /// Axial extent of the container: the periodic box along y starts at `-length / 2`.
    pub fn y_min(&self) -> f64 {
        -0.5 * self.length
    }

    /// The string map stored in the `granrot.run` metadata record.
    pub fn to_map(&self) -> Result<BTreeMap<String, String>> {
        let mut map = BTreeMap::new();
        map.insert("name".into(), self.name.clone());
        map.insert("n_particles".into(), self.n_particles.to_string());
        map.insert("length".into(), fmt_f64(self.length));
        map.insert("diameter".into(), fmt_f64(self.diameter));
        map.insert("periodic".into(), self.periodic.to_string());
        map.insert("omega".into(), fmt_f64(self.omega));
        map.insert("dt".into(), fmt_f64(self.dt));
        map.insert("big_diameter".into(), fmt_f64(self.big_diameter));
        map.insert("seed".into(), self.seed.to_string());
        map.insert("steps_per_turn".into(), fmt_f64(self.steps_per_turn));
        map.insert("slice_width".into(), fmt_f64(self.slice_width));
        map.insert("frame_precision".into(), fmt_f64(self.frame_precision));
        map.insert("granrot_version".into(), self.granrot_version.clone());
        for (k, v) in &self.extra {
            if KEYS.contains(&k.as_str()) {
                return Err(Error::Metadata(format!(
                    "extra key {k:?} collides with a fixed key"
                )));
            }
            map.insert(k.clone(), v.clone());
        }
        Ok(map)
    }

    /// Parses the `granrot.run` string map; unknown keys go to `extra`.
    pub fn from_map(map: &BTreeMap<String, String>) -> Result<Self> {
        fn get<'a>(map: &'a BTreeMap<String, String>, key: &str) -> Result<&'a str> {
            map.get(key)
                .map(String::as_str)
                .ok_or_else(|| Error::Metadata(format!("key {key:?} is missing")))
        }
        fn num<T: std::str::FromStr>(map: &BTreeMap<String, String>, key: &str) -> Result<T> {
            let text = get(map, key)?;
            text.trim()
                .parse()
                .map_err(|_| Error::Metadata(format!("key {key:?}: cannot parse {text:?}")))
        }
        let extra = map
            .iter()
            .filter(|(k, _)| !KEYS.contains(&k.as_str()))
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        Ok(Self {
            name: get(map, "name")?.to_owned(),
            n_particles: num(map, "n_particles")?,
            length: num(map, "length")?,
            diameter: num(map, "diameter")?,
            periodic: num(map, "periodic")?,
            omega: num(map, "omega")?,
            dt: num(map, "dt")?,
            big_diameter: num(map, "big_diameter")?,
            seed: num(map, "seed")?,
            steps_per_turn: num(map, "steps_per_turn")?,
            slice_width: num(map, "slice_width")?,
            frame_precision: num(map, "frame_precision")?,
            granrot_version: get(map, "granrot_version")?.to_owned(),
            extra,
        })
    }
}

/// What the `granrot.run.copy` metadata record holds once its CRC checks out.
#[derive(Debug, Clone, PartialEq)]
pub struct ParametersCopy {
    /// The `granrot.run` map, key for key.
    pub metadata: BTreeMap<String, String>,
    /// The `run.toml` attachment's text.
    pub run_toml: String,
}

/// Prefix of the copied `granrot.run` keys in the copy, which keeps them apart from its own.
const COPY_PREFIX: &str = "granrot.run/";
const COPY_RUN_TOML: &str = "run.toml";
const COPY_CRC: &str = "crc32";

/// CRC-32 of a string map's entries in key order, each key and value ended by a zero byte.
fn map_crc(map: &BTreeMap<String, String>) -> u32 {
    let mut h = crc32fast::Hasher::new();
    for (k, v) in map {
        h.update(k.as_bytes());
        h.update(&[0]);
        h.update(v.as_bytes());
        h.update(&[0]);
    }
    h.finalize()
}

/// The `granrot.run.copy` record: the metadata map and run.toml under one CRC, so that a
/// reader recovers either when its own record is damaged (MCAP metadata records carry no
/// CRC of their own, so the copy also catches a flipped digit that still parses).
pub fn copy_record(
    metadata: &BTreeMap<String, String>,
    run_toml: &str,
) -> BTreeMap<String, String> {
    let mut map: BTreeMap<String, String> = metadata
        .iter()
        .map(|(k, v)| (format!("{COPY_PREFIX}{k}"), v.clone()))
        .collect();
    map.insert(COPY_RUN_TOML.into(), run_toml.into());
    let crc = map_crc(&map);
    map.insert(COPY_CRC.into(), crc.to_string());
    map
}

/// Reads a `granrot.run.copy` record; the reason when its CRC does not check out.
pub fn read_copy(map: &BTreeMap<String, String>) -> std::result::Result<ParametersCopy, String> {
    let mut rest = map.clone();
    let crc = rest
        .remove(COPY_CRC)
        .ok_or("no CRC")?
        .parse::<u32>()
        .map_err(|_| "unreadable CRC")?;
    if map_crc(&rest) != crc {
        return Err("CRC mismatch".into());
    }
    let run_toml = rest.remove(COPY_RUN_TOML).ok_or("no run.toml")?;
    let metadata = rest
        .into_iter()
        .filter_map(|(k, v)| Some((k.strip_prefix(COPY_PREFIX)?.to_owned(), v)))
        .collect();
    Ok(ParametersCopy { metadata, run_toml })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_copy_reads_back_and_any_changed_byte_fails_its_crc() {
        let map = sample().to_map().unwrap();
        let copy = copy_record(&map, "[run]\nseed = 1\n");
        let back = read_copy(&copy).unwrap();
        assert_eq!(back.metadata, map);
        assert_eq!(back.run_toml, "[run]\nseed = 1\n");
        for key in copy.keys() {
            let mut bad = copy.clone();
            bad.get_mut(key).unwrap().push('0');
            assert!(read_copy(&bad).is_err(), "{key}");
        }
    }

    pub(crate) fn sample() -> RunMetadata {
        RunMetadata {
            name: "Q".into(),
            n_particles: 4664,
            length: 128.0,
            diameter: 16.0,
            periodic: true,
            omega: 0.1 + 0.2,
            dt: 0.005,
            big_diameter: 1.3,
            seed: u64::MAX,
            steps_per_turn: 2.0 * std::f64::consts::PI / (0.3 * 0.005),
            slice_width: 1.0 / 3.0,
            frame_precision: 1e-3,
            granrot_version: "0.1.0".into(),
            extra: BTreeMap::from([("gamma_s_bb".into(), "10".into())]),
        }
    }

    #[test]
    fn round_trips_exactly() {
        let m = sample();
        let map = m.to_map().unwrap();
        assert_eq!(map["omega"], "0.30000000000000004");
        assert_eq!(RunMetadata::from_map(&map).unwrap(), m);
    }

    #[test]
    fn non_finite_numbers_round_trip() {
        let mut m = sample();
        m.slice_width = f64::INFINITY;
        m.omega = f64::NAN;
        let back = RunMetadata::from_map(&m.to_map().unwrap()).unwrap();
        assert!(back.omega.is_nan());
        assert_eq!(back.slice_width, f64::INFINITY);
    }

    #[test]
    fn rejects_colliding_extra_and_missing_keys() {
        let mut m = sample();
        m.extra.insert("dt".into(), "1".into());
        assert!(m.to_map().is_err());
        let mut map = sample().to_map().unwrap();
        map.remove("seed");
        assert!(RunMetadata::from_map(&map).is_err());
        let mut map = sample().to_map().unwrap();
        map.insert("length".into(), "long".into());
        assert!(RunMetadata::from_map(&map).is_err());
    }
}
