//! Parsing a command line the way every granrot binary does: usage errors on one line,
//! prefixed with the program's name, exit code 2; help and version in full, exit code 0
//! (1 when standard output cannot take them);
//! `--generate KIND` answered before anything else.

use crate::generate::{generated, with_generate};

/// Parses the command line into `T`. A usage error is printed on one line (clap's reason up
/// to its first blank line) and ends the process with exit code 2; `--help` and `--version`
/// print in full and exit 0; `--generate KIND` prints what it asks for and exits 0.
pub fn parse<T: clap::Parser>() -> T {
    let (mut cmd, m) = parse_matches(T::command());
    T::from_arg_matches(&m).unwrap_or_else(|e| usage_exit(&mut cmd, e))
}

/// [`parse`] for a command built by hand: returns the command (with `--generate` added)
/// and its matches.
pub fn parse_matches(cmd: clap::Command) -> (clap::Command, clap::ArgMatches) {
    let mut cmd = with_generate(cmd);
    // A command that requires a subcommand still answers `--generate` alone.
    if std::env::args_os().any(|a| a.to_string_lossy().starts_with("--generate")) {
        cmd = cmd.subcommand_required(false).arg_required_else_help(false);
    }
    let m = match cmd.try_get_matches_from_mut(std::env::args_os()) {
        Ok(m) => m,
        Err(e) => usage_exit(&mut cmd, e),
    };
    match generated(&mut cmd, &m) {
        Ok(true) => std::process::exit(0),
        Ok(false) => {}
        Err(e) => {
            crate::note!("{}: error: {e}", cmd.get_name());
            std::process::exit(1);
        }
    }
    (cmd, m)
}

/// Ends the process for a command line clap refused: help and version in full (exit 0), a
/// usage error on one line, the reason up to clap's first blank line (exit 2).
pub fn usage_exit(cmd: &mut clap::Command, e: clap::Error) -> ! {
    if !e.use_stderr() {
        use std::io::IsTerminal;
        if std::io::stdout().is_terminal() {
            // clap's own printing, in colour where the terminal has it.
            e.exit();
        }
        // Help and version into a file or pipe: one that cannot take them (a full disk) is
        // an error, exit 1, as any other output (a closed pipe is not).
        if let Err(err) = crate::print(&e.render().to_string()) {
            crate::note!("{}: error: {err}", cmd.get_name());
            std::process::exit(1);
        }
        std::process::exit(0);
    }
    let text = e.format(cmd).render().to_string();
    crate::note!(
        "{}: error: {} (see --help)",
        cmd.get_name(),
        first_paragraph(&text)
    );
    std::process::exit(2);
}

/// clap's message up to its first blank line, on one line, without its `error: ` prefix
/// (the missing arguments are listed on the lines after "not provided:").
fn first_paragraph(text: &str) -> String {
    let lines: Vec<&str> = text
        .lines()
        .map(str::trim)
        .take_while(|l| !l.is_empty())
        .collect();
    let joined = lines.join(" ");
    let reason = joined.strip_prefix("error: ").unwrap_or(&joined);
    if reason.is_empty() {
        "invalid arguments".into()
    } else {
        reason.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::first_paragraph;

    #[test]
    fn a_usage_error_is_its_first_paragraph_on_one_line() {
        let text = "error: the following required arguments were not provided:\n  <RUN>...\n\nUsage: granrot-info <RUN>...\n";
        assert_eq!(
            first_paragraph(text),
            "the following required arguments were not provided: <RUN>..."
        );
        assert_eq!(first_paragraph("\n"), "invalid arguments");
    }
}
