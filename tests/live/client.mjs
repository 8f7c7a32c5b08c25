// A viewer of `granrot-sim --live`, as Foxglove's app is one: the npm @foxglove/ws-protocol
// client over `ws`, every message decoded with protobufjs from the FileDescriptorSet the
// server advertises with its channel (JSON for /granrot/run). It checks what it receives
// (grain counts, slice lengths, turns in order) and prints a JSON summary on stdout when
// the server closes the connection, or when it leaves. tests/tests/live.rs and
// bench/live/bench.sh run it.
//
//   node client.mjs --url ws://127.0.0.1:8765 [--topics a,b] [--leave-after N]
//                   [--slow MS] [--stall S] [--timeout S] [--connect-when FILE]
//                   [--protocol NAME,...]
//
// --call A,B,...   call the run's services in turn once subscribed, each 300 ms after the
//                  previous answer: pause, resume, checkpoint, stop, step:N
// --params         read the run's parameters, then try to set omega (read-only: the answer
//                  must be the value it had)
// --protocol NAMES the subprotocols to offer (default: the npm client's own,
//                  foxglove.websocket.v1, as Lichtblick offers it); the summary says which
//                  one the server chose
//
// --leave-after N  drop the connection (no close handshake) after N /particles clouds
// --slow MS        block this many milliseconds in the handler of every message (a viewer
//                  that cannot keep up; the server must drop for it, not wait)
// --stall S        read nothing for S seconds once subscribed (a viewer that stops reading:
//                  the server must cut its backlog, not wait), then read on
// --timeout S      give up (exit 2) when the run has not ended after S seconds
// --connect-when FILE  connect only once FILE exists (a late viewer whose arrival the test
//                  times, not Node's start-up)
// --ready-file FILE  write FILE once Node has started (so a test knows the viewer can
//                  connect at once)
// Exit status: 0 all checks passed, 1 a check failed, 2 no connection or timed out.

import wsProtocol from "@foxglove/ws-protocol";
import protobuf from "protobufjs";
import descriptor from "protobufjs/ext/descriptor/index.js";
import WebSocket from "ws";
import { existsSync, writeFileSync } from "node:fs";

const { FoxgloveClient } = wsProtocol;
const args = process.argv.slice(2);
function opt(name, fallback) {
  const i = args.indexOf(`--${name}`);
  return i >= 0 ? args[i + 1] : fallback;
}
const url = opt("url");
const wanted = opt("topics")?.split(",");
const leaveAfter = Number(opt("leave-after", "0"));
const slowMs = Number(opt("slow", "0"));
const stallS = Number(opt("stall", "0"));
const timeoutS = Number(opt("timeout", "60"));
const connectWhen = opt("connect-when");
const readyFile = opt("ready-file");
const protocols = opt("protocol", FoxgloveClient.SUPPORTED_SUBPROTOCOL).split(",");
const calls = (opt("call") ?? "").split(",").filter(Boolean);
const wantParams = args.includes("--params");
const serviceIds = {}; // name -> id
const answers = []; // { service, ...answer } or { service, failure }
let params = null;
let paramsAfterSet = null;
if (!url) {
  console.error("client.mjs: --url ws://HOST:PORT is required");
  process.exit(2);
}

const started = Date.now();
const errors = [];
const topics = {}; // topic -> summary
const channels = new Map(); // subscription id -> { topic, decode }
let nGrains = null;
let nSlices = null;
let config = null;
let serverInfo = null;
let protocol = null;
const times = []; // the server's time messages (ns), in order
const statuses = []; // status messages: { level, message, id }
const sleeper = new Int32Array(new SharedArrayBuffer(4));

function check(ok, what) {
  if (!ok && errors.length < 50) {
    errors.push(what);
  }
}

function decoderFor(channel) {
  if (channel.encoding === "json") {
    const text = new TextDecoder();
    return (bytes) => JSON.parse(text.decode(bytes));
  }
  if (channel.encoding !== "protobuf" || channel.schemaEncoding !== "protobuf") {
    throw new Error(`${channel.topic}: unexpected encoding ${channel.encoding}`);
  }
  // As Foxglove's app: the schema is a base64 FileDescriptorSet; build the types from it.
  const set = descriptor.FileDescriptorSet.decode(Buffer.from(channel.schema, "base64"));
  const type = protobuf.Root.fromDescriptor(set).lookupType(channel.schemaName);
  return (bytes) =>
    type.toObject(type.decode(bytes), { longs: Number, defaults: true, bytes: Buffer });
}

function summary(topic) {
  topics[topic] ??= { count: 0, first_turn: null, last_turn: null, log_times: [] };
  return topics[topic];
}

const logTimesSeen = new Set();
// Sent once on subscription with their old log times; the rest stream as the run goes.
const LATCHED = new Set(["/granrot/run", "/granrot/particles", "/scene", "/drum"]);
let firstStreamed = null;
let timesWithoutData = 0;
function onMessage(topic, msg, logTime) {
  logTimesSeen.add(logTime);
  if (!LATCHED.has(topic) && (firstStreamed === null || logTime < firstStreamed)) {
    firstStreamed = logTime;
  }
  const s = summary(topic);
  s.count += 1;
  if (s.last_log_time !== undefined) {
    check(logTime >= s.last_log_time, `${topic}: log time ${logTime} after ${s.last_log_time}`);
  }
  s.last_log_time = logTime;
  if (typeof msg.turn === "number") {
    if (s.last_turn !== null) {
      // Events may come several at one step.
      const later = topic === "/granrot/events" ? msg.turn >= s.last_turn : msg.turn > s.last_turn;
      check(later, `${topic}: turn ${msg.turn} after ${s.last_turn}`);
    }
    s.first_turn ??= msg.turn;
    s.last_turn = msg.turn;
  }
  switch (topic) {
    case "/granrot/run":
      config = msg;
      nGrains = Number(msg.metadata.n_particles);
      nSlices = Math.round(Number(msg.metadata.length) / Number(msg.metadata.slice_width));
      s.n_particles = nGrains;
      s.name = msg.metadata.name;
      check(msg.run_toml.includes("[record]"), "/granrot/run: run_toml without [record]");
      break;
    case "/granrot/particles":
      s.grains = msg.species.length;
      check(msg.diameters.length === msg.species.length, "particles: diameters != species");
      break;
    case "/particles": {
      const names = msg.fields.map((f) => `${f.name}@${f.offset}`).join(",");
      check(msg.point_stride === 13, `/particles: stride ${msg.point_stride}`);
      check(names === "x@0,y@4,z@8,species@12", `/particles: fields ${names}`);
      check(msg.frame_id === "cylinder", `/particles: frame ${msg.frame_id}`);
      check(msg.data.length % 13 === 0, `/particles: ${msg.data.length} bytes`);
      s.grains = msg.data.length / 13;
      s.min_grains = Math.min(s.min_grains ?? Infinity, s.grains);
      s.max_grains = Math.max(s.max_grains ?? 0, s.grains);
      const t = Number(msg.timestamp.seconds) + msg.timestamp.nanos * 1e-9;
      if (s.last_time !== undefined) {
        check(t > s.last_time, `/particles: time ${t} after ${s.last_time}`);
      }
      s.first_time ??= t;
      s.last_time = t;
      break;
    }
    case "/granrot/slices":
      s.slices = msg.small_fraction.length;
      s.min_slices = Math.min(s.min_slices ?? Infinity, s.slices);
      s.max_slices = Math.max(s.max_slices ?? 0, s.slices);
      check(
        msg.small_fraction.every((f) => Number.isNaN(f) || (f >= 0 && f <= 1)),
        "/granrot/slices: a fraction outside [0, 1]",
      );
      break;
    case "/granrot/frame":
      s.grains = msg.count;
      break;
    case "/scene":
      s.entities = msg.entities.map((e) => e.id).join(",");
      s.grains = msg.entities.reduce((n, e) => n + e.spheres.length, 0);
      break;
    default:
      break;
  }
  if (slowMs > 0) {
    // Blocks the event loop, so the socket is not read meanwhile.
    Atomics.wait(sleeper, 0, 0, slowMs);
  }
}

function finish(code, reason) {
  // Each time message should name the log time of a message; whether it is one this viewer
  // received depends on what was dropped before the server (the engine's queue) and when
  // its subscriptions took effect, so it is counted, and the tests check the times against
  // the file's log times instead.
  timesWithoutData = times.filter(
    (t) => firstStreamed !== null && t >= firstStreamed && !logTimesSeen.has(t),
  ).length;
  for (const s of Object.values(topics)) {
    delete s.last_log_time;
    delete s.log_times;
  }
  // The counts must match the run's description.
  if (nGrains !== null) {
    for (const t of ["/granrot/particles", "/granrot/frame", "/scene"]) {
      if (topics[t]) {
        check(topics[t].grains === nGrains, `${t}: ${topics[t].grains} grains, run has ${nGrains}`);
      }
    }
    if (topics["/particles"]) {
      const p = topics["/particles"];
      check(p.min_grains === nGrains && p.max_grains === nGrains, `/particles: ${p.min_grains}-${p.max_grains} grains, run has ${nGrains}`);
    }
    if (topics["/granrot/slices"]) {
      const s = topics["/granrot/slices"];
      check(s.min_slices === nSlices && s.max_slices === nSlices, `/granrot/slices: ${s.min_slices}-${s.max_slices} slices, run has ${nSlices}`);
    }
  }
  const out = {
    reason,
    seconds: (Date.now() - started) / 1000,
    n_particles: nGrains,
    slices: nSlices,
    name: config?.metadata?.name ?? null,
    advertised: [...new Set([...channels.values()].map((c) => c.topic))].sort(),
    protocol,
    capabilities: serverInfo?.capabilities ?? null,
    times: { count: times.length, first: times[0] ?? null, last: times.at(-1) ?? null, all: times, without_data: timesWithoutData },
    services: Object.keys(serviceIds).sort(),
    answers,
    params,
    params_after_set: paramsAfterSet,
    statuses,
    topics,
    errors,
  };
  process.stdout.write(`${JSON.stringify(out)}\n`);
  process.exit(errors.length > 0 && code === 0 ? 1 : code);
}

let cloudsSeen = 0;
function connect() {
  // "foxglove.websocket.v1" (the npm client's, Lichtblick's) and "foxglove.sdk.v1" (the
  // Foxglove SDK's and app's) name the same protocol.
  const ws = new WebSocket(url, protocols);
  const client = new FoxgloveClient({ ws });
  let opened = false;
  client.on("open", () => {
    opened = true;
    protocol = ws.protocol;
  });
  client.on("serverInfo", (info) => {
    serverInfo = info;
    if (wantParams) {
      client.getParameters([], "get");
    }
  });
  client.on("time", ({ timestamp }) => {
    const t = Number(timestamp);
    if (times.length > 0) {
      check(t > times.at(-1), `time ${t} after ${times.at(-1)}`);
    }
    times.push(t);
  });
  client.on("status", ({ level, message, id }) => {
    statuses.push({ level, message, id });
  });
  let pending = null; // the service being called
  let callId = 0;
  function nextCall() {
    const c = calls.shift();
    if (!c) {
      return;
    }
    const [name, arg] = c.split(":");
    pending = `/granrot/${name}`;
    const body = arg === undefined ? {} : { steps: Number(arg) };
    client.sendServiceCallRequest({
      serviceId: serviceIds[pending],
      callId: ++callId,
      encoding: "json",
      data: new TextEncoder().encode(JSON.stringify(body)),
    });
  }
  client.on("advertiseServices", (services) => {
    for (const svc of services) {
      serviceIds[svc.name] = svc.id;
    }
    if (calls.length > 0 && pending === null) {
      pending = "";
      setTimeout(nextCall, 300);
    }
  });
  client.on("serviceCallResponse", ({ data }) => {
    const text = new TextDecoder().decode(new Uint8Array(data.buffer, data.byteOffset, data.byteLength));
    answers.push({ service: pending, ...JSON.parse(text) });
    setTimeout(nextCall, 300);
  });
  client.on("serviceCallFailure", ({ message }) => {
    answers.push({ service: pending, failure: message });
    setTimeout(nextCall, 300);
  });
  client.on("parameterValues", ({ parameters, id }) => {
    const byName = Object.fromEntries(parameters.map((p) => [p.name, p.value]));
    if (id === "get") {
      params = byName;
      client.setParameters([{ name: "omega", value: 99 }], "set");
    } else if (id === "set") {
      paramsAfterSet = byName;
    }
  });
  client.on("error", () => {});
  client.on("advertise", (advertised) => {
    for (const ch of advertised) {
      if (wanted && !wanted.includes(ch.topic)) {
        continue;
      }
      let decode;
      try {
        decode = decoderFor(ch);
      } catch (e) {
        check(false, String(e));
        continue;
      }
      const id = client.subscribe(ch.id);
      channels.set(id, { topic: ch.topic, decode });
    }
    if (stallS > 0 && ws._socket && !ws.stalled) {
      // Stop reading the TCP socket: the kernel's buffers fill, then the server's backlog.
      ws.stalled = true;
      ws._socket.pause();
      setTimeout(() => ws._socket.resume(), stallS * 1000);
    }
  });
  client.on("message", ({ subscriptionId, timestamp, data }) => {
    const ch = channels.get(subscriptionId);
    if (!ch) {
      return;
    }
    const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
    let msg;
    try {
      msg = ch.decode(bytes);
    } catch (e) {
      check(false, `${ch.topic}: cannot decode: ${e}`);
      return;
    }
    onMessage(ch.topic, msg, Number(timestamp));
    if (ch.topic === "/particles" && leaveAfter > 0 && ++cloudsSeen >= leaveAfter) {
      ws.terminate();
      finish(0, "left");
    }
  });
  client.on("close", () => {
    if (opened) {
      finish(0, "server closed");
    } else if (Date.now() - started < timeoutS * 1000) {
      // Not up yet: try again shortly.
      setTimeout(connect, 100);
    } else {
      finish(2, "no connection");
    }
  });
}

setTimeout(() => finish(2, "timeout"), timeoutS * 1000).unref();
function whenReady() {
  if (connectWhen && !existsSync(connectWhen)) {
    setTimeout(whenReady, 20);
  } else {
    connect();
  }
}
if (readyFile) {
  writeFileSync(readyFile, "");
}
whenReady();
