//! Least-squares fits the study reports: the power law `y = a x^p` of the energy error
//! against δt (a straight line in log-log), and the slope of a time series.

/// A fitted power law `y = prefactor · x^exponent`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PowerLaw {
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub exponent: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub prefactor: f64,
    /// Standard error of the exponent (NaN with fewer than three points).
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub exponent_stderr: f64,
    pub points: usize,
}

/// Least-squares line `y = intercept + slope x`: (slope, intercept, slope's standard error).
pub fn line(x: &[f64], y: &[f64]) -> Option<(f64, f64, f64)> {
    let pts: Vec<(f64, f64)> = x
        .iter()
        .zip(y)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(&a, &b)| (a, b))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let se = if pts.len() > 2 {
        let rss: f64 = pts
            .iter()
            .map(|p| (p.1 - intercept - slope * p.0).powi(2))
            .sum();
        (rss / (n - 2.0) / sxx).sqrt()
    } else {
        f64::NAN
    };
    Some((slope, intercept, se))
}

/// Fit `y = a x^p` to the points with positive x and y.
pub fn power_law(x: &[f64], y: &[f64]) -> Option<PowerLaw> {
    let (lx, ly): (Vec<f64>, Vec<f64>) = x
        .iter()
        .zip(y)
        .filter(|(a, b)| **a > 0.0 && **b > 0.0)
        .map(|(a, b)| (a.ln(), b.ln()))
        .unzip();
    let (p, c, se) = line(&lx, &ly)?;
    Some(PowerLaw {
        exponent: p,
        prefactor: c.exp(),
        exponent_stderr: se,
        points: lx.len(),
    })
}

/// Median of the finite values (NaN if none).
pub fn median(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return f64::NAN;
    }
    s.sort_by(f64::total_cmp);
    let m = s.len() / 2;
    if s.len() % 2 == 1 {
        s[m]
    } else {
        0.5 * (s[m - 1] + s[m])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_an_exact_power_law_and_a_median() {
        let x = [0.001, 0.002, 0.004, 0.008];
        let y: Vec<f64> = x.iter().map(|v: &f64| 3.0 * v * v).collect();
        let f = power_law(&x, &y).unwrap();
        assert!((f.exponent - 2.0).abs() < 1e-12 && (f.prefactor - 3.0).abs() < 1e-9);
        assert!(f.exponent_stderr < 1e-9);
        assert_eq!(median(&[3.0, 1.0, f64::NAN, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0]), 2.5);
        assert!(power_law(&[1.0], &[1.0]).is_none());
    }
}
