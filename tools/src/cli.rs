//! Pieces shared by the command-line tools: the run files argument, the band-tracking
//! option group, the figure formats option, one-line error reporting, and printing that
//! tolerates a closed pipe.

use std::fmt::Display;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use crate::bands::BandParams;
use crate::error::ToolsError;
use crate::recording::Recording;
use crate::tracking::TrackerParams;

/// The run a tool reads: one file, or the pieces of a resumed run.
#[derive(Clone, Debug, clap::Args)]
pub struct RunFiles {
    /// The run file (MCAP). Several files are the pieces of one resumed run, oldest first;
    /// they must chain (same physics, each starting at a checkpoint of the one before). One
    /// file is read together with its earlier pieces when they are beside it (a resumed
    /// file names the file it continues; the campaign runner keeps `<stem>.seg<k>.mcap`).
    #[arg(required = true, value_name = "RUN")]
    pub runs: Vec<PathBuf>,
    /// Read only the file given, not the earlier pieces of its run.
    #[arg(long)]
    pub alone: bool,
}

impl RunFiles {
    /// Opens the run after checking that every file given exists; then refuses any output
    /// that is one of the run's files (by any path). Prints how the pieces were found.
    pub fn open(
        &self,
        tool: &str,
        outputs: &[Option<&PathBuf>],
    ) -> crate::error::Result<Recording> {
        for input in &self.runs {
            crate::output::check_input(input)?;
            // Run files are memory-mapped, which a device or FIFO cannot be: say so rather
            // than the kernel's "No such device".
            schemas::limits::check_run_file(input)
                .map_err(|e| usage(format!("{}: {e}", input.display())))?;
        }
        let rec = Recording::open_run(&self.runs, self.alone)?;
        let outputs: Vec<&Path> = outputs.iter().flatten().map(|p| p.as_path()).collect();
        crate::output::check_outputs(&rec.paths(), &outputs)?;
        if let Some(note) = rec.chain_note() {
            cmdline::note!("{tool}: {note}");
        }
        Ok(rec)
    }

    /// The file named for the run in reports: the last one given.
    pub fn named(&self) -> &Path {
        self.runs
            .last()
            .map(PathBuf::as_path)
            .unwrap_or(Path::new(""))
    }
}

/// How a tool's charts are printed: size on the page, base font size, PNG resolution. One
/// option group for every tool that draws; without any of the three a chart keeps its
/// screen layout (96 layout pixels per inch, tick labels 9.1 pt, no pHYs in the PNG).
#[derive(Clone, Debug, Default, clap::Args)]
pub struct PrintArgs {
    /// Size of each chart on the page: `column` (3.4 in = 86 mm wide), `page` (7 in = 178 mm
    /// wide), both as tall as the chart's shape makes them (at least 0.62 of the width, at
    /// most 9 in), or WIDTHxHEIGHT
    /// in inches or millimetres (`3.4x2.5in`, `85x60mm`). The chart is laid out anew for the
    /// size, its texts at --font-size. [default: the screen layout]
    #[arg(long, value_name = "SIZE", value_parser = parse_size, help_heading = "Figures")]
    pub size: Option<crate::chart::Size>,
    /// Base font size in points: tick labels, legends and notes; axis titles are 13% larger,
    /// chart titles 27% (4-72). [default: 8 with --size, else the screen layout's 9.1]
    #[arg(long, value_name = "PT", value_parser = finite, help_heading = "Figures")]
    pub font_size: Option<f64>,
    /// Resolution of PNG charts in pixels per inch, also written into the PNG's pHYs chunk
    /// (36-2400). SVG and PDF are vector (a heat map or render in them is embedded at this
    /// resolution). [default: 300 with --size or --font-size, else 96]
    #[arg(long, value_name = "DPI", value_parser = finite, help_heading = "Figures")]
    pub dpi: Option<f64>,
}

fn parse_size(s: &str) -> Result<crate::chart::Size, String> {
    s.parse()
}

impl PrintArgs {
    pub fn print(&self) -> crate::chart::Print {
        crate::chart::Print {
            size: self.size,
            font_pt: self.font_size,
            dpi: self.dpi,
        }
    }

    /// Checks the options and makes them the process's ([`crate::chart::set_print`]), so
    /// that every chart the tool draws is printed so.
    pub fn install(&self) -> crate::error::Result<()> {
        crate::chart::set_print(self.print())
    }
}

/// The formats of the figures a command names itself (the accuracy study's charts, the
/// reproduction report's pictures, the sweep's phase diagrams), and how they are printed.
#[derive(Clone, Debug, clap::Args)]
pub struct FigureArgs {
    /// Formats of the figures this command names itself, comma-separated: png, svg, pdf or
    /// several (png,svg). Each figure is written once per format; a markdown report links
    /// the first.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "png",
        value_name = "FORMATS",
        help_heading = "Figures"
    )]
    pub figures: Vec<crate::chart::Format>,
    #[command(flatten)]
    pub print: PrintArgs,
}

impl FigureArgs {
    /// The formats, printed as the options say (refused if out of range when written).
    pub fn figures(&self) -> crate::chart::Figures {
        crate::chart::Figures::new(&self.figures).printed(self.print.print())
    }
}

/// Options of band detection and tracking (lengths in small-particle diameters, times in
/// turns).
#[derive(Clone, Debug, clap::Args)]
pub struct TrackerArgs {
    /// Length of the time windows whose mean profile is analysed, turns (0 = every snapshot).
    #[arg(value_parser = finite, allow_hyphen_values = true, long, default_value_t = 1.0, value_name = "TURNS")]
    pub window: f64,
    /// How long the band pattern must keep differing from the accepted one before the change
    /// is accepted, turns.
    #[arg(value_parser = finite, allow_hyphen_values = true, long, default_value_t = 5.0, value_name = "TURNS")]
    pub persistence: f64,
    /// Length of the axial smoothing window, small-particle diameters.
    #[arg(value_parser = finite, allow_hyphen_values = true, long, default_value_t = 3.0, value_name = "LENGTH")]
    pub smoothing: f64,
    /// Least difference in mean smoothed small-particle volume fraction between a band and
    /// each neighbour.
    #[arg(value_parser = finite, allow_hyphen_values = true, long, default_value_t = 0.2, value_name = "FRACTION")]
    pub threshold: f64,
    /// Least band width, small-particle diameters.
    #[arg(value_parser = finite, allow_hyphen_values = true, long, default_value_t = 3.0, value_name = "LENGTH")]
    pub min_width: f64,
    /// Number of samples of the band count, wavelength and band states over the run.
    #[arg(long, value_parser = positive, default_value_t = 400, value_name = "N")]
    pub samples: usize,
    /// Length of the windows over which the pattern's drift speed is fitted, turns.
    #[arg(value_parser = finite, allow_hyphen_values = true, long, default_value_t = 100.0, value_name = "TURNS")]
    pub drift_window: f64,
}

impl Default for TrackerArgs {
    /// The command-line defaults, taken from the argument definitions above so that library
    /// callers track bands exactly as `granrot-bands` does with no options.
    fn default() -> Self {
        use clap::{Args, FromArgMatches};
        let matches = TrackerArgs::augment_args(clap::Command::new("defaults"))
            .try_get_matches_from(["defaults"])
            .expect("every tracker option has a default");
        TrackerArgs::from_arg_matches(&matches).expect("every tracker option has a default")
    }
}

impl TrackerArgs {
    /// Tracker parameters for a record spanning `span_turns`.
    pub fn params(&self, span_turns: f64) -> TrackerParams {
        let samples = self.samples.max(1) as f64;
        let sample_every = (span_turns / samples).max(self.window).max(1e-6);
        TrackerParams {
            bands: BandParams {
                smoothing: self.smoothing,
                threshold: self.threshold,
                min_width: self.min_width,
            },
            window: self.window,
            persistence: self.persistence,
            sample_every,
            drift_window: self.drift_window,
        }
    }
}

/// Parses the command line as every granrot binary does ([`cmdline::parse`]: one-line usage
/// errors with exit code 2, `--generate KIND`), after letting a closed pipe end the tool
/// quietly: every tool prints and exits.
pub fn parse<T: clap::Parser>() -> T {
    cmdline::quiet_broken_pipe();
    cmdline::parse()
}

pub use cmdline::{generated, quiet_broken_pipe, with_generate};

/// A request refused before any work (exit code 2).
pub fn usage(msg: impl Into<String>) -> ToolsError {
    ToolsError::Usage(msg.into())
}

/// A library's error met while checking a request, before any work, as a refusal (exit
/// code 2): a campaign's plan, a study's options or a run configuration that does not
/// validate. The library's own error types also describe failures met while working
/// (exit code 1), so only the binary, which knows which phase it is in, can say which.
pub fn refused(e: impl Display) -> ToolsError {
    ToolsError::Usage(e.to_string())
}

/// Whether `e`, or any error in its chain of causes (`anyhow` contexts included), is a
/// refusal before any work: [`ToolsError::Usage`], an invalid parameter, or files that are
/// not the pieces of one run.
pub fn is_refusal(e: &(dyn std::error::Error + 'static)) -> bool {
    std::iter::successors(Some(e), |e| e.source()).any(|e| {
        matches!(
            e.downcast_ref::<ToolsError>(),
            Some(
                ToolsError::Usage(_)
                    | ToolsError::InvalidParameter { .. }
                    | ToolsError::Run(schemas::Error::Chain(_))
            )
        )
    })
}

pub use cmdline::print;
pub use cmdline::values::{finite, positive, positive_finite};

/// Exit status of a tool: errors are printed on one line, prefixed with the tool's name.
/// Requests refused before any work ([`ToolsError::Usage`], an invalid parameter, files that
/// are not pieces of one run) exit with 2, like usage errors; failures while working exit
/// with 1.
pub fn finish<E>(tool: &str, result: Result<(), E>) -> ExitCode
where
    E: Display + AsRef<dyn std::error::Error + Send + Sync + 'static>,
{
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let msg = format!("{e:#}").replace('\n', " ");
            cmdline::note!("{tool}: error: {msg}");
            // The whole chain: a refusal wrapped in a context is still a refusal.
            let refused = is_refusal(e.as_ref());
            if refused {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}
