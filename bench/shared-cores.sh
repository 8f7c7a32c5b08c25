#!/usr/bin/env bash
# Speed that holds when the cores are shared (issue #38, item 3; docs/decisions/0012).
#
# Times preset A's production steps (`granrot-sim bench --json`, the timed part only) in four
# settings, alternated round by round so that the host's drift falls on all alike:
#   alone-2  one run, 2 threads          alone-1  one run, 1 thread
#   pair-2   two 2-thread runs at once   pair-1   two 1-thread runs at once
# and prints, per setting, the median over the rounds of the wall time (for a pair: the
# slower of the two runs), then the ratios pair-2 / pair-1 (target <= 1.10) and
# alone-2 / alone-1. Run it as a whole inside /work/runs/quiet.sh on the project's machine.
#
# Settings (environment): BIN (target/release/granrot-sim), ROUNDS (3), PRESET (A),
# SETTLE (1000), STEPS (3000).
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/.." && pwd)
bin=${BIN:-$root/target/release/granrot-sim}
rounds=${ROUNDS:-3}
preset=${PRESET:-A}
settle=${SETTLE:-1000}
steps=${STEPS:-3000}
[[ -x $bin ]] || { echo "no $bin (cargo build --release -p granrot-sim)" >&2; exit 2; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

one() { # threads out
    "$bin" bench --preset "$preset" --threads "$1" --settle "$settle" --steps "$steps" \
        --repeat 1 --json >"$2"
}
wall() { python3 -c 'import json,sys; print(max(json.load(open(f))[0]["wall_seconds"] for f in sys.argv[1:]))' "$@"; }

declare -A times
settings=(alone-2 alone-1 pair-2 pair-1)
for ((r = 0; r < rounds; r++)); do
    for ((s = 0; s < 4; s++)); do
        set_=${settings[$(((s + r) % 4))]}
        t=${set_#*-}
        case $set_ in
        alone-*) one "$t" "$tmp/a.json"; w=$(wall "$tmp/a.json") ;;
        pair-*)
            one "$t" "$tmp/a.json" & pa=$!
            one "$t" "$tmp/b.json" & pb=$!
            wait $pa; wait $pb
            w=$(wall "$tmp/a.json" "$tmp/b.json") ;;
        esac
        times[$set_]+="$w "
        printf '== round %d %-8s %6.2f s\n' "$r" "$set_" "$w" >&2
    done
done

python3 - "$preset" "$steps" "${times[alone-2]}" "${times[alone-1]}" "${times[pair-2]}" "${times[pair-1]}" <<'EOF'
import statistics as st, sys
preset, steps = sys.argv[1], sys.argv[2]
names = ["alone-2", "alone-1", "pair-2", "pair-1"]
t = {n: [float(x) for x in v.split()] for n, v in zip(names, sys.argv[3:])}
med = {n: st.median(v) for n, v in t.items()}
print(f"preset {preset}, {steps} timed steps, {len(t['alone-2'])} rounds; wall s of the timed steps (pair: the slower run)")
for n in names:
    print(f"  {n:<8} median {med[n]:6.2f}   rounds {' '.join(f'{x:.2f}' for x in t[n])}")
pr = [a / b for a, b in zip(t["pair-2"], t["pair-1"])]
ar = [a / b for a, b in zip(t["alone-2"], t["alone-1"])]
print(f"  pair-2 / pair-1   median {st.median(pr):.3f} (rounds {' '.join(f'{x:.3f}' for x in pr)}; target <= 1.10)")
print(f"  alone-2 / alone-1 median {st.median(ar):.3f} (rounds {' '.join(f'{x:.3f}' for x in ar)})")
EOF
