#!/usr/bin/env bash
# Times granrot's drum presets A, J and T in LAMMPS and LIGGGHTS (Debian packages) and, when
# the release build of granrot-sim has a `bench` subcommand, in granrot too; prints
# particle-steps per second per preset, code and process count, and the ratios granrot / peer.
# Writes $RESULTS (bench/peers/results.json); scratch files go to $PEERS_WORK/<preset>/
# (bench/peers/work/A/, J/, T/).
#
# Presets (Table I, sim/data/table1.csv): A  L=128 D=16 periodic N=4664;
#                                         J  L=256 D=24 periodic N=27392;
#                                         T  L=320 D=32 capped   N=62244.
# Settings (environment): PRESETS (which of them, "A J T"), KN (normal stiffness, 432),
# SETTLE_CAPPED (untimed steps with the speed cap for a D=16 drum, 1200; each preset gets
# SETTLE_CAPPED*D/16, i.e. 1200, 1800, 2400, unless SETTLE_CAPPED_<P> is set), SETTLE_FREE
# (untimed free steps after that, 800 for every preset unless SETTLE_FREE_<P>), STEPS_<P>
# (timed steps: STEPS_A 5000, STEPS_J 2000, STEPS_T 1000; STEPS, if set, is the default for
# all three), PROCS (process counts, "1 2"), SEED (initial state, 1), SKIP_GRANROT=1 to
# leave it out, OMEGA (drum angular velocity, 0.5; OMEGA=0 shows the tumble check failing).
# Time to result (issue #38): TURNS (turns granrot runs per measurement from its settled bed
# through its run loop, recording on at the default schedule, 0 to skip; 5), DTS (granrot's
# time steps, "0.005 0.0125"), TTR_REPEAT (rounds, 3). The peers' seconds per turn come from
# their timed segment at the paper's dt 0.005 (2*pi/(OMEGA*0.005) steps a turn, no output
# written); both are extrapolated to the preset's length in Table I.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/../.." && pwd)
work=${PEERS_WORK:-$here/work}
results=${RESULTS:-$here/results.json}
presets=${PRESETS:-"A J T"}
kn=${KN:-432}
settle_capped_16=${SETTLE_CAPPED:-1200}
settle_free_all=${SETTLE_FREE:-800}
procs=${PROCS:-"1 2"}
seed=${SEED:-1}
omega=${OMEGA:-0.5}
ttr_turns=${TURNS:-5}
ttr_dts=${DTS:-"0.005 0.0125"}
ttr_repeat=${TTR_REPEAT:-3}

# Geometry of each preset: L D ends N (Table I).
declare -A geometry=(
    [A]="128 16 periodic 4664"
    [J]="256 24 periodic 27392"
    [T]="320 32 capped 62244"
)
declare -A default_steps=([A]=5000 [J]=2000 [T]=1000)
for p in $presets; do
    [[ -n ${geometry[$p]:-} ]] || { echo "unknown preset '$p' in PRESETS (A, J or T)" >&2; exit 2; }
done

log() { printf '== %s\n' "$*" >&2; }

# --- 1. packages -------------------------------------------------------------------------
installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q 'install ok installed'; }
missing=()
for pkg in lammps liggghts python3; do
    installed "$pkg" || missing+=("$pkg")
done
if ((${#missing[@]})); then
    log "installing ${missing[*]}"
    apt-get update
    DEBIAN_FRONTEND=noninteractive apt-get install -y "${missing[@]}"
fi
lmp=$(dpkg -L lammps | grep -E '/bin/lmp[^/]*$' | head -n1)
liggghts=$(dpkg -L liggghts | grep -E '/bin/liggghts$' | head -n1)
[[ -x $lmp && -x $liggghts ]] || { echo "no lmp or liggghts binary in the packages" >&2; exit 1; }
command -v mpirun >/dev/null || { echo "no mpirun (the lammps package should pull it in)" >&2; exit 1; }
version() { dpkg-query -W -f='${Version}' "$1"; }
mpi_flags=()
if mpirun --version 2>&1 | grep -q 'Open MPI'; then
    # OpenMPI refuses root without the flag; oversubscribe in case fewer slots are detected.
    mpi_flags=(--allow-run-as-root --oversubscribe)
fi
mpi_version=$(mpirun --version 2>&1 | head -n1)
log "lmp=$lmp ($(version lammps)), liggghts=$liggghts ($(version liggghts)), $mpi_version"

# --- granrot's bench, if usable (one call per preset, below) ------------------------------
sim="$root/target/release/granrot-sim"
granrot_help=""
if [[ ${SKIP_GRANROT:-0} == 1 ]]; then
    granrot_skip="skipped (SKIP_GRANROT=1)"
elif [[ $omega != 0.5 ]]; then
    granrot_skip="skipped: OMEGA=$omega is not the presets' drum"
elif [[ ! -x $sim ]]; then
    granrot_skip="target/release/granrot-sim does not exist (cargo build --release -p granrot-sim)"
elif ! granrot_help=$("$sim" bench --help 2>&1); then
    granrot_skip="target/release/granrot-sim has no working 'bench' subcommand"
else
    granrot_skip=""
fi

settle_np=$(tr ' ' '\n' <<< "$procs" | sort -n | tail -n1)

for preset in $presets; do
    read -r length diameter ends atoms <<< "${geometry[$preset]}"
    pw="$work/$preset"
    radius=$(python3 -c "print($diameter / 2)")
    halflen=$(python3 -c "print($length / 2)")
    capped=$([[ $ends == capped ]] && echo 1 || echo 0)
    # The fall from the lattice is longer in a wider drum: the capped-speed steps scale
    # with D (1200 for D = 16, enough for the bed to land at speed 3); the free steps do not
    # (the bed's rise is set by the turn rate, not by D).
    sc_var="SETTLE_CAPPED_$preset" sf_var="SETTLE_FREE_$preset" st_var="STEPS_$preset"
    settle_capped=${!sc_var:-$((settle_capped_16 * diameter / 16))}
    settle_free=${!sf_var:-$settle_free_all}
    steps=${!st_var:-${STEPS:-${default_steps[$preset]}}}

    # --- 2. initial state ----------------------------------------------------------------
    mkdir -p "$pw"
    rm -f "$pw"/*.log "$pw"/*.rc "$pw"/*.load "$pw"/*.data "$pw"/*.stl "$pw"/granrot.* "$pw"/meta.json
    cap_args=()
    ((capped)) && cap_args=(--capped --liggghts-caps "$pw/liggghts_caps.stl")
    n=$(python3 "$here/make_drum.py" --name "$preset" --length "$length" --diameter "$diameter" \
        "${cap_args[@]}" --seed "$seed" \
        --lammps "$pw/lammps_initial.data" --liggghts "$pw/liggghts_initial.data")
    [[ $n == "$atoms" ]] || { echo "preset $preset: initial state has $n particles, not $atoms" >&2; exit 1; }
    log "preset $preset (L=$length D=$diameter $ends): $n particles on the FCC lattice (rho = 0.3)"

    # run_deck CODE NP TAG DATA CAPSTEPS STEPS: one segment; exit code and load into files.
    run_deck() {
        local code=$1 np=$2 tag=$3 data=$4 cap=$5 nsteps=$6 bin rc=0 screen=none
        bin=$([[ $code == lammps ]] && echo "$lmp" || echo "$liggghts")
        # LIGGGHTS's STL reader prints to the screen unchecked: -screen none crashes it.
        [[ $code == liggghts ]] && screen=/dev/null
        cut -d' ' -f1-3 /proc/loadavg > "$pw/$tag.load"
        log "$code on $np proc(s): $preset $tag ($cap capped + $nsteps steps)"
        (cd "$pw" && mpirun "${mpi_flags[@]}" -np "$np" "$bin" -in "$here/${code}_drum.in" \
            -var data "$data" -var capsteps "$cap" -var steps "$nsteps" \
            -var out "${tag}_final.data" -var kn "$kn" -var omega "$omega" \
            -var radius "$radius" -var capped "$capped" -var halflen "$halflen" \
            -var caps liggghts_caps.stl -log "$tag.log" -screen "$screen") || rc=$?
        echo "$rc" > "$pw/$tag.rc"
        ((rc == 0)) || log "$code $preset $tag failed with exit code $rc (see $pw/$tag.log)"
        return 0
    }

    for code in lammps liggghts; do
        # --- 3. settle once (not timed), then the timed segment on each process count ----
        run_deck "$code" "$settle_np" "${code}_settle" "${code}_initial.data" \
            "$settle_capped" "$settle_free"
        if [[ $(cat "$pw/${code}_settle.rc") != 0 ]]; then
            for np in $procs; do echo "settling failed" > "$pw/${code}_np$np.rc"; done
            continue
        fi
        for np in $procs; do
            run_deck "$code" "$np" "${code}_np$np" "${code}_settle_final.data" 0 "$steps"
        done
    done

    # --- 5. granrot ----------------------------------------------------------------------
    granrot_json="" granrot_cmd="" granrot_note=$granrot_skip
    if [[ -z $granrot_skip ]]; then
        args=(bench --preset "$preset" --threads "$(tr " " "," <<< "$procs")" --json)
        # Same untimed/timed split as the peers when this granrot-sim lets us set it.
        if grep -q -- '--settle' <<< "$granrot_help"; then args+=(--settle $((settle_capped + settle_free))); fi
        if grep -q -- '--steps' <<< "$granrot_help"; then args+=(--steps "$steps"); fi
        if grep -q -- '--repeat' <<< "$granrot_help"; then args+=(--repeat 1); fi
        granrot_cmd="granrot-sim ${args[*]}"
        log "$granrot_cmd"
        cut -d' ' -f1-3 /proc/loadavg > "$pw/granrot.load"
        if "$sim" "${args[@]}" > "$pw/granrot.json" 2> "$pw/granrot.err"; then
            granrot_json="$pw/granrot.json"
            granrot_note="load average before: $(cat "$pw/granrot.load")"
        else
            granrot_note="granrot-sim bench failed (see $pw/granrot.err)"
        fi
    fi

    # --- 5b. granrot's time to result ------------------------------------------------------
    ttr_json="" ttr_cmd=""
    if [[ -z $granrot_skip && $ttr_turns != 0 ]] && grep -q -- '--turns' <<< "$granrot_help"; then
        targs=(bench --preset "$preset" --threads "$settle_np" --settle $((settle_capped + settle_free))
            --turns "$ttr_turns" --dt "$(tr " " "," <<< "$ttr_dts")" --repeat "$ttr_repeat" --json)
        ttr_cmd="granrot-sim ${targs[*]}"
        log "$ttr_cmd"
        if "$sim" "${targs[@]}" > "$pw/granrot_ttr.json" 2> "$pw/granrot_ttr.err"; then
            ttr_json="$pw/granrot_ttr.json"
        else
            log "granrot-sim bench --turns failed (see $pw/granrot_ttr.err)"
        fi
    fi

    # What summarize.py needs to know about this preset.
    PRESET="$preset" LENGTH="$length" DIAMETER="$diameter" ENDS="$ends" ATOMS="$atoms" \
    SC="$settle_capped" SF="$settle_free" ST="$steps" GJ="$granrot_json" GN="$granrot_note" \
    GC="$granrot_cmd" TJ="$ttr_json" TC="$ttr_cmd" python3 - "$pw/meta.json" <<'PY'
import json, os, sys
e = os.environ
json.dump({"preset": e["PRESET"], "length": float(e["LENGTH"]), "diameter": float(e["DIAMETER"]),
           "ends": e["ENDS"], "atoms": int(e["ATOMS"]), "settle_capped": int(e["SC"]),
           "settle_free": int(e["SF"]), "steps": int(e["ST"]), "granrot_json": e["GJ"],
           "granrot_note": e["GN"], "granrot_command": e["GC"], "ttr_json": e["TJ"],
           "ttr_command": e["TC"]}, open(sys.argv[1], "w"), indent=2)
PY
done

# --- 4./6. parse, check, print, write results.json ----------------------------------------
python3 "$here/summarize.py" --work "$work" --out "$results" --procs "$procs" --presets "$presets" \
    --kn "$kn" --omega "$omega" --mpirun "mpirun ${mpi_flags[*]} -np P ($mpi_version)" \
    --version "lammps=$(version lammps)" --version "liggghts=$(version liggghts)" \
    --version "openmpi=$(dpkg-query -W -f='${Version}' openmpi-bin 2>/dev/null || echo unknown)"
