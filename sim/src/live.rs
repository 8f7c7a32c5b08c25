//! The live view (`granrot-sim --live`): serves a running simulation over the Foxglove
//! WebSocket protocol through the `foxglove` crate's server, so that Foxglove's app (or any
//! client of the protocol) watches the grains, the slices and the diagnostics while the run
//! goes on.
//!
//! **Topics.** Those of the file, with its schemas (`schemas/FORMAT.md`): `/granrot/particles`,
//! `/granrot/frame`, `/granrot/slices`, `/granrot/diagnostics` and `/scene` on the file's
//! schedule, `/particles` point clouds every [`LiveOptions::every`] turns (a schedule of its
//! own: a viewer wants the grains more often than a file keeps them), and `/granrot/run`, JSON
//! with the `granrot.run` metadata and the `run.toml` text. `/granrot/checkpoint` is not
//! served (full f64 state for restarts, of no use to a viewer). The protocol has no latched
//! messages, so `/granrot/run`, `/granrot/particles` and the latest `/scene` are kept and
//! sent to each viewer when it subscribes: a viewer that connects late has the run's
//! description and the drum at once.
//!
//! **Never blocking the engine.** The engine thread ([`Feed`], an [`Observer`]) does only
//! this per message: when some viewer subscribes to the topic, it copies what the message
//! needs (the positions, 24 B per grain, or the small slices and diagnostics messages) and
//! offers it to a bounded queue of [`QUEUE`] messages without waiting; when the queue is
//! full the message is dropped and counted ([`LiveReport::dropped`]). With no viewer it
//! does nothing at all. A publisher thread encodes (point clouds, frame codec, scenes) and
//! hands each message to the server; in front of it the [`relay`] queues up to
//! [`relay::WINDOW`] data messages per viewer, drops a slow viewer's oldest, counts what each
//! viewer lost and tells it so (status messages); server and relay run on a runtime of one
//! worker thread. The file counts the losses too: every diagnostics record holds those so
//! far ([`Losses`]), and the run ends with one `live` event and one `viewer` event per
//! viewer on `/granrot/events` ([`LiveReport::events`]), the closing line's counts.
//!
//! **Any viewer.** The relay answers both names of the protocol, `foxglove.sdk.v1` (the
//! Foxglove SDK's, the app's) and `foxglove.websocket.v1` (the npm client's default,
//! Lichtblick's): see [`relay`].
//!
//! **Time.** The server advertises the `time` capability and, after each message whose log
//! time moves the clock on, sends that log time: the run's simulated time, the same clock
//! as the file's playback.
//! So a viewer that is slow, leaves or never reads costs the engine nothing but that one
//! copy; what the two extra threads take from a machine's cores is measured in
//! `docs/PERFORMANCE.md`. [`LiveServer::finish`] ends the view within twice [`STOP_WAIT`] also
//! with viewers still connected (one that never reads is cut off), and not before each
//! viewer has the run's last message (the relay's end mark).
//!
//! Recording is untouched: the file is written by its own observer, and the live schedule
//! only splits the stepping into more calls, on which no trajectory depends.

mod feed;
pub mod relay;
#[cfg(test)]
mod tests;

pub use feed::Feed;
use feed::{Encoder, Item, publish};

use crate::error::SimError;
use crate::record;
use crate::run::{Control, Request};
use foxglove::messages as fg;
use foxglove::websocket::service::{Service, ServiceSchema};
use foxglove::websocket::{
    AnyClient, Capability, ChannelView, Client, GetParametersResponder, Parameter,
    ParameterHandler, ServerListener, SetParametersResponder,
};
use foxglove::{
    Context, Encode, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle,
};
use model::Engine;
use model::Real;
use prost::Message;
use schemas::{RunMetadata, descriptor, pb, topics};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{SyncSender, sync_channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Where `--live` without an address serves: this machine only.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";
/// Messages the engine thread may have waiting for the publisher; more are dropped.
pub const QUEUE: usize = 32;
/// Messages the server keeps per viewer before it drops that viewer's oldest (the SDK's
/// default is 1,024; a point cloud of a 250,000-grain drum is 3 MB, so fewer).
pub const BACKLOG: usize = 64;
/// How long [`LiveServer::finish`] waits for the server's connections to close.
pub const STOP_WAIT: Duration = Duration::from_secs(2);
/// Topic of the run's description: JSON `{"metadata": {...}, "run_toml": "..."}`.
pub const RUN_TOPIC: &str = "/granrot/run";
/// A viewer subscribes to its topics one message at a time; `--live-wait` starts the run
/// once this long has passed without a new subscription.
const SETTLE: Duration = Duration::from_millis(300);

/// The served topics, in [`TOPICS`] order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Topic {
    Run,
    Particles,
    Frame,
    Slices,
    Diagnostics,
    Scene,
    Cloud,
    Tf,
    Drum,
    Events,
}

/// Every served topic's name, indexed by [`Topic`].
pub const TOPICS: [&str; 10] = [
    RUN_TOPIC,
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

/// The Foxglove layout for watching a run of `cfg` with `n` grains live
/// (`granrot-sim --live --layout FILE`): [`schemas::layout`] with the served topics.
pub fn layout_text(cfg: &model::RunConfig, n: usize) -> Result<String, SimError> {
    schemas::layout::layout_text(&record::metadata(cfg, n), &TOPICS).map_err(live_error)
}

/// Parses `--live`'s HOST:PORT (`127.0.0.1:8765`, `[::1]:8765`, `localhost:8765`;
/// port 0 picks a free one).
pub fn parse_addr(s: &str) -> Result<SocketAddr, String> {
    use std::net::ToSocketAddrs;
    let bad = |why: String| format!("{s:?} is not HOST:PORT ({why}); e.g. {DEFAULT_ADDR}");
    if let Ok(a) = s.parse() {
        return Ok(a);
    }
    let mut found = s.to_socket_addrs().map_err(|e| bad(e.to_string()))?;
    found.next().ok_or_else(|| bad("no address".into()))
}

/// What serving on `addr` exposes, for people: nothing beyond this machine for a loopback
/// address; else a warning that anyone who reaches it watches the run.
pub fn exposure(addr: SocketAddr) -> Option<String> {
    (!addr.ip().is_loopback()).then(|| {
        format!(
            "{addr} is reachable from other machines: anyone who can connect to it can watch this run (no password, no encryption); use 127.0.0.1 and an SSH tunnel to watch from elsewhere"
        )
    })
}

/// How the live view is served.
#[derive(Clone, Debug)]
pub struct LiveOptions {
    /// Address to listen on (port 0: any free port, see [`LiveServer::addr`]).
    pub addr: SocketAddr,
    /// Turns between `/particles` point clouds.
    pub every: f64,
}

/// Messages per topic, in [`TOPICS`] order.
pub type Counts = [u64; TOPICS.len()];

/// One viewer's part of the [`LiveReport`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ViewerReport {
    /// 1, 2, ... in the order the viewers connected.
    pub number: u64,
    /// [`relay::Viewer::line`]: "#1 foxglove.websocket.v1: lost 3698 of 4023".
    pub line: String,
    /// Data messages sent to it, and lost by it.
    pub sent: u64,
    pub lost: u64,
}

/// The data messages slow viewers have lost so far, all together, for the diagnostics
/// records (`live_lost`); see [`LiveServer::losses`].
#[derive(Clone, Debug)]
pub struct Losses(Arc<relay::Viewers>);

impl Losses {
    /// Lost so far.
    pub fn total(&self) -> u64 {
        self.0.lost()
    }
}

/// What the live view did, for the closing summary.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LiveReport {
    /// Messages handed to the server, per topic (sent to every subscribed viewer).
    pub published: Counts,
    /// Messages dropped because the engine's queue was full, per topic.
    pub dropped: Counts,
    /// Viewers that connected during the run.
    pub viewers: u64,
    /// Each viewer's subprotocol and the data messages it lost of those sent to it, in the
    /// order they connected.
    pub per_viewer: Vec<ViewerReport>,
    /// Data messages lost by all viewers together (each counted for the viewer it was for).
    pub viewer_dropped: u64,
    /// Viewers still connected at the end.
    pub connected_at_end: usize,
    /// Whether every connection closed within [`STOP_WAIT`] (else they were cut off).
    pub closed_cleanly: bool,
}

impl LiveReport {
    /// One line for people: viewers, messages published and dropped per topic.
    pub fn summary(&self) -> String {
        let list = |c: &Counts| {
            let parts: Vec<String> = TOPICS
                .iter()
                .zip(c)
                .filter(|(_, n)| **n > 0)
                .map(|(t, n)| format!("{n} {t}"))
                .collect();
            if parts.is_empty() {
                "none".to_string()
            } else {
                parts.join(", ")
            }
        };
        let per_viewer = if self.per_viewer.is_empty() {
            String::new()
        } else {
            let lines: Vec<&str> = self.per_viewer.iter().map(|v| v.line.as_str()).collect();
            format!(" [{}]", lines.join("; "))
        };
        format!(
            "{} viewers ({} still connected at the end{}); published {}; dropped (queue full) {} = {}; lost by slow viewers {}{per_viewer}",
            self.viewers,
            self.connected_at_end,
            if self.closed_cleanly { "" } else { ", cut off" },
            list(&self.published),
            self.dropped.iter().sum::<u64>(),
            list(&self.dropped),
            self.viewer_dropped,
        )
    }

    /// The `/granrot/events` records of how the view ended, at the engine's final step: one
    /// of kind `live` (detail: [`LiveReport::summary`]; `sent`, `lost` by slow viewers and
    /// `queue_dropped` over all viewers), then one of kind `viewer` per viewer (its number,
    /// `sent`, `lost`; detail: its part of the summary).
    pub fn events<R: Real>(&self, e: &Engine<R>) -> Vec<pb::Event> {
        let mut all = vec![pb::Event {
            sent: self.per_viewer.iter().map(|v| v.sent).sum(),
            lost: self.viewer_dropped,
            queue_dropped: self.dropped.iter().sum(),
            ..record::event_message(e, "live", &self.summary())
        }];
        all.extend(self.per_viewer.iter().map(|v| pb::Event {
            viewer: v.number,
            sent: v.sent,
            lost: v.lost,
            ..record::event_message(e, "viewer", &v.line)
        }));
        all
    }
}

/// A kept message: its log time and bytes.
type Latched = (u64, Arc<[u8]>);

/// What the engine thread, the publisher and the server's listener share.
struct Shared {
    channels: Vec<Arc<RawChannel>>,
    /// The last message of each latched topic (log time, bytes), for late viewers.
    latched: Mutex<Vec<Option<Latched>>>,
    start: Instant,
    subscriptions: AtomicU64,
    /// Milliseconds from `start` to the latest subscription.
    last_subscription_ms: AtomicU64,
    /// The server, for the publisher's time messages (taken out when the view ends).
    server: Mutex<Option<WebSocketServerHandle>>,
}

impl Shared {
    fn wanted(&self, t: Topic) -> bool {
        self.channels[t as usize].has_sinks()
    }

    /// Tells every viewer the simulated time `log_time` (ns): the time capability.
    fn broadcast_time(&self, log_time: u64) {
        if let Ok(s) = self.server.lock()
            && let Some(h) = s.as_ref()
        {
            h.broadcast_time(log_time);
        }
    }

    fn latch(&self, t: Topic, log_time: u64, bytes: Arc<[u8]>) {
        if let Ok(mut l) = self.latched.lock() {
            l[t as usize] = Some((log_time, bytes));
        }
    }
}

fn at(log_time: u64) -> PartialMetadata {
    PartialMetadata {
        log_time: Some(log_time),
    }
}

struct Listener(Arc<Shared>);

impl ServerListener for Listener {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        let s = &self.0;
        s.subscriptions.fetch_add(1, Ordering::Relaxed);
        s.last_subscription_ms
            .store(s.start.elapsed().as_millis() as u64, Ordering::Relaxed);
        let Some(k) = s.channels.iter().position(|c| c.id() == channel.id()) else {
            return;
        };
        // Clone out of the lock: logging takes the client's own locks.
        let latched = s.latched.lock().ok().and_then(|l| l[k].clone());
        if let Some((t, bytes)) = latched {
            s.channels[k].log_with_meta_to_sink(&bytes, at(t), client.sink_id());
        }
    }
}

/// The run's parameters, read-only (`parameters` capability): the `granrot.run` metadata,
/// numbers as float64, the rest as strings. Physics does not change mid-run, so that the
/// file stays reproducible; a viewer that sets one is told so and gets the value back.
struct Params(Vec<Parameter>);

impl Params {
    fn of(meta: &RunMetadata) -> Result<Params, SimError> {
        let map = meta.to_map().map_err(live_error)?;
        Ok(Params(
            map.into_iter()
                .map(|(k, v)| match v.parse::<f64>() {
                    Ok(x) if !v.is_empty() && k != "seed" && k != "name" => {
                        Parameter::float64(k, x)
                    }
                    _ => Parameter::string(k, v),
                })
                .collect(),
        ))
    }

    fn named(&self, names: &[String]) -> Vec<Parameter> {
        self.0
            .iter()
            .filter(|p| names.is_empty() || names.contains(&p.name))
            .cloned()
            .collect()
    }
}

impl ParameterHandler for Params {
    fn get(
        &self,
        _client: AnyClient,
        names: Vec<String>,
        _request_id: Option<String>,
        responder: GetParametersResponder,
    ) {
        responder.respond(self.named(&names));
    }

    fn set(
        &self,
        client: AnyClient,
        parameters: Vec<Parameter>,
        _request_id: Option<String>,
        responder: SetParametersResponder,
    ) {
        client.send_warning(
            "granrot-sim: the run's parameters are read-only (physics does not change mid-run, so that the file stays reproducible)",
        );
        let names: Vec<String> = parameters.into_iter().map(|p| p.name).collect();
        responder.respond(self.named(&names));
    }
}

/// Names of the services, in the order they are advertised.
pub const SERVICES: [&str; 5] = [
    "/granrot/pause",
    "/granrot/resume",
    "/granrot/step",
    "/granrot/checkpoint",
    "/granrot/stop",
];

/// The services that steer the run through `control`: each answers JSON
/// `{"accepted": ..., "paused": ..., "step": ...}` at once, and the run loop carries the
/// request out at its next step boundary (recording it on `/granrot/events`). `step` takes
/// `{"steps": N}` (default 1) and works only while paused.
fn services(control: &Arc<Control>) -> Vec<Service> {
    let json = |name: &str, request: &str| {
        ServiceSchema::new(name)
            .with_request(
                "json",
                Schema::new(
                    format!("{name}.Request"),
                    "jsonschema",
                    request.as_bytes().to_vec(),
                ),
            )
            .with_response(
            "json",
            Schema::new(
                format!("{name}.Response"),
                "jsonschema",
                br#"{"type":"object","properties":{"accepted":{"type":"string"},"paused":{"type":"boolean"},"step":{"type":"integer"}}}"#.to_vec(),
            ),
        )
    };
    SERVICES
        .iter()
        .map(|&name| {
            let control = Arc::clone(control);
            // Every service has a request schema, also those that take nothing: Lichtblick
            // (1.28) refuses to list a service without one.
            let schema = json(
                name,
                if name == "/granrot/step" {
                    r#"{"type":"object","properties":{"steps":{"type":"integer","minimum":1}}}"#
                } else {
                    r#"{"type":"object","properties":{}}"#
                },
            );
            Service::builder(name, schema).handler_fn(move |req| -> Result<Vec<u8>, String> {
                let who = format!("client {}", u32::from(req.client_id()));
                let r = match name {
                    "/granrot/pause" => Request::Pause,
                    "/granrot/resume" => Request::Resume,
                    "/granrot/checkpoint" => Request::Checkpoint,
                    "/granrot/stop" => Request::Stop,
                    _ => {
                        let body: serde_json::Value = if req.payload().is_empty() {
                            serde_json::json!({})
                        } else {
                            serde_json::from_slice(req.payload()).map_err(|e| {
                                format!(
                                    "{name}: the request is not JSON ({e}); send {{\"steps\": N}}"
                                )
                            })?
                        };
                        let n = body.get("steps").map_or(Some(1), serde_json::Value::as_u64);
                        match n {
                            Some(n) if n > 0 => Request::Step(n),
                            _ => {
                                return Err(format!(
                                    "{name}: \"steps\" must be a positive integer"
                                ));
                            }
                        }
                    }
                };
                let accepted = format!("{r:?}").to_lowercase();
                control.request(r, &who);
                let (paused, step) = control.state();
                Ok(
                    serde_json::json!({ "accepted": accepted, "paused": paused, "step": step })
                        .to_string()
                        .into_bytes(),
                )
            })
        })
        .collect()
}

/// The running server, its runtime and the publisher thread.
pub struct LiveServer {
    runtime: tokio::runtime::Runtime,
    shared: Arc<Shared>,
    publisher: JoinHandle<Counts>,
    addr: SocketAddr,
    viewers: Arc<relay::Viewers>,
    control: Arc<Control>,
    feed: Option<(SyncSender<Item>, f64)>,
    /// The server and the channels hold the context weakly; it lives as long as this.
    _context: Arc<Context>,
}

fn live_error(what: impl std::fmt::Display) -> SimError {
    SimError::Live(what.to_string())
}

impl LiveServer {
    /// Starts serving the run described by `meta` and `run_toml`, whose particles have
    /// `species` and `diameters` (id order). A taken address is an error naming it.
    pub fn start(
        options: &LiveOptions,
        meta: &RunMetadata,
        run_toml: &str,
        species: &[u8],
        diameters: &[f64],
    ) -> Result<LiveServer, SimError> {
        let ctx = Context::new();
        let granrot = |name: &'static str| {
            Some(Schema::new(
                name,
                topics::ENCODING,
                descriptor::FILE_DESCRIPTOR_SET,
            ))
        };
        let run_schema = Schema::new(
            "granrot.Run",
            "jsonschema",
            br#"{"type":"object","properties":{"metadata":{"type":"object","additionalProperties":{"type":"string"}},"run_toml":{"type":"string"}}}"#.as_slice(),
        );
        let specs: [(Option<Schema>, &str); TOPICS.len()] = [
            (Some(run_schema), "json"),
            (granrot(descriptor::PARTICLES), topics::ENCODING),
            (granrot(descriptor::PARTICLE_FRAME), topics::ENCODING),
            (granrot(descriptor::SLICE_CONCENTRATIONS), topics::ENCODING),
            (granrot(descriptor::DIAGNOSTICS), topics::ENCODING),
            (<fg::SceneUpdate as Encode>::get_schema(), topics::ENCODING),
            (<fg::PointCloud as Encode>::get_schema(), topics::ENCODING),
            (
                <fg::FrameTransforms as Encode>::get_schema(),
                topics::ENCODING,
            ),
            (<fg::SceneUpdate as Encode>::get_schema(), topics::ENCODING),
            (granrot(descriptor::EVENT), topics::ENCODING),
        ];
        let channels = specs
            .into_iter()
            .zip(TOPICS)
            .map(|((schema, encoding), topic)| {
                ctx.channel_builder(topic)
                    .message_encoding(encoding)
                    .schema(schema)
                    .build_raw()
                    .map_err(live_error)
            })
            .collect::<Result<Vec<_>, _>>()?;
        let map = meta.to_map().map_err(live_error)?;
        let run = serde_json::json!({ "metadata": map, "run_toml": run_toml });
        let particles = pb::Particles {
            species: species.iter().map(|&s| u32::from(s)).collect(),
            diameters: diameters.to_vec(),
        };
        let mut latched = vec![None; TOPICS.len()];
        latched[Topic::Run as usize] = Some((0, run.to_string().into_bytes().into()));
        latched[Topic::Particles as usize] =
            Some((schemas::time_to_ns(0.0), particles.encode_to_vec().into()));
        latched[Topic::Drum as usize] = Some((
            schemas::time_to_ns(0.0),
            schemas::drum::outline(0.0, meta).encode_to_vec().into(),
        ));
        let shared = Arc::new(Shared {
            channels,
            latched: Mutex::new(latched),
            start: Instant::now(),
            subscriptions: AtomicU64::new(0),
            last_subscription_ms: AtomicU64::new(0),
            server: Mutex::new(None),
        });
        // One worker: the server only moves bytes, and the engine's threads want the cores.
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("granrot-live")
            .enable_all()
            .build()
            .map_err(live_error)?;
        // The relay takes the address asked for (both names of the protocol, drops counted
        // per viewer: `relay`); the crate's server listens on a loopback port of its own.
        let taken = |why: String| {
            live_error(format!(
                "cannot serve on {}: {why}; pass a free address, e.g. --live 127.0.0.1:0 for any free port",
                options.addr
            ))
        };
        let control = Arc::new(Control::default());
        let front = {
            let _in = runtime.enter();
            relay::bind(options.addr).map_err(|e| taken(e.to_string()))?
        };
        let addr = front.local_addr().map_err(|e| taken(e.to_string()))?;
        let server = WebSocketServer::new()
            .name(format!("granrot-sim {}", meta.name))
            .bind("127.0.0.1", 0)
            .context(&ctx)
            .listener(Arc::new(Listener(Arc::clone(&shared))))
            .capabilities([Capability::Time, Capability::Services])
            .parameter_handler(Arc::new(Params::of(meta)?))
            .services(services(&control))
            // Service requests and answers are JSON; a viewer that finds no encoding it
            // knows in the server's list disables service calls (Lichtblick 1.28 does).
            .supported_encodings(["json"])
            .message_backlog_size(BACKLOG);
        let handle = runtime.block_on(server.start()).map_err(|e| {
            taken(match e {
                foxglove::FoxgloveError::Bind(io) => io.to_string(),
                other => other.to_string(),
            })
        })?;
        let upstream = SocketAddr::from(([127, 0, 0, 1], handle.port()));
        if let Ok(mut h) = shared.server.lock() {
            *h = Some(handle);
        }
        let viewers = Arc::new(relay::Viewers::default());
        runtime.spawn(relay::serve(front, upstream, Arc::clone(&viewers)));
        let (tx, rx) = sync_channel(QUEUE);
        let enc = Encoder {
            species: species.iter().map(|&s| u32::from(s)).collect(),
            diameters: diameters.to_vec(),
            meta: meta.clone(),
        };
        let for_publisher = Arc::clone(&shared);
        let publisher = std::thread::Builder::new()
            .name("granrot-live-publish".into())
            .spawn(move || publish(rx, for_publisher, enc))
            .map_err(live_error)?;
        Ok(LiveServer {
            runtime,
            shared,
            publisher,
            addr,
            viewers,
            control,
            feed: Some((tx, options.every)),
            _context: ctx,
        })
    }

    /// [`LiveServer::start`] for a run of `cfg` whose engine is `e` (set up, not yet run).
    pub fn for_run<R: Real>(
        options: &LiveOptions,
        cfg: &model::RunConfig,
        e: &Engine<R>,
    ) -> Result<LiveServer, SimError> {
        if !(options.every.is_finite() && options.every > 0.0) {
            return Err(live_error(format!(
                "--live-every {} is not a positive number of turns",
                options.every
            )));
        }
        let meta = record::metadata(cfg, e.len());
        let toml = toml::to_string(cfg).map_err(live_error)?;
        Self::start(options, &meta, &toml, e.species(), e.diameters())
    }

    /// The address served (with the port chosen when 0 was asked for).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The URL to open in Foxglove (*Open connection -> Foxglove WebSocket*).
    pub fn url(&self) -> String {
        format!("ws://{}", self.addr)
    }

    /// What slow viewers have lost so far, for the file's diagnostics
    /// ([`record::Recorder::count_live_losses`]).
    pub fn losses(&self) -> Losses {
        Losses(Arc::clone(&self.viewers))
    }

    /// The requests of the viewers' services, for [`crate::run::run_with`].
    pub fn control(&self) -> Arc<Control> {
        Arc::clone(&self.control)
    }

    /// The engine's side: the [`Observer`] to hand to the run loop (once; `None` after).
    pub fn feed(&mut self) -> Option<Feed> {
        self.feed.take().map(|(tx, every)| Feed {
            tx,
            shared: Arc::clone(&self.shared),
            every,
            dropped: Counts::default(),
            losses: self.losses(),
        })
    }

    /// Waits until a viewer has subscribed to its topics (none new for 0.3 s), or until
    /// `stop` is set; returns whether a viewer came.
    pub fn wait_for_viewer(&self, stop: &AtomicBool) -> bool {
        let s = &self.shared;
        loop {
            if stop.load(Ordering::Relaxed) {
                return false;
            }
            let last = Duration::from_millis(s.last_subscription_ms.load(Ordering::Relaxed));
            if s.subscriptions.load(Ordering::Relaxed) > 0 && s.start.elapsed() > last + SETTLE {
                return true;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Ends the view after the run: the publisher sends what is queued, every viewer takes
    /// in all of it (within [`STOP_WAIT`]), then the server stops, closing every connection
    /// within [`STOP_WAIT`] or cutting it off.
    pub fn finish(self, feed: Option<Feed>) -> LiveReport {
        let dropped = feed.map(|f| f.dropped).unwrap_or_default();
        let LiveServer {
            runtime,
            shared,
            publisher,
            viewers,
            feed: unused,
            ..
        } = self;
        drop(unused);
        // The publisher ends once every sender is gone; it never waits on a viewer.
        let published = publisher.join().unwrap_or_default();
        // Stopping the server discards what it still holds for a viewer: first every viewer
        // that got data takes in the end mark behind the last message (see `relay`).
        let caught_up_by = Instant::now() + STOP_WAIT;
        let behind = || {
            viewers.all().iter().any(|v| {
                v.open.load(Ordering::Relaxed)
                    && v.sent.load(Ordering::Relaxed) > 0
                    && !v.caught_up()
            })
        };
        while behind() && Instant::now() < caught_up_by {
            std::thread::sleep(Duration::from_millis(2));
        }
        let connected_at_end = viewers.active();
        let handle = shared.server.lock().ok().and_then(|mut h| h.take());
        let deadline = Instant::now() + STOP_WAIT;
        let server_closed = handle.is_none_or(|h| {
            let stopping = h.stop();
            runtime
                .block_on(async { tokio::time::timeout(STOP_WAIT, stopping.wait()).await })
                .is_ok()
        });
        // The relay forwards the server's close to each viewer; one that does not read is
        // cut off when the runtime ends.
        while viewers.active() > 0 && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(10));
        }
        let closed_cleanly = server_closed && viewers.active() == 0;
        runtime.shutdown_timeout(Duration::from_millis(500));
        let all = viewers.all();
        let per_viewer: Vec<ViewerReport> = all
            .iter()
            .map(|v| ViewerReport {
                number: v.number,
                line: v.line(),
                sent: v.sent.load(Ordering::Relaxed),
                lost: v.dropped.load(Ordering::Relaxed),
            })
            .collect();
        let viewer_dropped = per_viewer.iter().map(|v| v.lost).sum();
        LiveReport {
            published,
            dropped,
            viewers: all.len() as u64,
            per_viewer,
            viewer_dropped,
            connected_at_end,
            closed_cleanly,
        }
    }
}
