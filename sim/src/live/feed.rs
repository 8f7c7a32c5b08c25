//! The live view's two ends of the queue: [`Feed`], the [`Observer`] on the engine thread
//! that copies what a watched topic needs and offers it without waiting, and [`publish`],
//! the thread that encodes it and hands it to the server.

use super::{Counts, Losses, Shared, Topic, at};
use crate::error::SimError;
use crate::record;
use crate::run::Observer;
use model::Real;
use model::slices::SliceVolumes;
use model::{Diagnostics, Engine};
use prost::Message;
use schemas::{RunMetadata, pb};
use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};

/// A message on its way from the engine thread to the publisher.
pub(super) enum Item {
    Frame {
        step: u64,
        time: f64,
        turn: f64,
        xyz: Arc<[f64]>,
    },
    Slices(pb::SliceConcentrations),
    Diagnostics(pb::Diagnostics),
    Scene {
        time: f64,
        xyz: Arc<[f64]>,
    },
    Cloud {
        time: f64,
        xyz: Arc<[f64]>,
    },
    Tf {
        time: f64,
    },
    Event(pb::Event),
}

impl Item {
    fn topic(&self) -> Topic {
        match self {
            Item::Frame { .. } => Topic::Frame,
            Item::Slices(_) => Topic::Slices,
            Item::Diagnostics(_) => Topic::Diagnostics,
            Item::Scene { .. } => Topic::Scene,
            Item::Cloud { .. } => Topic::Cloud,
            Item::Tf { .. } => Topic::Tf,
            Item::Event(_) => Topic::Events,
        }
    }
}

/// What the publisher needs to encode messages beyond what the engine hands it.
pub(super) struct Encoder {
    pub(super) species: Vec<u32>,
    pub(super) diameters: Vec<f64>,
    pub(super) meta: RunMetadata,
}

impl Encoder {
    /// The message's log time (simulated time, as in the file) and bytes.
    fn encode(&self, item: Item) -> Result<(u64, Vec<u8>), schemas::Error> {
        let ns = schemas::time_to_ns;
        Ok(match item {
            Item::Frame {
                step,
                time,
                turn,
                xyz,
            } => {
                let p = self.meta.frame_precision;
                let periodic = schemas::writer::periodic_y(&self.meta);
                let f = schemas::codec::encode_positions(&xyz, p, periodic)?;
                let msg = pb::ParticleFrame {
                    step,
                    time,
                    turn,
                    precision: p,
                    count: f.count,
                    codec: pb::FrameCodec::Key as i32,
                    reference_step: step,
                    data: f.data,
                };
                (ns(time), msg.encode_to_vec())
            }
            Item::Slices(m) => (ns(m.time), m.encode_to_vec()),
            Item::Diagnostics(m) => (ns(m.time), m.encode_to_vec()),
            Item::Scene { time, xyz } => {
                let u = schemas::writer::scene_update(
                    time,
                    &self.species,
                    &self.diameters,
                    &xyz,
                    &self.meta,
                );
                (ns(time), u.encode_to_vec())
            }
            Item::Cloud { time, xyz } => {
                let c = schemas::cloud::point_cloud(time, &self.species, &xyz);
                (ns(time), c.encode_to_vec())
            }
            Item::Tf { time } => {
                let m = schemas::drum::frame_transforms(time, self.meta.omega);
                (ns(time), m.encode_to_vec())
            }
            Item::Event(m) => (ns(m.time), m.encode_to_vec()),
        })
    }
}

/// The publisher thread: encodes what the engine queued and hands it to the server until
/// the engine's side of the queue is dropped; returns the messages published per topic.
pub(super) fn publish(rx: Receiver<Item>, shared: Arc<Shared>, enc: Encoder) -> Counts {
    let mut published = Counts::default();
    let mut clock: Option<u64> = None;
    while let Ok(item) = rx.recv() {
        let t = item.topic();
        // Encoding cannot fail on the engine's own arrays; a message that did is skipped
        // rather than stopping the view.
        let Ok((log_time, bytes)) = enc.encode(item) else {
            continue;
        };
        // A late viewer gets the latest scene and the drum's latest orientation at once.
        if matches!(t, Topic::Scene | Topic::Tf) {
            shared.latch(t, log_time, bytes.clone().into());
        }
        if shared.wanted(t) {
            shared.channels[t as usize].log_with_meta(&bytes, at(log_time));
            published[t as usize] += 1;
        }
        // The viewers' clock is the run's simulated time, the log times of the file: sent
        // after the message it dates, whenever it moves on.
        if clock.is_none_or(|c| log_time > c) {
            clock = Some(log_time);
            shared.broadcast_time(log_time);
        }
    }
    // The end mark after everything (relay's module docs): each viewer that watches a topic
    // gets it behind its last message.
    let mark = clock.unwrap_or(0).to_le_bytes();
    for c in shared.channels.iter().filter(|c| c.has_sinks()) {
        c.log_with_meta(&mark, at(super::relay::END_MARK));
    }
    published
}

/// The engine thread's side of the live view: copies what a subscribed topic needs and
/// offers it to the publisher without ever waiting (see the module docs).
pub struct Feed {
    pub(super) tx: SyncSender<Item>,
    pub(super) shared: Arc<Shared>,
    pub(super) every: f64,
    pub(super) dropped: Counts,
    /// For the diagnostics' `live_lost`, as the file has it.
    pub(super) losses: Losses,
}

impl Feed {
    fn offer(&mut self, item: Item) {
        let t = item.topic();
        match self.tx.try_send(item) {
            Ok(()) => {}
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                self.dropped[t as usize] += 1;
            }
        }
    }
}

impl<R: Real> Observer<R> for Feed {
    fn frame(&mut self, e: &Engine<R>) -> Result<(), SimError> {
        if self.shared.wanted(Topic::Frame) {
            self.offer(Item::Frame {
                step: e.step_count(),
                time: e.time(),
                turn: e.turn(),
                xyz: e.positions_xyz(),
            });
        }
        Ok(())
    }

    fn slices(&mut self, e: &Engine<R>, v: &SliceVolumes) -> Result<(), SimError> {
        if self.shared.wanted(Topic::Slices) {
            self.offer(Item::Slices(record::slices_message(e, v)));
        }
        Ok(())
    }

    fn diagnostics(
        &mut self,
        e: &Engine<R>,
        d: &Diagnostics,
        rate: f64,
        wall: f64,
    ) -> Result<(), SimError> {
        if self.shared.wanted(Topic::Diagnostics) {
            let mut msg = record::diagnostics_message(e, d, rate, wall);
            msg.live_lost = self.losses.total();
            self.offer(Item::Diagnostics(msg));
        }
        Ok(())
    }

    /// Always, also unwatched: the latest scene is what a late viewer of `/scene` gets at
    /// once (the drum's cylinder with it), and scenes are rare (every 10 turns by default).
    fn scene(&mut self, e: &Engine<R>) -> Result<(), SimError> {
        self.offer(Item::Scene {
            time: e.time(),
            xyz: e.positions_xyz(),
        });
        Ok(())
    }

    /// Always, also unwatched, as the scenes: the latest is what a late viewer gets.
    fn transform(&mut self, e: &Engine<R>) -> Result<(), SimError> {
        self.offer(Item::Tf { time: e.time() });
        Ok(())
    }

    fn event(&mut self, e: &Engine<R>, kind: &str, detail: &str) -> Result<(), SimError> {
        self.offer(Item::Event(record::event_message(e, kind, detail)));
        Ok(())
    }

    fn live_every(&self) -> f64 {
        self.every
    }

    fn live(&mut self, e: &Engine<R>) -> Result<(), SimError> {
        if self.shared.wanted(Topic::Cloud) {
            self.offer(Item::Cloud {
                time: e.time(),
                xyz: e.positions_xyz(),
            });
        }
        Ok(())
    }
}
