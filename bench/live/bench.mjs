// The engine's speed with `granrot-sim --live` and no viewer, one viewer and a slow viewer,
// beside the same run without --live: the four alternated in every repeat (the order
// rotating), medians of the repeats, so that the slow drifts of a shared machine fall on
// all four alike. The speed is the run loop's own, the `done:` line's particle-steps/s
// (setup and the wait for a viewer are not in it). The viewers are tests/live/client.mjs
// (npm ci --prefix tests/live first); the slow one blocks SLOW ms in its handler of every
// message, so it reads far less than is sent.
//
//   node bench/live/bench.mjs [--preset A] [--turns 1] [--repeats 5] [--threads 0]
//                             [--slow 200] [--json] [--out FILE.json]
//
// Prints a table (or JSON) with each mode's median, its range, and its paired ratio to
// `off`: the median over the repeats of (this mode / off) within the same repeat, which the
// machine's drifts between repeats do not enter.

import { spawn } from "node:child_process";
import { mkdtempSync, rmSync, writeFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";
import { createServer } from "node:net";

const root = join(dirname(fileURLToPath(import.meta.url)), "..", "..");
const args = process.argv.slice(2);
const opt = (name, fallback) => {
  const i = args.indexOf(`--${name}`);
  return i >= 0 ? args[i + 1] : fallback;
};
const preset = opt("preset", "A");
const turns = opt("turns", "1");
const repeats = Number(opt("repeats", "5"));
const threads = opt("threads", "0");
const slowMs = opt("slow", "200");
const json = args.includes("--json");
const outFile = opt("out");
const sim = opt("sim", join(root, "target", "release", "granrot-sim"));
const client = join(root, "tests", "live", "client.mjs");
const dir = mkdtempSync(join(tmpdir(), "granrot-live-bench-"));

const modes = ["off", "zero", "one", "slow"];

function freePort() {
  return new Promise((resolve) => {
    const s = createServer();
    s.listen(0, "127.0.0.1", () => {
      const { port } = s.address();
      s.close(() => resolve(port));
    });
  });
}

// The child process and a promise of its exit code and output.
function run(cmd, argv) {
  const p = spawn(cmd, argv, { stdio: ["ignore", "pipe", "pipe"] });
  const done = new Promise((resolve, reject) => {
    let out = "";
    let err = "";
    p.stdout.on("data", (d) => (out += d));
    p.stderr.on("data", (d) => (err += d));
    p.on("error", reject);
    p.on("close", (code) => resolve({ code, out, err }));
  });
  return { proc: p, done };
}

async function measure(mode) {
  const port = await freePort();
  const simArgs = ["--preset", preset, "--turns", turns, "--threads", threads];
  simArgs.push("-o", join(dir, `${mode}.mcap`));
  if (mode !== "off") {
    simArgs.push("--live", `127.0.0.1:${port}`);
  }
  if (mode === "one" || mode === "slow") {
    simArgs.push("--live-wait");
  }
  const running = run(sim, simArgs);
  let viewer = null;
  if (mode === "one" || mode === "slow") {
    const extra = mode === "slow" ? ["--slow", slowMs] : [];
    viewer = run("node", [client, "--url", `ws://127.0.0.1:${port}`, "--timeout", "600", ...extra]);
  }
  const s = await running.done;
  if (s.code !== 0) {
    throw new Error(`granrot-sim ${simArgs.join(" ")} failed:\n${s.err}`);
  }
  const done = s.err.match(/done: (\d+) particles.* ([\d.]+) M particle-steps\/s/);
  const live = s.err.match(/live: (.*)/);
  if (viewer) {
    // A slow viewer would read its backlog for a while after the run; end it so that it
    // takes nothing from the next measurement.
    viewer.proc.kill();
    await viewer.done;
  }
  return {
    mode,
    particles: Number(done[1]),
    mps: Number(done[2]),
    live: live ? live[1] : null,
  };
}

const median = (xs) => {
  const s = [...xs].sort((a, b) => a - b);
  const m = s.length >> 1;
  return s.length % 2 ? s[m] : (s[m - 1] + s[m]) / 2;
};

const samples = Object.fromEntries(modes.map((m) => [m, []]));
const notes = {};
let particles = 0;
for (let r = 0; r < repeats; r++) {
  for (let k = 0; k < modes.length; k++) {
    const mode = modes[(r + k) % modes.length];
    const m = await measure(mode);
    samples[mode].push(m.mps);
    particles = m.particles;
    notes[mode] = m.live;
    if (!json) {
      process.stderr.write(`repeat ${r + 1}/${repeats} ${mode}: ${m.mps} M particle-steps/s\n`);
    }
  }
}
rmSync(dir, { recursive: true, force: true });

const rows = modes.map((mode) => {
  const ratios = samples[mode].map((x, r) => x / samples.off[r]);
  return {
    mode,
    median_mps: median(samples[mode]),
    min_mps: Math.min(...samples[mode]),
    max_mps: Math.max(...samples[mode]),
    paired_ratio_to_off: median(ratios),
    min_ratio: Math.min(...ratios),
    max_ratio: Math.max(...ratios),
    samples: samples[mode],
    live: notes[mode],
  };
});
const result = {
  date: new Date().toISOString().slice(0, 10),
  command: `node bench/live/bench.mjs --preset ${preset} --turns ${turns} --repeats ${repeats} --threads ${threads} --slow ${slowMs}`,
  preset,
  particles,
  turns: Number(turns),
  threads: Number(threads),
  rows,
};
if (outFile) {
  writeFileSync(outFile, `${JSON.stringify(result, null, 2)}\n`);
}
if (json) {
  console.log(JSON.stringify(result, null, 2));
} else {
  console.log(`${result.command}  (${result.date}, ${particles} grains)`);
  console.log("mode   viewers                        median Mps/s  range        paired vs off (range)");
  const what = {
    off: "no --live",
    zero: "--live, none",
    one: "--live, one",
    slow: `--live, one slow (${slowMs} ms/msg)`,
  };
  for (const r of rows) {
    console.log(
      `${r.mode.padEnd(6)} ${what[r.mode].padEnd(30)} ${r.median_mps.toFixed(2).padStart(12)}  ` +
        `${r.min_mps.toFixed(2)}-${r.max_mps.toFixed(2)}`.padEnd(13) +
        `${r.paired_ratio_to_off.toFixed(3)} (${r.min_ratio.toFixed(2)}-${r.max_ratio.toFixed(2)})`,
    );
  }
}
process.exit(0);
