//! The command-line conventions every granrot binary shares, in one place so that the
//! simulation (`granrot-sim`, which does not link the analysis tools) and the tools behave
//! alike:
//!
//! - [`parse`]: clap parsing with one-line usage errors (exit code 2) and the `--generate`
//!   option (shell completions and man pages from the same definitions as `--help`);
//! - [`values`]: value parsers that refuse what would silently mean something else (`NaN`,
//!   `inf`, 0 where at least 1 is needed);
//! - [`table`]: the one writer of the aligned text tables and Markdown tables the binaries print;
//! - [`print`] and [`quiet_broken_pipe`]: output that ends quietly when its pipe closes.

mod generate;
mod parse;
pub mod table;
pub mod values;

pub use generate::{generated, man_page, with_generate};
pub use parse::{parse, parse_matches, usage_exit};
pub use table::{Align, Table};

use std::io::Write;

/// Makes a write to a closed pipe end the process quietly, as other Unix tools do
/// (`granrot-info a.mcap | head`), instead of a panic on the first `println!`. Rust starts
/// programs with SIGPIPE ignored; this restores the default action. Only for commands that
/// print and exit: a simulation must go on recording whatever happens to its terminal.
pub fn quiet_broken_pipe() {
    // SAFETY: called at the start of main, before any thread is spawned; it only resets a
    // signal's disposition to the system default.
    #[cfg(unix)]
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Writes text to standard output; a closed pipe (`| head`) is not an error.
pub fn print(text: &str) -> std::io::Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => other,
    }
}
