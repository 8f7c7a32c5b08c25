#!/bin/bash
# Watches a live granrot-sim run (preset A) in Lichtblick, the open-source Foxglove Studio, in
# a headless Chromium, and keeps the screenshots: see "Lichtblick" in bench/live/README.md.
# Not part of CI (Lichtblick's web build takes ~30 min and ~6 GB of memory).
#
#   bench/live/lichtblick.sh [OUT_DIR]
#
# Needs: LICHTBLICK = a tree of github.com/lichtblick-suite/lichtblick whose web app is built
# (`yarn install && yarn web:build:prod`, output in web/.webpack); DRIVE = a folder where
# `npm install puppeteer-core@24` was run; CHROMIUM (default /usr/bin/chromium); python3;
# target/release/granrot-sim. Ports: any free ones.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
LICHTBLICK=${LICHTBLICK:-/work/lichtblick}
DRIVE=${DRIVE:-/work/lichtblick-scratch/drive}
CHROMIUM=${CHROMIUM:-/usr/bin/chromium}
out=$(mkdir -p "${1:-/tmp/granrot-lichtblick}" && cd "${1:-/tmp/granrot-lichtblick}" && pwd)
app="$LICHTBLICK/web/.webpack"
[ -f "$app/index.html" ] || { echo "no $app/index.html: build Lichtblick's web app first (yarn web:build:prod)" >&2; exit 2; }
free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
http_port=$(free_port)
ws_port=$(free_port)
site="$out/site"
rm -rf "$site" && mkdir -p "$site"
ln -s "$app"/* "$site"/

pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; }
trap cleanup EXIT

python3 -m http.server "$http_port" --bind 127.0.0.1 --directory "$site" >"$out/http.log" 2>&1 &
pids+=($!)

# Preset A on one thread, a cloud every 0.05 turn: slow enough to watch for minutes.
rm -f "$out/run.mcap"
"$root/target/release/granrot-sim" --preset A --turns 100 --threads 1 --live-every 0.05 \
  --live "127.0.0.1:$ws_port" --live-wait --layout "$out/granrot-layout.json" \
  -o "$out/run.mcap" 2>"$out/sim.log" &
sim=$!
pids+=($sim)
for _ in $(seq 100); do [ -f "$out/granrot-layout.json" ] && break; sleep 0.1; done

# granrot's own layout, with a Call Service panel for /granrot/pause beside the 3D view.
python3 - "$out/granrot-layout.json" "$site/layout.json" <<'PY'
import json, sys
l = json.load(open(sys.argv[1]))
l["configById"]["CallService!pause"] = {
    "serviceName": "/granrot/pause", "requestPayload": "{}", "layout": "vertical",
    "buttonText": "Pause the run"}
l["layout"] = {"direction": "column", "first": l["layout"], "second": "CallService!pause",
               "splitPercentage": 85}
json.dump(l, open(sys.argv[2], "w"), indent=2)
PY

(cd "$DRIVE" && node "$root/bench/live/lichtblick.mjs" --app "http://127.0.0.1:$http_port/" \
  --ws "ws://127.0.0.1:$ws_port" --layout "http://127.0.0.1:$http_port/layout.json" \
  --out "$out" --chromium "$CHROMIUM")

# Paused by the viewer (or still running): stop it as Ctrl-C does, then read the file.
kill -INT "$sim" 2>/dev/null || true
wait "$sim" || true
grep -E 'live:|interrupted|done:' "$out/sim.log" || true
"$root/target/release/granrot-info" "$out/run.mcap" | grep -E '^live|viewer|events' || true
echo "screenshots and logs in $out"
