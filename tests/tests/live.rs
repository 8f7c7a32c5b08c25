//! `granrot-sim --live` against real viewers: `tests/live/client.mjs`, the npm
//! `@foxglove/ws-protocol` client (the protocol library of Foxglove's app) decoding every
//! message with protobufjs from the schemas the server advertises. A viewer there from the
//! start gets every message the file has (grain counts, slice lengths, turns in order); one
//! that comes late still gets the run's description, the particles and the drum at once; one
//! that leaves, or stops reading, neither stops nor holds the run; and the file of a run with
//! `--live` is the file of the same run without it, checkpoints byte for byte.
//!
//! Needs Node and `npm ci --prefix tests/live` (.ci/run does both). Without them the tests
//! fail with the reason when `CI` or `GRANROT_REQUIRE_NODE` (.ci/run sets it) is set, and
//! otherwise say why they are skipped.

use granrot_e2e::{SMALL_DRUM, bin, root, run, same_run, scratch, text};
use schemas::reader::RunReader;
use schemas::topics;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Why the Node client cannot run here, if it cannot.
fn node_unavailable() -> Option<String> {
    match Command::new("node").arg("--version").output() {
        Ok(o) if o.status.success() => {}
        Ok(o) => return Some(format!("node --version failed: {}", o.status)),
        Err(e) => {
            return Some(format!(
                "node cannot be run ({e}); install Node 20 or later"
            ));
        }
    }
    let module = root().join("tests/live/node_modules/@foxglove/ws-protocol");
    if !module.exists() {
        return Some(format!(
            "{} is missing; run `npm ci --prefix tests/live`",
            module.display()
        ));
    }
    None
}

fn required() -> Option<&'static str> {
    ["CI", "GRANROT_REQUIRE_NODE"]
        .into_iter()
        .find(|k| std::env::var_os(k).is_some_and(|v| !v.is_empty() && v != "false" && v != "0"))
}

/// True when the test may go on; panics when Node is missing and `CI` or
/// `GRANROT_REQUIRE_NODE` is set.
fn need_node() -> bool {
    match node_unavailable() {
        None => true,
        Some(why) if required().is_some() => panic!(
            "{} is set but the live viewer cannot run: {why}",
            required().unwrap_or_default()
        ),
        Some(why) => {
            eprintln!("SKIPPED: the live-view test needs Node: {why}");
            false
        }
    }
}

/// A port nobody listens on now (the kernel's choice; free until the simulator takes it).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port()
}

/// The small drum with its progress shown: the live summary is on stderr.
fn drum(extra: &[&str]) -> Vec<String> {
    SMALL_DRUM
        .iter()
        .filter(|a| **a != "-q")
        .chain(extra)
        .map(|s| s.to_string())
        .collect()
}

fn spawn_sim(args: &[String]) -> Child {
    Command::new(bin("granrot-sim"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn granrot-sim")
}

fn spawn_client(port: u16, extra: &[&str]) -> Child {
    Command::new("node")
        .arg(root().join("tests/live/client.mjs"))
        .args([
            "--url",
            &format!("ws://127.0.0.1:{port}"),
            "--timeout",
            "60",
        ])
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn node")
}

/// Waits for `child` at most `within`, killing it past that (a hung process fails the test
/// instead of hanging it).
fn finish(mut child: Child, within: Duration, what: &str) -> Output {
    let start = Instant::now();
    while child.try_wait().expect("wait").is_none() {
        if start.elapsed() > within {
            let _ = child.kill();
            let o = child.wait_with_output().expect("output");
            panic!(
                "{what} did not end within {within:?}; stderr:\n{}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

fn err(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The client's JSON summary; its checks (grain counts, slice lengths, turn order) passed.
fn summary(o: &Output) -> Value {
    let v: Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!(
            "client printed no summary ({e}): {}{}",
            String::from_utf8_lossy(&o.stdout),
            err(o)
        )
    });
    assert!(o.status.success(), "client failed: {v:#}\n{}", err(o));
    assert_eq!(v["errors"], serde_json::json!([]), "{v:#}");
    v
}

fn count(v: &Value, topic: &str) -> u64 {
    v["topics"][topic]["count"].as_u64().unwrap_or(0)
}

/// The simulator's closing `live:` line.
fn live_line(o: &Output) -> String {
    err(o)
        .lines()
        .find(|l| l.starts_with("granrot-sim: live: "))
        .unwrap_or_else(|| panic!("no live summary in:\n{}", err(o)))
        .to_owned()
}

fn out(dir: &Path, name: &str) -> PathBuf {
    dir.join(name)
}

#[test]
fn a_viewer_from_the_start_gets_every_message_the_file_has() {
    if !need_node() {
        return;
    }
    let d = scratch("live-from-start");
    let (live_file, plain_file) = (out(&d, "live.mcap"), out(&d, "plain.mcap"));
    let common = [
        "--turns",
        "1.5",
        "--frame-every",
        "0.25",
        "--scene-every",
        "0.5",
        "--checkpoint-every",
        "0.5",
    ];
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    let mut args = drum(&common);
    args.extend(["--live", &addr, "--live-wait", "-o"].map(String::from));
    args.push(live_file.display().to_string());
    let sim = spawn_sim(&args);
    let client = spawn_client(port, &[]);
    let sim = finish(sim, Duration::from_secs(60), "granrot-sim --live");
    assert!(sim.status.success(), "{}", err(&sim));
    let v = summary(&finish(client, Duration::from_secs(30), "the client"));
    let line = live_line(&sim);
    assert!(line.contains("dropped (queue full) 0 ="), "{line}");
    assert!(line.contains("1 viewers (1 still connected"), "{line}");
    assert!(line.contains("lost by slow viewers 0 ["), "{line}");
    assert_eq!(v["reason"], "server closed", "{v:#}");
    // The npm client's own subprotocol name, answered as asked.
    assert_eq!(v["protocol"], "foxglove.websocket.v1", "{v:#}");
    assert!(
        line.contains("#1 foxglove.websocket.v1: lost 0 of"),
        "{line}"
    );

    let r = RunReader::open(&live_file).unwrap();
    assert!(r.is_complete());
    let n = r.metadata().n_particles;
    assert_eq!(v["n_particles"], n);
    assert_eq!(v["topics"][topics::POINT_CLOUD]["grains"], n);
    assert_eq!(v["slices"], 12);
    let mut served = LIVE_TOPICS.to_vec();
    served.sort();
    assert_eq!(v["advertised"], serde_json::json!(served));
    // Everything the file has but the checkpoints, message for message; the file repeats
    // the particles message beside each checkpoint (for recovery), a viewer needs it once.
    let counts = r.message_counts();
    assert!(counts[topics::PARTICLES] > 1, "{counts:?}");
    for (topic, &c) in counts {
        match topic.as_str() {
            topics::CHECKPOINT => {}
            topics::PARTICLES => assert_eq!(count(&v, topic), 1, "{topic}: {v:#}"),
            // How the view ended, written once the viewers have gone: one `live` record
            // and one `viewer` record.
            topics::EVENTS => assert_eq!(count(&v, topic) + 2, c, "{topic}: {v:#}"),
            _ => assert_eq!(count(&v, topic), c, "{topic}: {v:#}"),
        }
    }
    let ev: Vec<_> = r.events().map(|e| e.unwrap()).collect();
    let (end, viewer) = (&ev[ev.len() - 2], &ev[ev.len() - 1]);
    assert_eq!((end.kind.as_str(), end.lost), ("live", 0), "{ev:?}");
    assert_eq!(end.detail, line.trim_start_matches("granrot-sim: live: "));
    assert_eq!(viewer.kind, "viewer", "{ev:?}");
    assert_eq!((viewer.viewer, viewer.lost), (1, 0), "{ev:?}");
    assert!(viewer.sent > 0 && viewer.sent == end.sent, "{ev:?}");
    assert!(r.diagnostics().all(|d| d.unwrap().live_lost == 0));
    // Clouds on their own schedule, every 0.1 turn from turn 0 and the final state: the
    // slices' schedule here.
    assert_eq!(count(&v, topics::POINT_CLOUD), counts[topics::SLICES]);
    assert_eq!(count(&v, RUN), 1);
    let last = r.last_checkpoint().unwrap().unwrap();
    for t in [topics::SLICES, topics::DIAGNOSTICS, topics::FRAME] {
        assert_eq!(v["topics"][t]["first_turn"], 0.0);
        assert_eq!(v["topics"][t]["last_turn"], last.turn, "{t}");
    }
    // The viewer's clock is the file's: every time message the server sent is the log time
    // of a message in the file (the clouds' schedule is the slices' here), in order, from
    // the first step after 0 to the last message's.
    for c in ["time", "services", "parameters"] {
        assert!(
            v["capabilities"].as_array().unwrap().contains(&c.into()),
            "{v:#}"
        );
    }
    let file_times: std::collections::BTreeSet<u64> = counts
        .keys()
        .flat_map(|t| r.raw_messages(t, 0, u64::MAX).map(|m| m.unwrap().log_time))
        .collect();
    let times: Vec<u64> = v["times"]["all"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_u64().unwrap())
        .collect();
    assert!(times.len() > 5, "{v:#}");
    for t in &times {
        assert!(
            file_times.contains(t),
            "time {t} is no log time of the file"
        );
    }
    assert_eq!(times.last(), file_times.last(), "{v:#}");

    // The same run without --live writes the same file: every deterministic message, the
    // same topics and counts, the checkpoints byte for byte.
    let mut args = drum(&common);
    args.extend(["-q", "-o"].map(String::from));
    args.push(plain_file.display().to_string());
    let plain = finish(spawn_sim(&args), Duration::from_secs(60), "granrot-sim");
    assert!(plain.status.success(), "{}", err(&plain));
    same_run(&live_file, &plain_file).unwrap();
    let p = RunReader::open(&plain_file).unwrap();
    let mut live_counts = r.message_counts().clone();
    *live_counts.get_mut(topics::EVENTS).unwrap() -= 2;
    assert_eq!(&live_counts, p.message_counts());
    let raw = |r: &RunReader| -> Vec<Vec<u8>> {
        r.raw_messages(topics::CHECKPOINT, 0, u64::MAX)
            .map(|m| m.unwrap().data)
            .collect()
    };
    assert_eq!(raw(&r).len(), 3);
    assert_eq!(raw(&r), raw(&p));
}

/// The run's description, served live only.
const RUN: &str = "/granrot/run";

/// Every topic `--live` serves: the file's but the checkpoints, and the description.
const LIVE_TOPICS: [&str; 10] = [
    RUN,
    topics::PARTICLES,
    topics::FRAME,
    topics::SLICES,
    topics::DIAGNOSTICS,
    topics::SCENE,
    topics::POINT_CLOUD,
    topics::TF,
    topics::DRUM,
    topics::EVENTS,
];

#[test]
fn a_late_viewer_gets_the_run_particles_and_drum_at_once() {
    if !need_node() {
        return;
    }
    let d = scratch("live-late");
    let f = out(&d, "run.mcap");
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    // Long enough that the viewer arrives mid-run even when Node starts slowly (a cold
    // start on a loaded machine took over 2 s); /scene is written at the start only.
    let mut args = drum(&[
        "--turns",
        "24",
        "--scene-every",
        "100",
        "--live",
        &addr,
        "-o",
    ]);
    args.push(f.display().to_string());
    // Node starts first and connects when told: its start-up (seconds on a loaded machine)
    // does not decide whether it arrives before the run has ended. The run starts once
    // Node is up, and the viewer comes in a moment after (24 turns of this drum last over
    // a second on free cores).
    let go = out(&d, "go");
    let ready = out(&d, "ready");
    let client = spawn_client(
        port,
        &[
            "--connect-when",
            &go.display().to_string(),
            "--ready-file",
            &ready.display().to_string(),
        ],
    );
    let booted = Instant::now();
    while !ready.exists() {
        assert!(
            booted.elapsed() < Duration::from_secs(60),
            "Node did not start"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let sim = spawn_sim(&args);
    std::thread::sleep(Duration::from_millis(300));
    std::fs::write(&go, b"").unwrap();
    let sim = finish(sim, Duration::from_secs(120), "granrot-sim --live");
    assert!(sim.status.success(), "{}", err(&sim));
    let v = summary(&finish(client, Duration::from_secs(30), "the client"));
    assert_eq!(v["reason"], "server closed", "{v:#}");
    let r = RunReader::open(&f).unwrap();
    assert!(r.is_complete());
    // Sent on subscription: the description, the particles, the scene of turn 0.
    assert_eq!(count(&v, RUN), 1, "{v:#}");
    assert_eq!(count(&v, topics::PARTICLES), 1, "{v:#}");
    assert_eq!(count(&v, topics::SCENE), 1, "{v:#}");
    assert_eq!(r.message_counts()[topics::SCENE], 1);
    assert_eq!(v["n_particles"], r.metadata().n_particles);
    // It came in mid-run and saw the rest to the end.
    let clouds = &v["topics"][topics::POINT_CLOUD];
    let end = r.last_checkpoint().unwrap().unwrap().time;
    assert!(clouds["first_time"].as_f64().unwrap() > 0.0, "{v:#}");
    assert!(
        (clouds["last_time"].as_f64().unwrap() - end).abs() < 1e-6,
        "{v:#}"
    );
    assert!(count(&v, topics::SLICES) < r.message_counts()[topics::SLICES]);
}

#[test]
fn a_viewer_that_leaves_or_stops_reading_neither_stops_nor_holds_the_run() {
    if !need_node() {
        return;
    }
    let d = scratch("live-leave");
    let f = out(&d, "run.mcap");
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    // Clouds every ~5 steps, so that a viewer that stops reading fills its socket and
    // the server's backlog for it; 10 turns (about a second on free cores) leave the next
    // viewer time to connect.
    let mut args = drum(&[
        "--turns",
        "10",
        "--live",
        &addr,
        "--live-every",
        "0.002",
        "--live-wait",
        "-o",
    ]);
    args.push(f.display().to_string());
    let sim = spawn_sim(&args);
    let leaver = spawn_client(port, &["--leave-after", "3"]);
    let stuck = spawn_client(port, &["--stall", "600", "--topics", "/particles"]);
    // The next viewer's Node starts now and connects once told to: a 3-turn run of this
    // drum takes well under a second when the cores are free, less than Node's start-up.
    let go = d.join("next-may-connect");
    let next = spawn_client(
        port,
        &[
            "--topics",
            "/granrot/run,/particles",
            "--connect-when",
            &go.display().to_string(),
        ],
    );
    let left = summary(&finish(
        leaver,
        Duration::from_secs(30),
        "the leaving client",
    ));
    assert_eq!(left["reason"], "left");
    assert_eq!(count(&left, topics::POINT_CLOUD), 3);
    // A viewer that comes after one has left is served as well.
    std::fs::write(&go, b"").unwrap();
    let sim = finish(sim, Duration::from_secs(60), "granrot-sim --live");
    assert!(sim.status.success(), "{}", err(&sim));
    let line = live_line(&sim);
    // The stuck viewer is still connected at the end; the run ended all the same, its
    // server stopped and the process exited.
    assert!(line.contains("3 viewers"), "{line}");
    assert!(line.contains("still connected"), "{line}");
    let next = summary(&finish(next, Duration::from_secs(30), "the next client"));
    assert_eq!(next["reason"], "server closed", "{next:#}");
    assert!(count(&next, topics::POINT_CLOUD) > 0, "{next:#}");
    let mut stuck = stuck;
    let _ = stuck.kill();
    let _ = stuck.wait();
    let r = RunReader::open(&f).unwrap();
    assert!(r.is_complete());
    assert_eq!(r.metadata().n_particles, next["n_particles"]);
}

#[test]
fn both_names_of_the_protocol_connect_subscribe_and_decode() {
    if !need_node() {
        return;
    }
    let d = scratch("live-names");
    let f = out(&d, "run.mcap");
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    let mut args = drum(&["--turns", "3", "--live", &addr, "--live-wait", "-o"]);
    args.push(f.display().to_string());
    // The SDK's and Foxglove app's name, the npm client's and Lichtblick's, and both.
    let names = [
        "foxglove.sdk.v1",
        "foxglove.websocket.v1",
        "foxglove.websocket.v1,foxglove.sdk.v1",
    ];
    // The three Nodes start first and connect together when told: the run waits for the
    // first viewer only, and on free cores lasts less than a Node's start-up.
    let go = out(&d, "go");
    let go = go.display().to_string();
    let clients: Vec<Child> = names
        .iter()
        .map(|n| spawn_client(port, &["--protocol", n, "--connect-when", &go]))
        .collect();
    let sim = spawn_sim(&args);
    std::thread::sleep(Duration::from_millis(1500));
    std::fs::write(&go, b"").unwrap();
    let sim = finish(sim, Duration::from_secs(60), "granrot-sim --live");
    assert!(sim.status.success(), "{}", err(&sim));
    for (c, name) in clients.into_iter().zip(names) {
        let v = summary(&finish(c, Duration::from_secs(30), name));
        assert_eq!(v["reason"], "server closed", "{name}: {v:#}");
        let answered = if name.contains("sdk") {
            "foxglove.sdk.v1"
        } else {
            "foxglove.websocket.v1"
        };
        assert_eq!(v["protocol"], answered, "{name}: {v:#}");
        assert_eq!(v["advertised"].as_array().unwrap().len(), LIVE_TOPICS.len());
        assert_eq!(count(&v, RUN), 1, "{name}: {v:#}");
        assert!(count(&v, topics::POINT_CLOUD) > 0, "{name}: {v:#}");
    }
    assert!(live_line(&sim).contains("3 viewers"), "{}", live_line(&sim));
}

#[test]
fn a_stalled_viewer_is_told_what_it_lost_and_the_closing_line_counts_it() {
    if !need_node() {
        return;
    }
    let d = scratch("live-stall");
    let f = out(&d, "run.mcap");
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    // A cloud every step: in its 1 s stall the viewer that stopped reading falls behind by
    // more than the kernel's buffers and the relay's window hold (some 500 clouds, 1 MB);
    // 6 turns outlast the stall, so that it reads on to the end and is not cut off.
    let mut args = drum(&[
        "--turns",
        "6",
        "--live",
        &addr,
        "--live-every",
        "0.0004",
        "--live-wait",
        "-o",
    ]);
    args.push(f.display().to_string());
    let sim = spawn_sim(&args);
    let stalled = spawn_client(port, &["--stall", "1", "--topics", "/particles"]);
    let sim = finish(sim, Duration::from_secs(60), "granrot-sim --live");
    assert!(sim.status.success(), "{}", err(&sim));
    let v = summary(&finish(
        stalled,
        Duration::from_secs(30),
        "the stalled client",
    ));
    assert_eq!(v["reason"], "server closed", "{v:#}");
    let line = live_line(&sim);
    let lost = |s: &str, pat: &str| -> u64 {
        let at = s.find(pat).unwrap_or_else(|| panic!("no {pat:?} in {s}")) + pat.len();
        s[at..]
            .split(|c: char| !c.is_ascii_digit())
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    let n = lost(&line, "#1 foxglove.websocket.v1: lost ");
    let sent = lost(&line, &format!("lost {n} of "));
    assert!(n > 0, "{line}");
    assert_eq!(lost(&line, "lost by slow viewers "), n, "{line}");
    // What it received and what it lost are what was sent to it.
    assert_eq!(count(&v, topics::POINT_CLOUD) + n, sent, "{line}\n{v:#}");
    // It was told, as a warning, with the count the closing line has.
    let st = v["statuses"].as_array().unwrap();
    let last = st
        .iter()
        .rfind(|s| s["id"] == "granrot.drops")
        .unwrap_or_else(|| panic!("no drops status: {v:#}"));
    assert_eq!(last["level"], 1, "{v:#}");
    let msg = last["message"].as_str().unwrap();
    assert_eq!(lost(msg, "this viewer lost "), n, "{msg}");
    // The engine's own queue may drop too (a cloud every step outruns the encoder when the
    // engine has the cores to itself); the closing line counts those apart.
    assert!(line.contains("dropped (queue full) "), "{line}");
    // The file counts the same: its closing `live` and `viewer` records, and, as they went,
    // the diagnostics (the last of them, at the final step, after the stall).
    let r = RunReader::open(&f).unwrap();
    let ev: Vec<_> = r.events().map(|e| e.unwrap()).collect();
    let end = ev.iter().find(|e| e.kind == "live").expect("a live event");
    assert_eq!((end.lost, end.sent), (n, sent), "{ev:?}");
    assert_eq!(
        end.queue_dropped,
        lost(&line, "dropped (queue full) "),
        "{line}"
    );
    assert_eq!(end.detail, line.trim_start_matches("granrot-sim: live: "));
    let viewer = ev
        .iter()
        .find(|e| e.kind == "viewer")
        .expect("a viewer event");
    assert_eq!(
        (viewer.viewer, viewer.lost, viewer.sent),
        (1, n, sent),
        "{ev:?}"
    );
    let diags: Vec<u64> = r.diagnostics().map(|d| d.unwrap().live_lost).collect();
    assert!(diags.windows(2).all(|w| w[0] <= w[1]), "{diags:?}");
    let last = *diags.last().unwrap();
    assert!(last > 0 && last <= n, "{diags:?} (lost {n})");
    // granrot-info says so.
    let info = text(&run("granrot-info", &[f.to_str().unwrap()]));
    let want = format!("1 viewers, lost by slow viewers {n} of {sent} sent");
    assert!(info.contains(&want), "{want:?} not in\n{info}");
    assert!(info.contains("  viewer    #1 "), "{info}");
}

#[test]
fn a_viewer_reads_the_parameters_pauses_steps_checkpoints_and_stops_the_run() {
    use prost::Message;
    if !need_node() {
        return;
    }
    let d = scratch("live-services");
    let f = out(&d, "run.mcap");
    let layout = out(&d, "live-layout.json");
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    let mut args = drum(&["--turns", "30", "--live", &addr, "--live-wait", "--layout"]);
    args.push(layout.display().to_string());
    args.push("-o".into());
    args.push(f.display().to_string());
    let sim = spawn_sim(&args);
    let client = spawn_client(
        port,
        &["--params", "--call", "pause,step:50,checkpoint,resume,stop"],
    );
    let sim = finish(sim, Duration::from_secs(90), "granrot-sim --live");
    // Stopped from the viewer as by SIGINT: a complete file and exit status 130.
    assert_eq!(sim.status.code(), Some(130), "{}", err(&sim));
    let v = summary(&finish(client, Duration::from_secs(30), "the client"));
    let r = RunReader::open(&f).unwrap();
    assert!(r.is_complete());
    let services = [
        "/granrot/checkpoint",
        "/granrot/pause",
        "/granrot/resume",
        "/granrot/step",
        "/granrot/stop",
    ];
    assert_eq!(v["services"], serde_json::json!(services), "{v:#}");
    let answers = v["answers"].as_array().unwrap();
    let accepted: Vec<&str> = answers
        .iter()
        .map(|a| a["accepted"].as_str().unwrap_or(""))
        .collect();
    assert_eq!(
        accepted,
        ["pause", "step(50)", "checkpoint", "resume", "stop"],
        "{v:#}"
    );
    // The parameters: the file's, read-only.
    let m = r.metadata();
    assert_eq!(v["params"]["omega"], m.omega, "{v:#}");
    assert_eq!(v["params"]["dt"], m.dt, "{v:#}");
    assert_eq!(v["params"]["name"], m.name.as_str(), "{v:#}");
    assert!(v["params"]["gamma_bb"].is_number(), "{v:#}");
    assert_eq!(v["params_after_set"]["omega"], m.omega, "{v:#}");
    assert!(
        v["statuses"]
            .as_array()
            .unwrap()
            .iter()
            .any(|s| s["message"].as_str().unwrap().contains("read-only")),
        "{v:#}"
    );
    // Every call is in the file, at the step it took effect; the 50 steps were taken while
    // paused and the checkpoint written where they ended.
    let events: Vec<schemas::pb::Event> = r
        .raw_messages(topics::EVENTS, 0, u64::MAX)
        .map(|m| schemas::pb::Event::decode(&m.unwrap().data[..]).unwrap())
        .collect();
    let kinds: Vec<&str> = events.iter().map(|e| e.kind.as_str()).collect();
    // ... and then how the view ended (its one viewer lost nothing).
    assert_eq!(
        kinds,
        [
            "pause",
            "step",
            "checkpoint",
            "resume",
            "stop",
            "live",
            "viewer"
        ],
        "{events:?}"
    );
    assert_eq!((events[5].lost, events[6].viewer), (0, 1), "{events:?}");
    let paused_at = events[0].step;
    assert_eq!(events[1].step, paused_at);
    assert_eq!(events[2].step, paused_at + 50, "{events:?}");
    let checkpoints: Vec<u64> = r
        .raw_messages(topics::CHECKPOINT, 0, u64::MAX)
        .map(|m| {
            schemas::pb::Checkpoint::decode(&m.unwrap().data[..])
                .unwrap()
                .step
        })
        .collect();
    assert!(checkpoints.contains(&(paused_at + 50)), "{checkpoints:?}");
    assert_eq!(checkpoints.last(), Some(&events[4].step));
    // The viewer saw them too.
    assert_eq!(count(&v, topics::EVENTS), 5, "{v:#}");
    // The live layout names only served topics, the drum among them.
    let l: Value = serde_json::from_str(&std::fs::read_to_string(&layout).unwrap()).unwrap();
    let view = l["configById"]["3D!granrot"]["topics"].as_object().unwrap();
    for t in view.keys() {
        assert!(LIVE_TOPICS.contains(&t.as_str()), "{t}");
    }
    assert_eq!(view[topics::DRUM]["visible"], true);
    assert_eq!(view[topics::POINT_CLOUD]["visible"], true);
}

#[test]
fn a_taken_address_is_refused_in_one_line_before_anything_is_written() {
    let d = scratch("live-taken");
    let f = out(&d, "run.mcap");
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let mut args = drum(&["--turns", "0.1", "--live", &addr, "-o"]);
    args.push(f.display().to_string());
    let o = finish(spawn_sim(&args), Duration::from_secs(60), "granrot-sim");
    assert_eq!(o.status.code(), Some(2), "{}", err(&o));
    let line = err(&o)
        .lines()
        .find(|l| l.contains("error"))
        .unwrap()
        .to_owned();
    assert!(line.contains(&addr) && line.contains("in use"), "{line}");
    assert!(!f.exists(), "a refused run left {}", f.display());
    let o = finish(
        spawn_sim(&drum(&["--live", "nowhere"])),
        Duration::from_secs(30),
        "granrot-sim",
    );
    assert_eq!(o.status.code(), Some(2), "{}", err(&o));
    assert!(err(&o).contains("HOST:PORT"), "{}", err(&o));
}
