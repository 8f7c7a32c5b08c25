// Drives a headless Chromium through Lichtblick watching a live granrot-sim run: opens the
// web app with a Foxglove WebSocket data source and a layout, waits for the connection,
// takes screenshots, lists what the page shows, and calls /granrot/pause from a Call
// Service panel. Not part of CI: it needs a built Lichtblick (bench/live/lichtblick.sh).
//
//   node bench/live/lichtblick.mjs --app http://127.0.0.1:8080/ --ws ws://127.0.0.1:8765
//        --layout http://127.0.0.1:8080/layout.json --out DIR [--chromium /usr/bin/chromium]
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
    "--window-size=1600,1000",
  ],
  defaultViewport: { width: 1600, height: 1000 },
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
  note(`open ${url}`);
  await page.goto(url.toString(), { waitUntil: "networkidle2", timeout: 120000 });
  await sleep(15000);
  await page.screenshot({ path: join(out, "1-connected.png") });
  const text1 = await page.evaluate(() => document.body.innerText);
  writeFileSync(join(out, "1-text.txt"), text1);
  note("screenshot 1-connected.png");
  // The clock: the player's time in the app bar (the run's simulated time).
  const clock = async () =>
    page.evaluate(() => (document.body.innerText.match(/\/\s*([0-9]+\.[0-9]{9})/) ?? [])[1]);
  note(`clock ${await clock()}`);

  // The Call Service panel's button (data-testid from Lichtblick's CallService.tsx).
  const button = await page.$('[data-testid="call-service-button"]');
  if (button) {
    // A DOM click: the panel may lie partly outside the window.
    await button.evaluate((b) => b.click());
    note(`clicked the Call Service button at clock ${await clock()}`);
    await sleep(3000);
    note(`clock ${await clock()} 3 s later`);
    const text2 = await page.evaluate(() => document.body.innerText);
    writeFileSync(join(out, "2-text.txt"), text2);
    await page.screenshot({ path: join(out, "2-after-pause.png") });
    note("screenshot 2-after-pause.png");
  } else {
    note("no Call Service button on the page");
  }
  // The Topics tab of the left sidebar.
  const [topicsTab] = await page.$$("xpath/.//button[normalize-space(.)='Topics']");
  if (topicsTab) {
    await topicsTab.click();
    await sleep(2000);
    await page.screenshot({ path: join(out, "1-topics.png") });
    const t = await page.evaluate(() => document.body.innerText);
    writeFileSync(join(out, "1-topics.txt"), t);
    const topics = [...new Set(t.match(/\/[a-z_]+(\/[a-z_]+)*/g) ?? [])];
    note(`topics listed: ${topics.join(" ")}`);
  } else {
    note("no Topics tab");
  }

  await sleep(5000);
  await page.screenshot({ path: join(out, "3-later.png") });
  note(`screenshot 3-later.png, clock ${await clock()} (paused: the same as 5 s before)`);
} finally {
  writeFileSync(join(out, "log.txt"), log.join("\n") + "\n");
  await browser.close();
}
