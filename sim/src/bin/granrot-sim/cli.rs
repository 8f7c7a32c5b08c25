//! `granrot-sim`'s command line: the clap definitions of the run's flags and of the
//! `presets` and `bench` subcommands, with the help text users read (`--help`, the man page
//! and the shell completions come from here).

use clap::builder::RangedU64ValueParser;
use clap::{Args, Parser, Subcommand};
use model::{Arithmetic, Ends, InitialState};
use sim::live;
use std::path::PathBuf;

/// Simulate a binary granular mixture tumbling in a horizontal rotating cylinder, with the
/// discrete-particle model of D. C. Rapaport, Phys. Rev. E 65, 061306 (2002).
///
/// Reduced units throughout: length = nominal small-particle diameter, mass = d³, time such
/// that g = 5. A turn is 2π/Ω time units = 2π/(Ω·dt) steps (2,513 steps for Ω = 0.5,
/// dt = 0.005). Parameters come from a preset (--preset), then a TOML file (--config), then
/// the flags below, each overriding the one before.
#[derive(Parser, Debug)]
#[command(
    name = "granrot-sim",
    version = schemas::VERSION,
    about,
    long_about,
    args_conflicts_with_subcommands = true
)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Option<Command>,
    #[command(flatten)]
    pub(crate) run: RunArgs,
}

#[derive(Subcommand, Debug)]
pub(crate) enum Command {
    /// List the 24 presets of Table I with the particle count our filling rule gives.
    Presets {
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Time the engine on presets from a settled bed (settling is not timed) and print
    /// particle-steps per second, ns per particle-step, neighbour rebuilds per 1,000 steps,
    /// contacts per particle and memory per particle.
    Bench(Box<BenchArgs>),
}

/// When `bench` rebuilds the neighbour list.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub(crate) enum Trigger {
    /// Past the half-skin test, only when a pair missing from the list may reach contact.
    Local,
    /// As soon as some grain moved half the skin.
    Usual,
}

#[derive(Args, Debug)]
pub(crate) struct BenchArgs {
    /// Presets to time, comma separated (or `small`: a 10 x 12 drum for a quick check).
    #[arg(long, default_value = "A,J,T", value_delimiter = ',')]
    pub(crate) preset: Vec<String>,
    /// Thread counts to time, comma separated (0: all cores; at most 1,024).
    #[arg(long, default_value = "1,2", value_delimiter = ',', value_parser = threads())]
    pub(crate) threads: Vec<usize>,
    /// Steps to settle the bed before timing (drum turning) [default 4000 = 1.6 turns].
    #[arg(long, default_value_t = 4000, value_parser = steps(0))]
    pub(crate) settle: u64,
    /// Timed steps per measurement (at least 1: a speed over no steps is 0/0).
    #[arg(long, default_value_t = 2000, value_parser = steps(1))]
    pub(crate) steps: u64,
    /// Repeat each measurement this many times and report the median (1-1,000).
    #[arg(long, default_value_t = 3, value_parser = count(1_000))]
    pub(crate) repeat: usize,
    /// Refuse scenes expected to place more particles than this, as a run does.
    #[arg(long, value_name = "N", default_value_t = model::limits::DEFAULT_MAX_PARTICLES)]
    pub(crate) max_particles: u64,
    /// Neighbour-list skin override [length units]; with --turns a comma-separated list,
    /// each timed at every --dt [default with --turns: the skin a run at that --dt gets].
    #[arg(long, value_delimiter = ',')]
    pub(crate) skin: Vec<f64>,
    /// Cylinder length L of every timed scene instead of its preset's [length units]; the
    /// scene is then named e.g. `T@L1280`. With the preset's D this scales N in proportion,
    /// e.g. `--preset T --length 1280` for a drum of about 250,000 grains.
    #[arg(long)]
    pub(crate) length: Option<f64>,
    /// Cylinder diameter D of every timed scene instead of its preset's [length units].
    #[arg(long)]
    pub(crate) diameter: Option<f64>,
    /// Arithmetic of the engine: f64 or f32.
    #[arg(long, default_value = "f64")]
    pub(crate) arithmetic: Arithmetic,
    /// Renumber the settled bed's particles at random before timing (scene `ID+shuffled`):
    /// the memory order of a bed that has tumbled for many turns, unlike a fresh lattice's.
    #[arg(long)]
    pub(crate) shuffle: bool,
    /// Re-sort the particle arrays by cell every K neighbour-list builds; 0 never does.
    #[arg(long, value_name = "K", default_value_t = model::limits::REARRANGE_EVERY)]
    pub(crate) rearrange_every: u64,
    /// Run the pair pass as a wavefront of blocks of about P particles (0: three sweeps over
    /// the drum). Default: blocks of 8,192 from 131,072 particles on, sweeps below. Results
    /// are the same bits either way; only the speed changes.
    #[arg(long, value_name = "P")]
    pub(crate) pair_block: Option<usize>,
    /// When to rebuild the neighbour list: `local` keeps it past the usual test (some grain
    /// moved half the skin) while no pair it misses can reach contact; `usual` rebuilds at
    /// once. Results are the same bits either way; only the number of builds changes.
    #[arg(long, value_enum, default_value = "local")]
    pub(crate) trigger: Trigger,
    /// Instead of timing each setting alone, compare two settings that give the same bits
    /// on one trajectory, in alternate segments (the host's slow drifts fall on both alike):
    /// `trigger` (usual against local rebuild trigger), `pair-block` (three sweeps
    /// against a wavefront of --pair-block P particles, 8,192 by default) or `skin` (the
    /// first of two --skin values against the second; with one --dt, at that step). Prints the
    /// median speed ratio of the pairs of segments and the builds per 1,000 steps.
    #[arg(long, value_enum, value_name = "WHAT")]
    pub(crate) compare: Option<CompareArg>,
    /// Pairs of segments of --compare (1-10,000).
    #[arg(long, default_value_t = 16, value_name = "N", value_parser = count(10_000))]
    pub(crate) pairs: usize,
    /// Steps per segment of --compare (a second or two of work pairs up the slow drifts).
    #[arg(long, default_value_t = 120, value_name = "STEPS", value_parser = steps(1))]
    pub(crate) segment: u64,
    /// Time to result: instead of --steps, time this many turns of each preset from its
    /// settled bed (settled at the preset's dt) through the run loop of `granrot-sim`,
    /// recording a scratch file at the default schedule in the temporary directory (removed
    /// after; --no-record for none), at every --dt on every --threads, in --repeat rounds
    /// with the order rotated; prints seconds per turn, the speed-up over the first --dt
    /// paired round by round, and the hours the paper's length takes (--paper-turns).
    #[arg(long, value_name = "TURNS", value_parser = positive)]
    pub(crate) turns: Option<f64>,
    /// Time steps of --turns, comma separated [default: the preset's, 0.005].
    #[arg(long, value_delimiter = ',', value_parser = positive)]
    pub(crate) dt: Vec<f64>,
    /// --turns without the recorder.
    #[arg(long)]
    pub(crate) no_record: bool,
    /// The run length --turns extrapolates to [default: the preset's turns in Table I].
    #[arg(long, value_name = "TURNS", value_parser = positive)]
    pub(crate) paper_turns: Option<f64>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub(crate) json: bool,
}

/// A finite number above zero (turns, time steps).
fn positive(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err(format!("`{s}` is not a number above zero")),
    }
}

/// Step counts from `least` up to [`model::limits::MAX_STEPS`], the most a run may take.
fn steps(least: u64) -> RangedU64ValueParser<u64> {
    RangedU64ValueParser::<u64>::new().range(least..=model::limits::MAX_STEPS as u64)
}

/// Thread counts 0 (all cores) to [`model::limits::MAX_THREADS`].
fn threads() -> RangedU64ValueParser<usize> {
    RangedU64ValueParser::<usize>::new().range(0..=model::limits::MAX_THREADS as u64)
}

/// Counts 1 to `most` (repeats, pairs: each is a measurement kept in memory and time spent).
fn count(most: u64) -> RangedU64ValueParser<usize> {
    RangedU64ValueParser::<usize>::new().range(1..=most)
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub(crate) enum CompareArg {
    Trigger,
    PairBlock,
    /// The first --skin against the second.
    Skin,
}

#[derive(Args, Debug)]
pub(crate) struct RunArgs {
    /// Start from run ID of the paper's Table I (A-Y; see `granrot-sim presets`).
    #[arg(long, short = 'p', value_name = "ID")]
    pub(crate) preset: Option<String>,
    /// Read parameters from a TOML file (keys as the long flags, with underscores; recording
    /// settings in a [record] table). Unknown keys are refused.
    #[arg(long, short = 'c', value_name = "FILE")]
    pub(crate) config: Option<PathBuf>,
    /// Record the run into this MCAP file (overwritten if it exists).
    #[arg(long, short = 'o', value_name = "FILE.mcap")]
    pub(crate) output: Option<PathBuf>,
    /// Continue the run recorded in FILE from its last checkpoint, bit-identically. Its
    /// parameters are used; --turns sets the turn at which the continued run ends (default:
    /// the original length), and threads and recording settings may be changed.
    #[arg(long, value_name = "FILE.mcap")]
    pub(crate) resume: Option<PathBuf>,
    /// Print the final configuration as TOML and exit without running.
    #[arg(long)]
    pub(crate) print_config: bool,
    /// No progress bar or summary on stderr.
    #[arg(long, short = 'q')]
    pub(crate) quiet: bool,

    /// Cylinder length L [length units; default 128].
    #[arg(long, allow_hyphen_values = true, help_heading = "Container")]
    pub(crate) length: Option<f64>,
    /// Cylinder diameter D [length units; default 16].
    #[arg(long, allow_hyphen_values = true, help_heading = "Container")]
    pub(crate) diameter: Option<f64>,
    /// Cylinder angular velocity Ω [rad per time unit; default 0.5].
    #[arg(long, allow_hyphen_values = true, help_heading = "Container")]
    pub(crate) omega: Option<f64>,
    /// Cylinder ends: periodic or capped [default periodic].
    #[arg(long, allow_hyphen_values = true, help_heading = "Container")]
    pub(crate) ends: Option<Ends>,

    /// Initial FCC number density ρ [particles per unit volume; default 0.3].
    #[arg(long, allow_hyphen_values = true, help_heading = "Particles")]
    pub(crate) density: Option<f64>,
    /// Nominal big-particle diameter b [small = 1; default 1.3].
    #[arg(long, allow_hyphen_values = true, help_heading = "Particles")]
    pub(crate) big: Option<f64>,
    /// Initial state: mixed or segregated [default mixed].
    #[arg(long, allow_hyphen_values = true, help_heading = "Particles")]
    pub(crate) init: Option<InitialState>,
    /// Diameters uniform in [d − spread, d] [default 0.2].
    #[arg(long, allow_hyphen_values = true, help_heading = "Particles")]
    pub(crate) spread: Option<f64>,
    /// Speed of the random initial velocities [default 0.5].
    #[arg(long, allow_hyphen_values = true, help_heading = "Particles")]
    pub(crate) init_speed: Option<f64>,
    /// Seed of the initial state [default 1].
    #[arg(long, allow_hyphen_values = true, help_heading = "Particles")]
    pub(crate) seed: Option<u64>,

    /// Sliding friction γ_s big-big [default 10].
    #[arg(long, allow_hyphen_values = true, help_heading = "Friction")]
    pub(crate) gamma_bb: Option<f64>,
    /// Sliding friction γ_s small-small [default 2].
    #[arg(long, allow_hyphen_values = true, help_heading = "Friction")]
    pub(crate) gamma_ss: Option<f64>,
    /// Sliding friction γ_s big-wall [default 10].
    #[arg(long, allow_hyphen_values = true, help_heading = "Friction")]
    pub(crate) gamma_bw: Option<f64>,
    /// Sliding friction γ_s small-wall [default 2].
    #[arg(long, allow_hyphen_values = true, help_heading = "Friction")]
    pub(crate) gamma_sw: Option<f64>,
    /// Normal damping γ_n [default 5].
    #[arg(long, allow_hyphen_values = true, help_heading = "Friction")]
    pub(crate) gamma_n: Option<f64>,
    /// Gravity g along −z [default 5].
    #[arg(long, allow_hyphen_values = true, help_heading = "Friction")]
    pub(crate) gravity: Option<f64>,
    /// Moment-of-inertia factor κ, I = κ m d²/2 [default 0.2, solid sphere].
    #[arg(long, allow_hyphen_values = true, help_heading = "Friction")]
    pub(crate) kappa: Option<f64>,

    /// Timestep dt [time units; default 0.005, as the paper].
    #[arg(long, allow_hyphen_values = true, help_heading = "Numerics")]
    pub(crate) dt: Option<f64>,
    /// Cylinder turns to simulate [default: the preset's, else 1].
    #[arg(long, allow_hyphen_values = true, help_heading = "Numerics")]
    pub(crate) turns: Option<f64>,
    /// Neighbour-list skin [length units; default, unless --config names one: 0.4 up to
    /// dt 0.005, above it 0.4 x sqrt(dt / 0.005), at most 0.8]. Never changes results, only
    /// the speed.
    #[arg(long, allow_hyphen_values = true, help_heading = "Numerics")]
    pub(crate) skin: Option<f64>,
    /// Worker threads; 0 = all cores. Never changes results [default 0].
    #[arg(long, short = 'j', help_heading = "Numerics")]
    pub(crate) threads: Option<usize>,
    /// Arithmetic of the force loop and state: f64 or f32 [default f64].
    #[arg(long, allow_hyphen_values = true, help_heading = "Numerics")]
    pub(crate) arithmetic: Option<Arithmetic>,
    /// Stability guard: stop when any contact overlaps by more than this fraction of its
    /// contact diameter [default 0.4].
    #[arg(long, allow_hyphen_values = true, help_heading = "Numerics")]
    pub(crate) max_overlap: Option<f64>,
    /// Refuse runs expected to place more particles than this (each needs ~1.8 kB of memory
    /// at most; the file format's limit is 16,777,216). Raise it for a larger drum on a
    /// machine with the memory.
    #[arg(
        long,
        value_name = "N",
        default_value_t = model::limits::DEFAULT_MAX_PARTICLES,
        help_heading = "Numerics"
    )]
    pub(crate) max_particles: u64,

    /// Particle frames every this many turns [default 1].
    #[arg(long, allow_hyphen_values = true, help_heading = "Recording")]
    pub(crate) frame_every: Option<f64>,
    /// Slice concentrations every this many turns [default 0.1].
    #[arg(long, allow_hyphen_values = true, help_heading = "Recording")]
    pub(crate) slice_every: Option<f64>,
    /// Diagnostics every this many turns [default 0.1].
    #[arg(long, allow_hyphen_values = true, help_heading = "Recording")]
    pub(crate) diag_every: Option<f64>,
    /// Checkpoints every this many turns, and at the end [default 100].
    #[arg(long, allow_hyphen_values = true, help_heading = "Recording")]
    pub(crate) checkpoint_every: Option<f64>,
    /// Foxglove /scene updates every this many turns; 0 = none [default 10].
    #[arg(long, allow_hyphen_values = true, help_heading = "Recording")]
    pub(crate) scene_every: Option<f64>,
    /// Foxglove /particles point clouds (13 B per grain) every this many turns, for playback
    /// frame by frame in Foxglove's 3D panel; 0 = none, the channel is then absent [default 0].
    #[arg(
        long,
        value_name = "TURNS",
        allow_hyphen_values = true,
        help_heading = "Recording"
    )]
    pub(crate) point_cloud_every: Option<f64>,
    /// Frame position precision [length units; default 0.001].
    #[arg(long, allow_hyphen_values = true, help_heading = "Recording")]
    pub(crate) precision: Option<f64>,
    /// Axial slice width [length units; default 1].
    #[arg(long, allow_hyphen_values = true, help_heading = "Recording")]
    pub(crate) slice_width: Option<f64>,
    /// One keyframe every N frames, the frames between stored as differences to it: 1
    /// stores only keyframes; 4 saves about 25% of the frames' bytes at frames 0.01 turn
    /// apart, 4% at a turn apart, and a damaged keyframe then costs up to N-1 frames after it
    /// [frames; default 1].
    #[arg(long, value_name = "N", help_heading = "Recording")]
    pub(crate) keyframe_every: Option<u32>,

    /// Serve the run live over the Foxglove WebSocket protocol at ADDR (HOST:PORT; without a
    /// value 127.0.0.1:8765, this machine only), and open ws://ADDR in Foxglove (Open
    /// connection -> Foxglove WebSocket). Topics and schemas are the file's, plus
    /// /granrot/run (the configuration) and /particles point clouds every --live-every turns;
    /// the file is written as without it. The engine never waits for a viewer: what a slow
    /// one cannot take is dropped and counted. Any other address than 127.0.0.1 or [::1]
    /// lets everyone who reaches it watch the run, without password or encryption.
    #[arg(
        long,
        value_name = "ADDR",
        num_args = 0..=1,
        default_missing_value = live::DEFAULT_ADDR,
        value_parser = live::parse_addr,
        help_heading = "Live view"
    )]
    pub(crate) live: Option<std::net::SocketAddr>,
    /// Turns between the live /particles point clouds (13 B per grain each).
    #[arg(
        long,
        value_name = "TURNS",
        default_value_t = 0.1,
        help_heading = "Live view"
    )]
    pub(crate) live_every: f64,
    /// Wait for a viewer to connect and subscribe before the first step (Ctrl-C gives up).
    #[arg(long, requires = "live", help_heading = "Live view")]
    pub(crate) live_wait: bool,
    /// Write a Foxglove layout for watching this run live to FILE (Layouts -> Import from
    /// file): the 3D view of the clouds and the turning drum, plots of three slices and the
    /// energies, made for this run's parameters and listing only the topics served.
    #[arg(
        long,
        value_name = "FILE",
        requires = "live",
        help_heading = "Live view"
    )]
    pub(crate) layout: Option<PathBuf>,
}
