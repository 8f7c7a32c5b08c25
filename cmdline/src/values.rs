//! Value parsers for clap that refuse, at parse time and with a one-line reason, the values
//! that would otherwise mean something else silently: `NaN` and `inf` (they pick turn 0 or
//! an empty range), 0 where at least 1 is needed, negative lengths.

/// A count that must be at least 1 (`--jobs`, `--repeat`...).
pub fn positive(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(0) => Err("must be at least 1".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(format!("`{s}` is not a whole number: {e}")),
    }
}

/// A number that must be finite and above zero (a time step, a speed, a length).
pub fn positive_finite(s: &str) -> Result<f64, String> {
    let x = finite(s)?;
    if x > 0.0 {
        Ok(x)
    } else {
        Err(format!("`{s}` is not a positive number"))
    }
}

/// A number that must be finite.
pub fn finite(s: &str) -> Result<f64, String> {
    let x: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number"))?;
    if x.is_finite() {
        Ok(x)
    } else {
        Err(format!("`{s}` is not a finite number"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn what_would_mean_something_else_is_refused() {
        assert!(finite("NaN").is_err());
        assert!(finite("inf").is_err());
        assert!(finite("-1e400").is_err());
        assert_eq!(finite(" -2.5 "), Ok(-2.5));
        assert!(positive_finite("0").is_err());
        assert!(positive_finite("-0.1").is_err());
        assert_eq!(positive_finite("0.0125"), Ok(0.0125));
        assert!(positive("0").is_err());
        assert!(positive("-3").is_err());
        assert!(positive("18446744073709551616").is_err());
        assert_eq!(positive("8"), Ok(8));
    }
}
