//! The live view without a viewer process: a full queue drops and counts instead of
//! waiting, an unwatched topic costs the engine nothing, a server on port 0 starts and
//! stops, and addresses parse as `--live` takes them.

use super::*;
use crate::run::Observer;

fn small() -> (model::RunConfig, Engine<f64>) {
    let cfg = model::RunConfig {
        length: 6.0,
        diameter: 8.0,
        threads: 1,
        ..model::RunConfig::default()
    };
    let e = Engine::<f64>::new(&cfg).unwrap();
    (cfg, e)
}

fn options() -> LiveOptions {
    LiveOptions {
        addr: "127.0.0.1:0".parse().unwrap(),
        every: 0.1,
    }
}

#[test]
fn a_full_queue_drops_and_counts_without_waiting() {
    let (cfg, e) = small();
    let mut server = LiveServer::for_run(&options(), &cfg, &e).unwrap();
    let mut feed = server.feed().unwrap();
    assert!(server.feed().is_none(), "one feed per server");
    // A queue of one that nobody reads, and every topic marked as watched.
    let (tx, _rx) = sync_channel(1);
    feed.tx = tx;
    let ctx = Context::new();
    let watched = ctx
        .channel_builder("/t")
        .message_encoding("json")
        .build_raw()
        .unwrap();
    ctx.add_sink(Arc::new(AlwaysSubscribed));
    assert!(watched.has_sinks());
    // The feed's own view of which topics are watched (the server keeps its own).
    feed.shared = Arc::new(Shared {
        channels: vec![watched; TOPICS.len()],
        latched: Mutex::new(vec![None; TOPICS.len()]),
        start: Instant::now(),
        subscriptions: AtomicU64::new(0),
        last_subscription_ms: AtomicU64::new(0),
        server: Mutex::new(None),
    });
    let start = Instant::now();
    for _ in 0..5 {
        Observer::<f64>::live(&mut feed, &e).unwrap();
    }
    assert!(start.elapsed() < Duration::from_secs(1));
    assert_eq!(feed.dropped[Topic::Cloud as usize], 4);
    let report = server.finish(Some(feed));
    assert_eq!(report.dropped[Topic::Cloud as usize], 4);
    assert!(
        report
            .summary()
            .contains("dropped (queue full) 4 = 4 /particles")
    );
}

/// A sink subscribed to every channel, standing in for a viewer.
struct AlwaysSubscribed;
impl foxglove::Sink for AlwaysSubscribed {
    fn id(&self) -> foxglove::SinkId {
        static ID: std::sync::OnceLock<foxglove::SinkId> = std::sync::OnceLock::new();
        *ID.get_or_init(foxglove::SinkId::next)
    }
    fn log(
        &self,
        _: &RawChannel,
        _: &[u8],
        _: &foxglove::Metadata,
    ) -> Result<(), foxglove::FoxgloveError> {
        Ok(())
    }
}

#[test]
fn without_a_viewer_nothing_is_copied_or_queued() {
    let (cfg, e) = small();
    let mut server = LiveServer::for_run(&options(), &cfg, &e).unwrap();
    assert_ne!(server.addr().port(), 0);
    assert!(server.url().starts_with("ws://127.0.0.1:"));
    let mut feed = server.feed().unwrap();
    for _ in 0..100 {
        Observer::<f64>::live(&mut feed, &e).unwrap();
        Observer::<f64>::frame(&mut feed, &e).unwrap();
    }
    let report = server.finish(Some(feed));
    assert_eq!(report.published, Counts::default());
    assert_eq!(report.dropped, Counts::default());
    assert_eq!(report.viewers, 0);
    assert!(report.closed_cleanly);
}

#[test]
fn addresses_and_schedules() {
    assert_eq!(
        parse_addr(DEFAULT_ADDR).unwrap(),
        "127.0.0.1:8765".parse().unwrap()
    );
    assert_eq!(parse_addr("[::1]:9").unwrap().port(), 9);
    assert!(parse_addr("localhost:8765").unwrap().ip().is_loopback());
    assert!(parse_addr("8765").unwrap_err().contains("HOST:PORT"));
    assert!(exposure("127.0.0.1:1".parse().unwrap()).is_none());
    assert!(exposure("0.0.0.0:1".parse().unwrap()).is_some());
    let (cfg, e) = small();
    for every in [0.0, -1.0, f64::NAN] {
        let o = LiveOptions { every, ..options() };
        let err = LiveServer::for_run(&o, &cfg, &e).err().unwrap().to_string();
        assert!(err.contains("--live-every"), "{err}");
    }
}
