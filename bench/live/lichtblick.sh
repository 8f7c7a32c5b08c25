#!/bin/bash
# Watches a live granrot-sim run (preset A) in Lichtblick, the open-source Foxglove Studio, in
# a headless Chromium, and keeps the screenshots: see "Lichtblick" in bench/live/README.md.
# Not part of CI (Lichtblick's web build takes ~30 min and ~6 GB of memory).
#
#   bench/live/lichtblick.sh [OUT_DIR]      (CALLS=pause,checkpoint,stop by default)
#
# It calls each service in CALLS from its own Call Service panel (step takes {"steps": 10}),
# then waits for the run to end (a call to stop ends it with exit 130; otherwise SIGINT) and
# prints the run's exit code and what granrot-info reads in its file.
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
CALLS=${CALLS:-pause,checkpoint,stop}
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

# granrot's own layout, with a row of Call Service panels (one per call) below the 3D view.
python3 - "$out/granrot-layout.json" "$site/layout.json" "$CALLS" <<'PY'
import json, sys
l = json.load(open(sys.argv[1]))
row = None
for name in reversed(sys.argv[3].split(",")):
    pid = f"CallService!{name}"
    l["configById"][pid] = {
        "serviceName": f"/granrot/{name}",
        "requestPayload": '{"steps": 10}' if name == "step" else "{}",
        "layout": "vertical", "buttonText": name}
    row = pid if row is None else {"direction": "row", "first": pid, "second": row}
l["layout"] = {"direction": "column", "first": l["layout"], "second": row,
               "splitPercentage": 75}
json.dump(l, open(sys.argv[2], "w"), indent=2)
PY

(cd "$DRIVE" && node "$root/bench/live/lichtblick.mjs" --app "http://127.0.0.1:$http_port/" \
  --ws "ws://127.0.0.1:$ws_port" --layout "http://127.0.0.1:$http_port/layout.json" \
  --out "$out" --chromium "$CHROMIUM" --calls "$CALLS")

# A call to stop ends the run by itself; otherwise stop it as Ctrl-C does.
for _ in $(seq 600); do kill -0 "$sim" 2>/dev/null || break; sleep 0.1; done
if kill -0 "$sim" 2>/dev/null; then echo "the run is still going: SIGINT"; kill -INT "$sim"; fi
rc=0
wait "$sim" || rc=$?
echo "granrot-sim exit code $rc"
grep -E 'live:|interrupted|stopped|checkpoint|done:' "$out/sim.log" || true
"$root/target/release/granrot-info" "$out/run.mcap" || echo "granrot-info failed: $?"
echo "screenshots and logs in $out"
