//! The markdown of `docs/REPRODUCTION.md`: the quick and full tiers' report (a row per run
//! beside Table I, the friction rules checked run by run, the cost table), and the named
//! blocks that the long tier and the seed study own inside it ([`splice`], [`keep_blocks`]).

use super::*;
use cmdline::Table;

/// One line of the report: the plan, and the analysis of what the run's files hold (complete
/// or stopped short).
#[derive(Clone, Debug)]
pub struct ReportRow {
    pub run: PlannedRun,
    pub state: RunState,
    pub analysis: Option<RunAnalysis>,
    /// The space-time picture, relative to the report.
    pub picture: Option<String>,
}

/// Settings the report states so a reader can rerun it.
#[derive(Clone, Debug)]
pub struct ReportContext {
    pub tier: Tier,
    pub command: String,
    pub data_dir: PathBuf,
    pub commit: Option<String>,
    /// Wall-clock seconds this invocation spent running simulations.
    pub suite_wall_seconds: Option<f64>,
    /// Speed the cost estimates assume [particle-steps per second per core].
    pub speed: f64,
}

/// The cost of a set of runs: particle-steps and hours on 2, 16 and 64 cores at `speed`
/// particle-steps per second per core, assuming runs are spread over the cores perfectly.
pub fn cost_table(runs: &[PlannedRun], speed: f64) -> String {
    let mut table = Table::plain([
        "run",
        "particles",
        "turns",
        "dt",
        "particle-steps",
        "core-hours",
    ]);
    let mut total = 0.0;
    for r in runs {
        let ps = r.particle_steps();
        total += ps;
        table.row([
            r.spec.name.clone(),
            r.particles.to_string(),
            turns_text(r.turns),
            r.preset.config.dt.to_string(),
            format!("{ps:.3e}"),
            format!("{:.1}", ps / speed / 3600.0),
        ]);
    }
    let mut s = table.markdown();
    let hours = total / speed / 3600.0;
    let _ = writeln!(
        s,
        "\nTotal {total:.3e} particle-steps = {hours:.1} core-hours at {speed:.2e} particle-steps/s \
         per core: {:.1} h on 2 cores, {:.2} h on 16, {:.2} h on 64.",
        hours / 2.0,
        hours / 16.0,
        hours / 64.0
    );
    s
}

/// The markdown of `docs/REPRODUCTION.md`.
pub fn report(ctx: &ReportContext, rows: &[ReportRow]) -> String {
    let mut s = String::new();
    let tier = ctx.tier.name();
    let _ = writeln!(s, "# Reproduction of Table I (tier {tier})\n");
    let _ = writeln!(
        s,
        "Written by `granrot-reproduce` from the run files in `{}`; do not edit by hand. \
         Rerun with:\n\n```sh\n{}\n```\n",
        ctx.data_dir.display(),
        ctx.command
    );
    if let Some(c) = &ctx.commit {
        let _ = writeln!(s, "Source: commit `{c}`.\n");
    }
    let done: Vec<&ReportRow> = rows.iter().filter(|r| r.analysis.is_some()).collect();
    let complete = rows
        .iter()
        .filter(|r| r.state == RunState::Complete)
        .count();
    let partial = done.len() - complete.min(done.len());
    let wall: f64 = done
        .iter()
        .map(|r| r.analysis.as_ref().map_or(0.0, |a| a.wall_seconds))
        .sum();
    // Particle-steps actually simulated: a partial run counts as far as it got.
    let psteps: f64 = done
        .iter()
        .map(|r| {
            let reached = r.analysis.as_ref().map_or(0.0, |a| a.last_turn);
            r.run.particle_steps() * (reached / r.run.turns).min(1.0)
        })
        .sum();
    let partial_text = if partial > 0 {
        format!(
            " ({partial} more stopped short of {} turns and reported as far as they got)",
            rows.first().map_or(0.0, |r| r.run.turns)
        )
    } else {
        String::new()
    };
    let _ = writeln!(
        s,
        "{} of {} runs complete{}; {:.3e} particle-steps; simulation wall time {:.2} h summed \
         over runs (runs may have shared the machine, so this is not elapsed time).\n",
        complete,
        rows.len(),
        partial_text,
        psteps,
        wall / 3600.0
    );
    // What the tier costs on a machine to itself, at the stated speed: the summed wall time
    // above mixes quiet and loaded hours.
    let tier_psteps: f64 = rows.iter().map(|r| r.run.particle_steps()).sum();
    let core_hours = tier_psteps / ctx.speed / 3600.0;
    let _ = writeln!(
        s,
        "The whole tier is {:.3e} particle-steps: at {:.2e} particle-steps/s per core \
         (`--speed`), {:.1} core-hours, i.e. {:.1} h on 2 cores running two runs at a time.\n",
        tier_psteps,
        ctx.speed,
        core_hours,
        core_hours / 2.0
    );
    if let Some(w) = ctx.suite_wall_seconds {
        let _ = writeln!(
            s,
            "The invocation that wrote this report spent {} (elapsed) running simulations.\n",
            hours_minutes(w)
        );
    }
    s += "## Free choices\n\n\
          The model and every Table I parameter are the paper's. The choices the paper leaves \
          open are ours: the FCC lattice filling rule (`model/src/init.rs`; exact N for the \
          mixed runs, 3,340 for the segregated ones), initial velocities of speed 0.5 in \
          random directions, diameters uniform in [d − 0.2, d], the seed (given per run below), \
          and the band tracker's settings (`granrot-bands` defaults for the run's length).\n\n";
    s += "## Runs against Table I\n\n";
    let mut table = Table::plain([
        "run",
        "rule",
        "N (paper)",
        "turns (paper)",
        "seed",
        "wall",
        "bands: paper",
        "bands: granrot",
        "onset turn",
        "verdict",
    ]);
    for r in rows {
        let p = &r.run.preset;
        let paper_n = p.paper_n;
        match &r.analysis {
            Some(a) => table.row([
                p.id.to_string(),
                Rule::of(p).text().to_string(),
                format!("{} ({paper_n})", a.particles),
                format!(
                    "{} ({:.0})",
                    if r.state == RunState::Complete {
                        turns_text(a.last_turn)
                    } else {
                        format!("{} of {}, stopped", turns_text(a.last_turn), r.run.turns)
                    },
                    p.config.turns
                ),
                a.seed.to_string(),
                hours_minutes(a.wall_seconds),
                p.paper_bands.to_string(),
                a.summary.table.clone(),
                a.onset_turn.map_or("-".into(), |t| format!("{t:.1}")),
                Verdict::judge(p, a).text().to_string(),
            ]),
            None => table.row([
                p.id.to_string(),
                Rule::of(p).text().to_string(),
                format!("{} ({paper_n})", r.run.particles),
                format!("- ({:.0})", p.config.turns),
                r.run.seed.to_string(),
                "-".into(),
                p.paper_bands.to_string(),
                format!(
                    "not run ({})",
                    match r.state {
                        RunState::Resumable { .. } => "partial",
                        _ => "missing",
                    }
                ),
                "-".into(),
                "-".into(),
            ]),
        };
    }
    s += &table.markdown();
    s += "\nVerdict: bands agree when both end segregated with granrot's final count inside the \
          paper's first-to-last range widened by 2, or when neither has bands. The paper's runs \
          are longer than ours; a count above the paper's final one can still coarsen.\n\n";
    s += &rules_section(rows);
    if ctx.tier == Tier::Quick
        && let Ok(full) = plan(Tier::Full, None, 1, None, &ctx.data_dir)
    {
        let _ = writeln!(
            s,
            "## Tier full\n\nEvery run of Table I at the paper's length \
             (`granrot-reproduce --tier full`; not run here). Its cost at the speed assumed \
             here (`--speed`; see docs/PERFORMANCE.md for the measured figures). The wider \
             drums (J and K, D = 24; T, D = 32) cost 30-60% more per particle-step on one \
             core than the D = 16 ones, so at a 128 x 16 drum's speed these hours are a lower \
             bound:\n"
        );
        s += &cost_table(&full, ctx.speed);
        s.push('\n');
    }
    s += "## Space-time plots\n\n\
          Composition of each axial slice (vertical, length units) against turns (horizontal), \
          as in the paper's space-time figures: dark = pure small, light = pure big.\n\n";
    for r in rows {
        if let (Some(a), Some(pic)) = (&r.analysis, &r.picture) {
            let _ = writeln!(
                s,
                "**{}** ({}, {} turns, bands {}): ![run {} space-time]({})\n",
                r.run.preset.id,
                gammas(&r.run.preset),
                turns_text(a.last_turn),
                a.summary.table,
                r.run.preset.id,
                pic
            );
        }
    }
    s
}

/// The line that opens the report block `name`.
pub(crate) fn block_start(name: &str) -> String {
    format!("<!-- granrot-reproduce: {name} -->")
}

pub(crate) fn block_end(name: &str) -> String {
    format!("<!-- granrot-reproduce: end of {name} -->")
}

/// Where block `name` lies in `text` (start of its opening line to the end of its closing
/// line), if it is there.
pub(crate) fn block_span(text: &str, name: &str) -> Option<(usize, usize)> {
    let (start, end) = (block_start(name), block_end(name));
    let a = text.find(&start)?;
    let b = a + text[a..].find(&end)? + end.len();
    let b = if text[b..].starts_with('\n') {
        b + 1
    } else {
        b
    };
    Some((a, b))
}

/// `text` with block `name` set to `body` (wrapped in the block's marker comments): in place
/// when the block is there, else appended. The tiers and the seed study each own a block of
/// one report, so that writing one leaves the others as they were.
pub fn splice(text: &str, name: &str, body: &str) -> String {
    let block = format!(
        "{}\n{}\n{}\n",
        block_start(name),
        body.trim_end(),
        block_end(name)
    );
    match block_span(text, name) {
        Some((a, b)) => format!("{}{block}{}", &text[..a], &text[b..]),
        None if text.is_empty() => block,
        None if text.ends_with("\n\n") => format!("{text}{block}"),
        None if text.ends_with('\n') => format!("{text}\n{block}"),
        None => format!("{text}\n\n{block}"),
    }
}

/// The body of block `name` in `text`, if it is there.
pub fn block_body<'a>(text: &'a str, name: &str) -> Option<&'a str> {
    let (a, b) = block_span(text, name)?;
    let inner = &text[a + block_start(name).len()..b];
    let inner = inner.trim_end_matches('\n');
    Some(
        inner
            .strip_suffix(&block_end(name))
            .unwrap_or(inner)
            .trim_matches('\n'),
    )
}

/// `text` with block `name` set to `body`: in place when the block is there, else right
/// after the report's title line, so that it opens the report.
pub fn splice_top(text: &str, name: &str, body: &str) -> String {
    if block_span(text, name).is_some() || !text.starts_with("# ") {
        return splice(text, name, body);
    }
    let title_end = text.find('\n').map_or(text.len(), |i| i + 1);
    let (title, rest) = text.split_at(title_end);
    let block = splice("", name, body);
    format!("{title}\n{block}\n{}", rest.trim_start_matches('\n'))
}

/// `new` (a tier's report) with the blocks of the other parts ([`long::BLOCK`],
/// [`seeds::BLOCK`]) that `old` (the report it replaces) had, so that rewriting the quick
/// tier keeps the long tier's and the seed study's sections.
pub fn keep_blocks(old: &str, new: &str) -> String {
    let mut out = new.to_string();
    for name in [seeds::BLOCK, long::BLOCK] {
        if let Some(body) = block_body(old, name) {
            out = splice(&out, name, body);
        }
    }
    if let Some(body) = block_body(old, super::overview::BLOCK) {
        out = splice_top(&out, super::overview::BLOCK, body);
    }
    out
}

pub(crate) fn rules_section(rows: &[ReportRow]) -> String {
    let mut s = String::from("## The paper's friction rules\n\n");
    for rule in [
        Rule::WallFavoursBig,
        Rule::EqualWallsBigRougher,
        Rule::EqualWallsBigNotRougher,
        Rule::WallFavoursSmall,
    ] {
        let members: Vec<&ReportRow> = rows
            .iter()
            .filter(|r| Rule::of(&r.run.preset) == rule)
            .collect();
        if members.is_empty() {
            continue;
        }
        let _ = writeln!(s, "- **{}**:", rule.text());
        for r in members {
            let p = &r.run.preset;
            let start = if segregated_start(p) {
                ", segregated start"
            } else {
                ""
            };
            let line = match &r.analysis {
                Some(a) => {
                    let judgement = match (rule.predicts_bands(), a.segregated) {
                        (p, s) if p == s => "rule holds".to_string(),
                        // Bands take time: absence in a run shorter than the paper's is
                        // not evidence against the rule.
                        (true, false) => format!(
                            "not confirmed: no bands yet (the paper ran {:.0} turns)",
                            p.config.turns
                        ),
                        (false, true) if segregated_start(p) => format!(
                            "not confirmed: not mixed yet (the paper ran {:.0} turns)",
                            p.config.turns
                        ),
                        _ => "rule violated".to_string(),
                    };
                    format!(
                        "{} ({}{}): {} after {} turns: {}",
                        p.id,
                        gammas(p),
                        start,
                        if a.segregated {
                            format!("{} bands", a.summary.final_count)
                        } else {
                            "no bands".into()
                        },
                        turns_text(a.last_turn),
                        judgement
                    )
                }
                None => format!("{} ({}{}): not run", p.id, gammas(p), start),
            };
            let _ = writeln!(s, "  - {line}");
        }
    }
    s.push('\n');
    s
}

pub(crate) fn gammas(p: &Preset) -> String {
    let c = &p.config;
    format!(
        "γ_bb {} γ_ss {} γ_bw {} γ_sw {}, b = {}",
        c.gamma_bb, c.gamma_ss, c.gamma_bw, c.gamma_sw, c.big
    )
}

pub(crate) fn hours_minutes(seconds: f64) -> String {
    if seconds < 60.0 {
        return format!("{seconds:.0} s");
    }
    let m = (seconds / 60.0).round() as u64;
    if m < 60 {
        return format!("{m} min");
    }
    format!("{}h{:02}", m / 60, m % 60)
}

/// Turns as a table shows them: whole turns for long runs, tenths for short ones.
pub(crate) fn turns_text(t: f64) -> String {
    if t >= 10.0 {
        format!("{t:.0}")
    } else {
        format!("{t:.1}")
    }
}
