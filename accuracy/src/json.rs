//! NaN through JSON: serde_json writes a value that could not be measured (NaN, or an
//! infinity) as `null`; the study's own tables must read back whatever it wrote, so every
//! measured `f64` of a deserialised type reads `null` as NaN.

use serde::Deserialize;

/// `null` as NaN, for an `f64` field (`#[serde(deserialize_with = "...")]`).
pub(crate) fn nan_if_null<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// [`nan_if_null`] for each element of a list.
pub(crate) fn nans_if_null<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<Vec<f64>, D::Error> {
    Ok(Vec::<Option<f64>>::deserialize(d)?
        .into_iter()
        .map(|x| x.unwrap_or(f64::NAN))
        .collect())
}
