//! `--generate KIND`: shell completion scripts and man pages, both from the clap definition
//! itself, so that they always match the binary they come from.

use std::io::Write;

const GENERATE: &str = "generate";
const KINDS: [&str; 6] = ["bash", "zsh", "fish", "elvish", "powershell", "man"];

/// Adds the `--generate KIND` option: `bash`, `zsh`, `fish`, `elvish` or `powershell` print
/// a completion script for that shell, `man` the man page (roff, every subcommand
/// included).
pub fn with_generate(cmd: clap::Command) -> clap::Command {
    cmd.arg(
        clap::Arg::new(GENERATE)
            .long(GENERATE)
            .value_name("KIND")
            .value_parser(KINDS)
            .exclusive(true)
            .help("Print a shell completion script (bash, zsh, fish, elvish, powershell) or the man page (man) and exit"),
    )
}

/// Prints what `--generate` asked for, if it was given; true when it was.
pub fn generated(cmd: &mut clap::Command, m: &clap::ArgMatches) -> std::io::Result<bool> {
    use clap_complete::Shell;
    let Some(kind) = m.get_one::<String>(GENERATE) else {
        return Ok(false);
    };
    // Rendered whole first, then written as any listing is (`| head` ends it quietly; the
    // generators would panic on a closed pipe).
    let text = match kind.as_str() {
        "man" => man_page(cmd.clone())?,
        shell => {
            let shell = match shell {
                "bash" => Shell::Bash,
                "zsh" => Shell::Zsh,
                "fish" => Shell::Fish,
                "elvish" => Shell::Elvish,
                _ => Shell::PowerShell,
            };
            let name = cmd.get_name().to_string();
            let mut text = Vec::new();
            clap_complete::generate(shell, cmd, name, &mut text);
            text
        }
    };
    crate::print(&String::from_utf8_lossy(&text)).map(|_| true)
}

/// The man page of `cmd` (roff). A command with subcommands gets one page that holds them
/// all, a subsection each with its synopsis, description and options, rather than
/// references to pages `name-sub(1)` that nothing installs.
pub fn man_page(cmd: clap::Command) -> std::io::Result<Vec<u8>> {
    let mut cmd = cmd;
    cmd.build();
    let name = cmd.get_name().to_string();
    let man = clap_mangen::Man::new(cmd.clone());
    let mut page = Vec::new();
    man.render_title(&mut page)?;
    man.render_name_section(&mut page)?;
    man.render_synopsis_section(&mut page)?;
    man.render_description_section(&mut page)?;
    if cmd.get_arguments().any(|a| !a.is_hide_set()) {
        man.render_options_section(&mut page)?;
    }
    let subs: Vec<&clap::Command> = cmd
        .get_subcommands()
        .filter(|s| !s.is_hide_set() && s.get_name() != "help")
        .collect();
    if !subs.is_empty() {
        writeln!(
            page,
            ".SH COMMANDS\nEach command takes the options listed under it; \\fB{name} COMMAND --help\\fR prints the same."
        )?;
        for sub in subs {
            let full = format!("{name} {}", sub.get_name());
            let sub_man = clap_mangen::Man::new(sub.clone().bin_name(full.clone()));
            let mut part = Vec::new();
            sub_man.render_synopsis_section(&mut part)?;
            sub_man.render_description_section(&mut part)?;
            if sub.get_arguments().any(|a| !a.is_hide_set()) {
                sub_man.render_options_section(&mut part)?;
            }
            writeln!(page, ".SS \"{full}\"")?;
            // The subcommand's own sections become paragraphs of its subsection.
            for line in String::from_utf8_lossy(&part).lines() {
                match line {
                    ".SH SYNOPSIS" => {}
                    ".SH DESCRIPTION" => writeln!(page, ".PP")?,
                    ".SH OPTIONS" => writeln!(page, ".PP\nOptions:")?,
                    other => writeln!(page, "{other}")?,
                }
            }
        }
    }
    if cmd.get_version().is_some() {
        man.render_version_section(&mut page)?;
    }
    Ok(page)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tool() -> clap::Command {
        clap::Command::new("granrot-tool")
            .version("1.0")
            .about("A tool")
            .arg(
                clap::Arg::new("quiet")
                    .long("quiet")
                    .help("Say less")
                    .action(clap::ArgAction::SetTrue),
            )
            .subcommand(
                clap::Command::new("plan").about("Print the plan").arg(
                    clap::Arg::new("json")
                        .long("json")
                        .help("As JSON")
                        .action(clap::ArgAction::SetTrue),
                ),
            )
            .subcommand(clap::Command::new("submit").about("Submit the jobs"))
    }

    #[test]
    fn the_man_page_holds_every_subcommand_and_names_no_other_page() {
        let page = String::from_utf8(man_page(with_generate(tool())).unwrap()).unwrap();
        assert!(page.contains(".SS \"granrot-tool plan\""), "{page}");
        assert!(page.contains(".SS \"granrot-tool submit\""), "{page}");
        assert!(page.contains("As JSON"), "{page}");
        assert!(page.contains("Print the plan"), "{page}");
        assert!(!page.contains("granrot-tool-plan(1)"), "{page}");
        // One section of each kind: the subcommands' sections were made subsections.
        assert_eq!(page.matches(".SH SYNOPSIS").count(), 1, "{page}");
        assert_eq!(page.matches(".SH OPTIONS").count(), 1, "{page}");
    }

    #[test]
    fn generate_is_listed_in_help() {
        let help = with_generate(tool()).render_help().to_string();
        assert!(help.contains("--generate <KIND>"), "{help}");
    }
}
