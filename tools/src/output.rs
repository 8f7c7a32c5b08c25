//! Writing results: whole files replaced atomically, so that a failed or interrupted tool
//! never leaves a half-written output behind.

use std::io::Write;
use std::path::Path;

use crate::error::{Result, ToolsError};

/// Writes `bytes` to `path` through a temporary file in the same directory, renamed over
/// the target only once everything was written and synced.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let io = |source| ToolsError::Io {
        path: path.to_path_buf(),
        source,
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path.file_name().ok_or_else(|| {
        ToolsError::InvalidInput(format!("{} is not a file path", path.display()))
    })?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

/// Formats an optional number for CSV (empty when absent or not finite).
pub fn csv_num(v: Option<f64>, decimals: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.decimals$}"),
        _ => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_the_whole_file() {
        let dir = std::env::temp_dir().join(format!("granrot-output-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("out.txt");
        write_atomic(&p, b"first, longer content").unwrap();
        write_atomic(&p, b"second").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"second");
        // No temporary file is left.
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn missing_directory_is_an_error_not_a_panic() {
        let p = Path::new("/nonexistent-granrot-dir/x.png");
        assert!(write_atomic(p, b"x").is_err());
    }

    #[test]
    fn csv_numbers() {
        assert_eq!(csv_num(Some(1.23456), 2), "1.23");
        assert_eq!(csv_num(Some(f64::NAN), 2), "");
        assert_eq!(csv_num(None, 2), "");
    }
}
