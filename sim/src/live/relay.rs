//! The live view's front door: a relay on the address the user asked for, in front of the
//! `foxglove` crate's server on a loopback port of its own, for two things the crate does
//! not do.
//!
//! **Both names of the protocol.** The crate (0.30.3, the newest on crates.io on
//! 2026-12-25) accepts only `foxglove.sdk.v1` and `foxglove.sdk.v1.1`; the npm
//! `@foxglove/ws-protocol` client (its default subprotocol) and Lichtblick offer only
//! `foxglove.websocket.v1`, the same protocol under its former name, and get HTTP 400. The
//! relay reads the handshake's request head: a client that offers an `sdk` name is passed
//! through untouched; one that offers only `foxglove.websocket.v1` has that header line
//! rewritten to `foxglove.sdk.v1` and the answer's `Sec-WebSocket-Protocol` rewritten back, so
//! it is answered with the name it asked for. After the handshake the client's bytes go to
//! the server unchanged.
//!
//! **Drops per viewer.** The server's frames are read as fast as the server writes them
//! (loopback) and queued per viewer; a viewer has at most [`WINDOW`] data messages waiting,
//! and a newer one takes the place of its oldest, which is counted as lost for that viewer
//! ([`Viewer::dropped`]). A time message replaces the one still waiting; any other message
//! (advertisements, status, service answers) is never dropped, and a viewer that lets more
//! than [`CONTROL_CAP`] of them pile up is cut off. A viewer that lost messages is told so
//! in a status message (warning, id `granrot.drops`) at most once a second and before the
//! connection closes, and the run's closing line counts what each viewer lost.
//!
//! The relay never waits on a viewer: its reading side does not block on the viewer's
//! socket, so the server's own per-client queue (which would drop without counting) stays
//! empty.
//!
//! **Nothing lost at the end.** Stopping the crate's server discards what it still has
//! queued for a client (its poller sends the close at once), so on a loaded machine a
//! viewer lost the run's final messages. After the last message the publisher logs an end
//! mark on every watched topic (log time [`END_MARK`], the last time message's value as
//! payload); the relay takes it out of the stream and notes it ([`Viewer::caught_up`]),
//! and [`super::LiveServer::finish`] stops the server only once every viewer that got
//! data has caught up (or [`super::STOP_WAIT`] has passed).

use std::collections::VecDeque;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::Notify;

/// Data messages a viewer may have waiting before its oldest is dropped (the bound on the
/// relay's memory per viewer: a point cloud of a 250,000-grain drum is 3 MB).
pub const WINDOW: usize = 64;
/// Other messages a viewer may have waiting before it is cut off.
pub const CONTROL_CAP: usize = 1024;
/// The longest request head of a handshake the relay reads.
const MAX_HEAD: usize = 16 * 1024;
/// The shortest time between two status messages about drops to one viewer.
const STATUS_EVERY: Duration = Duration::from_secs(1);
/// The names the crate answers to, and the former name the relay translates.
const SDK_NAMES: [&str; 2] = ["foxglove.sdk.v1", "foxglove.sdk.v1.1"];
pub const LEGACY_NAME: &str = "foxglove.websocket.v1";
/// The log time of the end mark: no simulated time reaches it (2^64 ns are 585 years).
pub const END_MARK: u64 = u64::MAX;

/// One viewer's connection, as the relay saw it.
#[derive(Debug, Default)]
pub struct Viewer {
    /// 1, 2, ... in the order the viewers connected.
    pub number: u64,
    /// The subprotocol the viewer was answered with ("" before or without a handshake).
    pub protocol: Mutex<String>,
    /// Data messages the server sent to this viewer.
    pub sent: AtomicU64,
    /// Data messages dropped for this viewer (it read slower than the run published).
    pub dropped: AtomicU64,
    /// Whether the connection is still open.
    pub open: AtomicBool,
    /// The end mark came through: the last time message's value it carried.
    end: Mutex<Option<u64>>,
    /// The latest time message that came through (ns).
    clock: AtomicU64,
}

impl Viewer {
    /// Whether everything the server sent this viewer before the end has reached the
    /// relay: the end mark and the time message it names.
    pub fn caught_up(&self) -> bool {
        let end = self.end.lock().map(|e| *e).unwrap_or(None);
        end.is_some_and(|t| self.clock.load(Ordering::Relaxed) >= t)
    }

    /// "#2 foxglove.websocket.v1: lost 3698 of 4023".
    pub fn line(&self) -> String {
        let p = self.protocol.lock().map(|p| p.clone()).unwrap_or_default();
        format!(
            "#{} {}: lost {} of {}",
            self.number,
            if p.is_empty() { "no handshake" } else { &p },
            self.dropped.load(Ordering::Relaxed),
            self.sent.load(Ordering::Relaxed)
        )
    }
}

/// What the relay shares with the live server.
#[derive(Debug, Default)]
pub struct Viewers {
    pub list: Mutex<Vec<Arc<Viewer>>>,
    active: AtomicUsize,
}

impl Viewers {
    /// Connections still open.
    pub fn active(&self) -> usize {
        self.active.load(Ordering::Relaxed)
    }

    /// A copy of the list.
    pub fn all(&self) -> Vec<Arc<Viewer>> {
        self.list.lock().map(|l| l.clone()).unwrap_or_default()
    }
    /// Data messages lost by all viewers together so far.
    pub fn lost(&self) -> u64 {
        self.all()
            .iter()
            .map(|v| v.dropped.load(Ordering::Relaxed))
            .sum()
    }
}

/// Accepts viewers on `listener` and relays each to the server at `upstream`, until the
/// runtime ends.
pub async fn serve(listener: TcpListener, upstream: SocketAddr, viewers: Arc<Viewers>) {
    loop {
        let Ok((sock, _peer)) = listener.accept().await else {
            tokio::time::sleep(Duration::from_millis(20)).await;
            continue;
        };
        let viewer = {
            let Ok(mut l) = viewers.list.lock() else {
                continue;
            };
            let v = Arc::new(Viewer {
                number: l.len() as u64 + 1,
                open: AtomicBool::new(true),
                ..Viewer::default()
            });
            l.push(Arc::clone(&v));
            v
        };
        viewers.active.fetch_add(1, Ordering::Relaxed);
        let viewers = Arc::clone(&viewers);
        tokio::spawn(async move {
            let _ = connection(sock, upstream, &viewer).await;
            viewer.open.store(false, Ordering::Relaxed);
            viewers.active.fetch_sub(1, Ordering::Relaxed);
        });
    }
}

/// Reads an HTTP head (up to the blank line) and what came after it in the same reads.
async fn read_head<S: AsyncRead + Unpin>(s: &mut S) -> std::io::Result<(Vec<u8>, Vec<u8>)> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 2048];
    loop {
        if let Some(end) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            let rest = buf.split_off(end + 4);
            return Ok((buf, rest));
        }
        if buf.len() > MAX_HEAD {
            return Err(std::io::Error::other("handshake head too long"));
        }
        let n = s.read(&mut chunk).await?;
        if n == 0 {
            return Err(std::io::ErrorKind::UnexpectedEof.into());
        }
        buf.extend_from_slice(&chunk[..n]);
    }
}

/// The subprotocol names a request head offers.
fn offered(head: &str) -> Vec<String> {
    head.split("\r\n")
        .filter_map(|line| line.split_once(':'))
        .filter(|(k, _)| k.trim().eq_ignore_ascii_case("sec-websocket-protocol"))
        .flat_map(|(_, v)| v.split(',').map(|t| t.trim().to_string()))
        .collect()
}

/// The request head to forward: unchanged, or with the former name rewritten to the
/// crate's (then `true`: the answer must be rewritten back).
pub fn translate_request(head: &str) -> (String, bool) {
    let names = offered(head);
    let sdk = names.iter().any(|n| SDK_NAMES.contains(&n.as_str()));
    if sdk || !names.iter().any(|n| n == LEGACY_NAME) {
        return (head.to_string(), false);
    }
    let lines: Vec<String> = head
        .split("\r\n")
        .map(|line| match line.split_once(':') {
            Some((k, _)) if k.trim().eq_ignore_ascii_case("sec-websocket-protocol") => {
                format!("{}: {}", k.trim(), SDK_NAMES[0])
            }
            _ => line.to_string(),
        })
        .collect();
    (lines.join("\r\n"), true)
}

/// The answer's head with the crate's name put back to the former one.
pub fn translate_response(head: &str) -> String {
    head.split("\r\n")
        .map(|line| match line.split_once(':') {
            Some((k, v))
                if k.trim().eq_ignore_ascii_case("sec-websocket-protocol")
                    && v.trim() == SDK_NAMES[0] =>
            {
                format!("{}: {LEGACY_NAME}", k.trim())
            }
            _ => line.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\r\n")
}

/// The negotiated name in an answer's head.
fn answered(head: &str) -> String {
    offered(head).into_iter().next().unwrap_or_default()
}

/// What kind of message a server frame carries, for the queue's policy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    /// A binary `MessageData` (opcode 1): dropped, oldest first, past [`WINDOW`].
    Data,
    /// A binary `Time` (opcode 2) and its timestamp: the newest replaces one still waiting.
    Time(u64),
    /// A `MessageData` at [`END_MARK`] and the time it carries: taken out, not relayed.
    End(u64),
    /// Anything else, kept in order.
    Other,
    /// A close frame.
    Close,
}

/// Reads one WebSocket frame (server to client, so unmasked, though a mask is honoured),
/// whole, header included.
async fn read_frame<S: AsyncRead + Unpin>(s: &mut S) -> std::io::Result<(Kind, Vec<u8>)> {
    let mut head = [0u8; 2];
    s.read_exact(&mut head).await?;
    let mut frame = head.to_vec();
    let len7 = u64::from(head[1] & 0x7f);
    let len = match len7 {
        126 => {
            let mut b = [0u8; 2];
            s.read_exact(&mut b).await?;
            frame.extend_from_slice(&b);
            u64::from(u16::from_be_bytes(b))
        }
        127 => {
            let mut b = [0u8; 8];
            s.read_exact(&mut b).await?;
            frame.extend_from_slice(&b);
            u64::from_be_bytes(b)
        }
        n => n,
    };
    let masked = head[1] & 0x80 != 0;
    if masked {
        let mut m = [0u8; 4];
        s.read_exact(&mut m).await?;
        frame.extend_from_slice(&m);
    }
    let at = frame.len();
    let len = usize::try_from(len).map_err(std::io::Error::other)?;
    frame.resize(at + len, 0);
    s.read_exact(&mut frame[at..]).await?;
    let fin = head[0] & 0x80 != 0;
    let opcode = head[0] & 0x0f;
    let body = if masked { &[][..] } else { &frame[at..] };
    // Little-endian u64 at `k` of the body (a short body reads as none).
    let u64_at = |k: usize| {
        body.get(k..k + 8)
            .and_then(|b| b.try_into().ok())
            .map(u64::from_le_bytes)
    };
    let kind = match (fin, opcode, body.first()) {
        (_, 8, _) => Kind::Close,
        // MessageData: opcode, subscription id (u32), log time (u64), payload.
        (true, 2, Some(1)) => match (u64_at(5), u64_at(13)) {
            (Some(END_MARK), Some(t)) => Kind::End(t),
            _ => Kind::Data,
        },
        (true, 2, Some(2)) => u64_at(1).map_or(Kind::Other, Kind::Time),
        _ => Kind::Other,
    };
    Ok((kind, frame))
}

/// An unmasked text frame (server to client) holding `text`.
fn text_frame(text: &str) -> Vec<u8> {
    let b = text.as_bytes();
    let mut f = vec![0x81];
    if b.len() < 126 {
        f.push(b.len() as u8);
    } else if b.len() <= usize::from(u16::MAX) {
        f.push(126);
        f.extend_from_slice(&(b.len() as u16).to_be_bytes());
    } else {
        f.push(127);
        f.extend_from_slice(&(b.len() as u64).to_be_bytes());
    }
    f.extend_from_slice(b);
    f
}

/// The status message telling a viewer what it lost.
fn drops_status(dropped: u64, sent: u64) -> Vec<u8> {
    let msg = format!(
        "granrot-sim: this viewer lost {dropped} of the {sent} messages sent to it so far: it reads slower than the run publishes (the run does not wait for it); fewer topics or a larger --live-every help"
    );
    let json =
        serde_json::json!({"op": "status", "level": 1, "message": msg, "id": "granrot.drops"});
    text_frame(&json.to_string())
}

/// One viewer's queue of server frames.
#[derive(Default)]
struct Outbox {
    frames: VecDeque<(Kind, Vec<u8>)>,
    data: usize,
    /// The server's side has ended (after its close frame, or an error).
    ended: bool,
    /// Too many non-data messages waited: the viewer is cut off.
    overflow: bool,
}

impl Outbox {
    fn push(&mut self, kind: Kind, frame: Vec<u8>, viewer: &Viewer) {
        match kind {
            Kind::Data => {
                viewer.sent.fetch_add(1, Ordering::Relaxed);
                if self.data >= WINDOW
                    && let Some(i) = self.frames.iter().position(|(k, _)| *k == Kind::Data)
                {
                    self.frames.remove(i);
                    self.data -= 1;
                    viewer.dropped.fetch_add(1, Ordering::Relaxed);
                }
                self.data += 1;
            }
            Kind::Time(t) => {
                viewer.clock.fetch_max(t, Ordering::Relaxed);
                if let Some(i) = self
                    .frames
                    .iter()
                    .position(|(k, _)| matches!(k, Kind::Time(_)))
                {
                    self.frames.remove(i);
                }
            }
            Kind::End(t) => {
                if let Ok(mut e) = viewer.end.lock() {
                    *e = Some(t);
                }
                return;
            }
            Kind::Other | Kind::Close => {
                if self.frames.len() - self.data >= CONTROL_CAP {
                    self.overflow = true;
                }
            }
        }
        self.frames.push_back((kind, frame));
    }
}

async fn connection(
    mut client: TcpStream,
    upstream: SocketAddr,
    viewer: &Viewer,
) -> std::io::Result<()> {
    let _ = client.set_nodelay(true);
    let (head, rest) = read_head(&mut client).await?;
    let (request, legacy) = translate_request(&String::from_utf8_lossy(&head));
    let mut server = TcpStream::connect(upstream).await?;
    let _ = server.set_nodelay(true);
    server.write_all(request.as_bytes()).await?;
    server.write_all(&rest).await?;
    let (answer, rest) = read_head(&mut server).await?;
    let mut answer = String::from_utf8_lossy(&answer).into_owned();
    if legacy {
        answer = translate_response(&answer);
    }
    client.write_all(answer.as_bytes()).await?;
    if !answer.starts_with("HTTP/1.1 101") {
        // Refused (the server's 400 and its reason): pass the rest through and close.
        client.write_all(&rest).await?;
        let mut body = Vec::new();
        let _ = tokio::time::timeout(Duration::from_secs(1), server.read_to_end(&mut body)).await;
        client.write_all(&body).await?;
        return client.shutdown().await;
    }
    if let Ok(mut p) = viewer.protocol.lock() {
        *p = answered(&answer);
    }
    let ((mut c_read, mut c_write, early), (mut s_read, mut s_write)) =
        server_split(client, server, rest);
    let outbox = (Mutex::new(Outbox::default()), Notify::new());
    let c2s = async {
        let _ = tokio::io::copy(&mut c_read, &mut s_write).await;
    };
    let s2c = async {
        let rd = reader(&mut s_read, &early, &outbox, viewer);
        let wr = writer(&mut c_write, &outbox, viewer);
        tokio::pin!(rd, wr);
        // The writer ends the connection: once the server's side has ended and all is
        // written, or when the viewer fails.
        tokio::select! {
            r = &mut wr => r,
            _ = &mut rd => wr.await,
        }
    };
    // The viewer leaving (its reads end) ends the connection too.
    tokio::select! {
        _ = c2s => {}
        _ = s2c => {}
    }
    Ok(())
}

type ClientSide = (
    tokio::net::tcp::OwnedReadHalf,
    tokio::net::tcp::OwnedWriteHalf,
    Vec<u8>,
);
type ServerSide = (
    tokio::net::tcp::OwnedReadHalf,
    tokio::net::tcp::OwnedWriteHalf,
);

/// Splits both sockets; `rest` (server bytes read with its answer) goes first to the queue.
fn server_split(client: TcpStream, server: TcpStream, rest: Vec<u8>) -> (ClientSide, ServerSide) {
    let (cr, cw) = client.into_split();
    let (sr, sw) = server.into_split();
    ((cr, cw, rest), (sr, sw))
}

/// Reads the server's frames into the queue (never waiting on the viewer).
async fn reader(
    from: &mut tokio::net::tcp::OwnedReadHalf,
    early: &[u8],
    outbox: &(Mutex<Outbox>, Notify),
    viewer: &Viewer,
) {
    let mut s = early.chain(from);
    loop {
        let frame = read_frame(&mut s).await;
        let Ok(mut q) = outbox.0.lock() else {
            return;
        };
        match frame {
            Ok((kind, bytes)) => {
                q.push(kind, bytes, viewer);
                let done = kind == Kind::Close || q.overflow;
                if done {
                    q.ended = true;
                }
                drop(q);
                outbox.1.notify_one();
                if done {
                    return;
                }
            }
            Err(_) => {
                q.ended = true;
                drop(q);
                outbox.1.notify_one();
                return;
            }
        }
    }
}

/// Writes the queue to the viewer, with a status message when it lost messages; returns
/// once the server's side has ended and everything is written, or the viewer fails.
async fn writer(
    to: &mut tokio::net::tcp::OwnedWriteHalf,
    outbox: &(Mutex<Outbox>, Notify),
    viewer: &Viewer,
) -> std::io::Result<()> {
    let mut told = 0u64;
    let mut last_told: Option<Instant> = None;
    loop {
        let next = {
            let mut q = outbox
                .0
                .lock()
                .map_err(|_| std::io::Error::other("poisoned"))?;
            if q.overflow {
                return Ok(());
            }
            let next = q.frames.pop_front();
            if let Some((Kind::Data, _)) = next {
                q.data -= 1;
            }
            (next, q.ended)
        };
        let dropped = viewer.dropped.load(Ordering::Relaxed);
        let closing = matches!(next, (Some((Kind::Close, _)), _) | (None, true));
        if dropped > told && (closing || last_told.is_none_or(|t| t.elapsed() >= STATUS_EVERY)) {
            let sent = viewer.sent.load(Ordering::Relaxed);
            to.write_all(&drops_status(dropped, sent)).await?;
            told = dropped;
            last_told = Some(Instant::now());
        }
        match next {
            (Some((_, frame)), _) => to.write_all(&frame).await?,
            (None, true) => {
                let _ = to.shutdown().await;
                return Ok(());
            }
            (None, false) => outbox.1.notified().await,
        }
    }
}

/// The kernel's send buffer of a viewer's socket (Linux doubles it): fixed, so that what
/// a slow viewer cannot take piles up in the relay's window, where it is counted and the
/// oldest is dropped, rather than in a buffer the kernel grows to 4 MB unseen. 512 kB in
/// flight still carry 10 MB/s over a tunnel of 50 ms round trip (a 250,000-grain cloud,
/// 3 MB, every 10 s or so is 0.3 MB/s).
pub const SEND_BUFFER: u32 = 1 << 18;

/// Binds `addr` for the relay (before the run starts, so that a taken address is refused
/// at once). Within the runtime.
pub fn bind(addr: SocketAddr) -> std::io::Result<TcpListener> {
    let s = if addr.is_ipv4() {
        tokio::net::TcpSocket::new_v4()?
    } else {
        tokio::net::TcpSocket::new_v6()?
    };
    // As std's bind: a port left in TIME_WAIT by an earlier run can be served again.
    s.set_reuseaddr(true)?;
    // Accepted sockets inherit it.
    s.set_send_buffer_size(SEND_BUFFER)?;
    s.bind(addr)?;
    s.listen(64)
}

#[cfg(test)]
mod tests {
    use super::*;

    const REQ: &str = "GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nSec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n";

    #[test]
    fn the_former_name_alone_is_translated_both_ways() {
        let (req, legacy) = translate_request(REQ);
        assert!(legacy);
        assert!(
            req.contains("Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n"),
            "{req}"
        );
        assert!(!req.contains(LEGACY_NAME));
        let ans =
            "HTTP/1.1 101 Switching Protocols\r\nsec-websocket-protocol: foxglove.sdk.v1\r\n\r\n";
        let back = translate_response(ans);
        assert!(
            back.contains("sec-websocket-protocol: foxglove.websocket.v1\r\n"),
            "{back}"
        );
        assert_eq!(answered(&back), LEGACY_NAME);
    }

    #[test]
    fn an_sdk_name_or_no_name_passes_untouched() {
        for h in [
            REQ.replace(LEGACY_NAME, "foxglove.sdk.v1, foxglove.websocket.v1"),
            REQ.replace(LEGACY_NAME, "foxglove.sdk.v1.1"),
            REQ.replace(LEGACY_NAME, "something.else"),
            "GET / HTTP/1.1\r\nHost: x\r\n\r\n".to_string(),
        ] {
            assert_eq!(translate_request(&h), (h.clone(), false));
        }
    }

    #[test]
    fn a_full_window_drops_the_oldest_data_and_keeps_the_rest() {
        let v = Viewer::default();
        let mut q = Outbox::default();
        q.push(Kind::Other, vec![0], &v);
        for k in 0..(WINDOW + 5) {
            q.push(Kind::Data, vec![k as u8], &v);
            q.push(Kind::Time(k as u64), vec![k as u8], &v);
        }
        assert_eq!(v.sent.load(Ordering::Relaxed), (WINDOW + 5) as u64);
        assert_eq!(v.dropped.load(Ordering::Relaxed), 5);
        assert_eq!(q.data, WINDOW);
        // The advertisement is kept, one time message (the newest), the newest data.
        assert_eq!(q.frames[0], (Kind::Other, vec![0]));
        let times: Vec<_> = q
            .frames
            .iter()
            .filter(|f| matches!(f.0, Kind::Time(_)))
            .collect();
        let newest = (WINDOW + 4) as u64;
        assert_eq!(times, [&(Kind::Time(newest), vec![newest as u8])]);
        assert_eq!(v.clock.load(Ordering::Relaxed), newest);
        let first_data = q.frames.iter().find(|f| f.0 == Kind::Data).unwrap();
        assert_eq!(first_data.1, vec![5]);
    }

    #[test]
    fn a_viewer_has_caught_up_once_the_end_mark_and_its_time_came() {
        let v = Viewer::default();
        let mut q = Outbox::default();
        assert!(!v.caught_up());
        q.push(Kind::Time(5), vec![2], &v);
        q.push(Kind::End(9), vec![1], &v);
        assert!(!v.caught_up(), "the time message it names is still to come");
        assert_eq!(q.frames.len(), 1, "the mark is not relayed");
        assert_eq!(v.sent.load(Ordering::Relaxed), 0, "nor counted as data");
        q.push(Kind::Time(9), vec![2], &v);
        assert!(v.caught_up());
    }

    #[tokio::test(flavor = "current_thread")]
    async fn frames_are_read_whole_and_classified() {
        let mut bytes = Vec::new();
        let data = [&[1u8][..], &[0u8; 300][..]].concat();
        bytes.extend([0x82, 126]);
        bytes.extend((data.len() as u16).to_be_bytes());
        bytes.extend(&data);
        bytes.extend([0x82, 9, 2, 7, 0, 0, 0, 0, 0, 0, 0]);
        bytes.extend(text_frame("{\"op\":\"advertise\"}"));
        // The end mark: subscription 3, log time END_MARK, the time 9 as payload.
        bytes.extend([0x82, 21, 1, 3, 0, 0, 0]);
        bytes.extend(END_MARK.to_le_bytes());
        bytes.extend(9u64.to_le_bytes());
        bytes.extend([0x88, 0]);
        let mut s = &bytes[..];
        let kinds = [
            Kind::Data,
            Kind::Time(7),
            Kind::Other,
            Kind::End(9),
            Kind::Close,
        ];
        for k in kinds {
            let (kind, _) = read_frame(&mut s).await.unwrap();
            assert_eq!(kind, k);
        }
        assert!(s.is_empty());
    }
}
