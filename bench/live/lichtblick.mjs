// Drives a headless Chromium through Lichtblick watching a live granrot-sim run: opens the
// web app with a Foxglove WebSocket data source and a layout, waits for the connection,
// then calls granrot's services one after the other from the layout's Call Service panels
// (one panel per service, its button labelled with the service's name), taking a
// screenshot and reading the panel's answer and the clock after each call. Not part of CI:
// it needs a built Lichtblick (bench/live/lichtblick.sh).
//
//   node bench/live/lichtblick.mjs --app http://127.0.0.1:8080/ --ws ws://127.0.0.1:8765
//        --layout http://127.0.0.1:8080/layout.json --out DIR [--chromium /usr/bin/chromium]
//        [--calls pause,checkpoint,stop] [--width 1600] [--height 1200]
//
// puppeteer-core must be importable (the script's caller installs it outside the repo and
// sets NODE_PATH, or runs it from that folder).

import { writeFileSync } from "node:fs";
import { join } from "node:path";
import { createRequire } from "node:module";

const require = createRequire(join(process.cwd(), "noop.js"));
const puppeteer = require("puppeteer-core");

const args = process.argv.slice(2);
const opt = (name, fallback) => {
  const i = args.indexOf(`--${name}`);
  return i >= 0 ? args[i + 1] : fallback;
};
const app = opt("app", "http://127.0.0.1:8080/");
const ws = opt("ws", "ws://127.0.0.1:8765");
const layout = opt("layout");
const out = opt("out", ".");
const chromium = opt("chromium", "/usr/bin/chromium");
const calls = opt("calls", "pause,checkpoint,stop").split(",");
const width = Number(opt("width", "1600"));
const height = Number(opt("height", "1200"));
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

const url = new URL(app);
url.searchParams.set("ds", "foxglove-websocket");
url.searchParams.set("ds.url", ws);
if (layout) url.searchParams.set("layoutUrl", layout);

const browser = await puppeteer.launch({
  executablePath: chromium,
  headless: true,
  args: [
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
    `--window-size=${width},${height}`,
  ],
  defaultViewport: { width, height },
});
const log = [];
const note = (s) => {
  log.push(s);
  console.log(s);
};
try {
  const page = await browser.newPage();
  page.on("console", async (m) => {
    const parts = await Promise.all(
      m.args().map((a) => a.evaluate((v) => (v instanceof Error ? v.message : typeof v === "object" ? JSON.stringify(v, (k, x) => (x instanceof Error ? x.message : x)) : String(v))).catch(() => "?")),
    );
    log.push(`console.${m.type()}: ${parts.join(" ")}`);
  });
  page.on("pageerror", (e) => log.push(`pageerror: ${e.message}`));
  note(`open ${url} in a ${width}x${height} window`);
  await page.goto(url.toString(), { waitUntil: "networkidle2", timeout: 120000 });
  await sleep(15000);
  await page.screenshot({ path: join(out, "0-connected.png") });
  writeFileSync(join(out, "0-text.txt"), await page.evaluate(() => document.body.innerText));
  note("screenshot 0-connected.png");
  // The clock: the player's time in the app bar (the run's simulated time).
  const clock = async () =>
    page.evaluate(() => (document.body.innerText.match(/\/\s*([0-9]+\.[0-9]{9})/) ?? [])[1]);
  // The panels' answers: the Call Service panel shows the response in a text area.
  const answers = async () =>
    page.evaluate(() =>
      [...document.querySelectorAll("textarea")].map((t) => t.value).filter((v) => v.includes("accepted")),
    );
  note(`clock ${await clock()}`);

  let n = 0;
  for (const call of calls) {
    n += 1;
    // The Call Service panel's buttons (data-testid from Lichtblick's CallService.tsx); the
    // layout labels each with its service's name.
    const buttons = await page.$$('[data-testid="call-service-button"]');
    let button;
    for (const b of buttons) {
      if ((await b.evaluate((x) => x.textContent.trim())) === call) button = b;
    }
    if (!button) {
      note(`${call}: no Call Service button labelled "${call}" on the page`);
      continue;
    }
    const before = (await answers()).join(" | ");
    const at = await clock();
    // A pointer click first (puppeteer scrolls it into view); a DOM click if the panel's
    // answer did not change, as happened with the button below a 1000-pixel window.
    let how = "pointer click";
    try {
      await button.click();
    } catch (e) {
      how = `pointer click failed (${e.message})`;
    }
    await sleep(3000);
    let after = (await answers()).join(" | ");
    if (after === before) {
      await button.evaluate((b) => b.click());
      how += ", no answer; then a DOM click";
      await sleep(3000);
      after = (await answers()).join(" | ");
    }
    note(`${call}: ${how} at clock ${at}; answers now: ${after || "(none)"}; clock ${await clock()}`);
    await sleep(call === "resume" || call === "step" ? 5000 : 2000);
    const shot = `${n}-after-${call}.png`;
    await page.screenshot({ path: join(out, shot) });
    writeFileSync(join(out, `${n}-text.txt`), await page.evaluate(() => document.body.innerText));
    note(`screenshot ${shot}, clock ${await clock()}`);
  }
} finally {
  writeFileSync(join(out, "log.txt"), log.join("\n") + "\n");
  await browser.close();
}
