//! The command-line conventions every granrot binary shares, in one place so that the
//! simulation (`granrot-sim`, which does not link the analysis tools) and the tools behave
//! alike:
//!
//! - [`parse`]: clap parsing with one-line usage errors (exit code 2) and the `--generate`
//!   option (shell completions and man pages from the same definitions as `--help`);
//! - [`values`]: value parsers that refuse what would silently mean something else (`NaN`,
//!   `inf`, 0 where at least 1 is needed);
//! - [`table`]: the one writer of the aligned text tables and Markdown tables the binaries print;
//! - [`print`] and [`quiet_broken_pipe`]: output that ends quietly when its pipe closes;
//! - [`note!`] and [`out!`]: `eprintln!` and `println!` that never panic. A note that cannot
//!   be written (standard error closed, or its file on a full disk) is dropped and the work
//!   goes on: a run must not die for a log line, and an error must keep its exit code. The
//!   main output that cannot be written is an error the caller returns (one line, exit 1).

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

/// `eprintln!` that never panics: what cannot be written to standard error is dropped.
#[macro_export]
macro_rules! note {
    ($($arg:tt)*) => {{
        use ::std::io::Write as _;
        let _ = ::std::writeln!(::std::io::stderr(), $($arg)*);
    }};
}

/// `println!` as a result: [`print`] of the formatted line (a closed pipe is not an error;
/// a full disk is, `std::io::Error` to return).
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::print(&::std::format!("{}\n", ::std::format_args!($($arg)*)))
    };
}

/// Writes text to standard output; a closed pipe (`| head`) is not an error.
pub fn print(text: &str) -> std::io::Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        Err(e) => Err(std::io::Error::new(
            e.kind(),
            format!("cannot write standard output: {e}"),
        )),
        Ok(()) => Ok(()),
    }
}
