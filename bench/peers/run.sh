#!/usr/bin/env bash
# Times granrot's preset-A drum in LAMMPS and LIGGGHTS (Debian packages) and, when the
# release build of granrot-sim has a `bench` subcommand, in granrot too; prints
# particle-steps per second per code and process count, and the ratios granrot / peer.
# Writes $RESULTS (bench/peers/results.json); scratch files go to $PEERS_WORK (bench/peers/work).
#
# Settings (environment): KN (normal stiffness, 432), SETTLE_CAPPED and SETTLE_FREE (untimed
# settling steps with and without the speed cap, 1200 + 800), STEPS (timed steps, 5000),
# PROCS (process counts, "1 2"), SEED (initial state, 1), SKIP_GRANROT=1 to leave it out,
# OMEGA (drum angular velocity, 0.5; OMEGA=0 shows the tumble check failing).
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/../.." && pwd)
work=${PEERS_WORK:-$here/work}
results=${RESULTS:-$here/results.json}
kn=${KN:-432}
settle_capped=${SETTLE_CAPPED:-1200}
settle_free=${SETTLE_FREE:-800}
steps=${STEPS:-5000}
procs=${PROCS:-"1 2"}
seed=${SEED:-1}
omega=${OMEGA:-0.5}
atoms=4664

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

# --- 2. initial state --------------------------------------------------------------------
mkdir -p "$work"
rm -f "$work"/*.log "$work"/*.rc "$work"/*.load "$work"/*.data "$work"/granrot.json
n=$(python3 "$here/make_drum.py" --seed "$seed" \
    --lammps "$work/lammps_initial.data" --liggghts "$work/liggghts_initial.data")
[[ $n == "$atoms" ]] || { echo "initial state has $n particles, not $atoms" >&2; exit 1; }
log "initial state: $n particles on the FCC lattice (rho = 0.3)"

# run_deck CODE DECK NP TAG DATA CAPSTEPS STEPS: one segment; exit code and load into files.
run_deck() {
    local code=$1 deck=$2 np=$3 tag=$4 data=$5 cap=$6 nsteps=$7 bin rc=0
    bin=$([[ $code == lammps ]] && echo "$lmp" || echo "$liggghts")
    cut -d' ' -f1-3 /proc/loadavg > "$work/$tag.load"
    log "$code on $np proc(s): $tag ($cap capped + $nsteps steps)"
    (cd "$work" && mpirun "${mpi_flags[@]}" -np "$np" "$bin" -in "$here/$deck" \
        -var data "$data" -var capsteps "$cap" -var steps "$nsteps" \
        -var out "${tag}_final.data" -var kn "$kn" -var omega "$omega" -log "$tag.log" -screen none) || rc=$?
    echo "$rc" > "$work/$tag.rc"
    ((rc == 0)) || log "$code $tag failed with exit code $rc (see $work/$tag.log)"
    return 0
}

settle_np=$(tr ' ' '\n' <<< "$procs" | sort -n | tail -n1)
for code in lammps liggghts; do
    # --- 3. settle once (not timed), then the timed segment on each process count --------
    run_deck "$code" "${code}_drum.in" "$settle_np" "${code}_settle" "${code}_initial.data" \
        "$settle_capped" "$settle_free"
    if [[ $(cat "$work/${code}_settle.rc") != 0 ]]; then
        for np in $procs; do echo "settling failed" > "$work/${code}_np$np.rc"; done
        continue
    fi
    for np in $procs; do
        run_deck "$code" "${code}_drum.in" "$np" "${code}_np$np" "${code}_settle_final.data" 0 "$steps"
    done
done

# --- 5. granrot --------------------------------------------------------------------------
granrot_json=""
granrot_cmd=""
sim="$root/target/release/granrot-sim"
if [[ ${SKIP_GRANROT:-0} == 1 ]]; then
    granrot_note="skipped (SKIP_GRANROT=1)"
elif [[ $omega != 0.5 ]]; then
    granrot_note="skipped: OMEGA=$omega is not preset A's drum"
elif [[ ! -x $sim ]]; then
    granrot_note="target/release/granrot-sim does not exist (cargo build --release -p granrot-sim)"
elif ! help=$("$sim" bench --help 2>&1); then
    granrot_note="target/release/granrot-sim has no working 'bench' subcommand"
else
    args=(bench --preset A --threads "$(tr " " "," <<< "$procs")" --json)
    # Same untimed/timed split as the peers when this granrot-sim lets us set it.
    if grep -q -- '--settle' <<< "$help"; then args+=(--settle $((settle_capped + settle_free))); fi
    if grep -q -- '--steps' <<< "$help"; then args+=(--steps "$steps"); fi
    if grep -q -- '--repeat' <<< "$help"; then args+=(--repeat 1); fi
    granrot_cmd="granrot-sim ${args[*]}"
    log "$granrot_cmd"
    cut -d' ' -f1-3 /proc/loadavg > "$work/granrot.load"
    if "$sim" "${args[@]}" > "$work/granrot.json" 2> "$work/granrot.err"; then
        granrot_json="$work/granrot.json"
        granrot_note="load average before: $(cat "$work/granrot.load")"
    else
        granrot_note="granrot-sim bench failed (see $work/granrot.err)"
    fi
fi

# --- 4./6. parse, check, print, write results.json ----------------------------------------
python3 "$here/summarize.py" --work "$work" --out "$results" --procs "$procs" \
    --atoms "$atoms" --kn "$kn" --omega "$omega" --settle-capped "$settle_capped" --settle-free "$settle_free" \
    --steps "$steps" --granrot-json "$granrot_json" --granrot-note "$granrot_note" \
    --granrot-command "$granrot_cmd" --mpirun "mpirun ${mpi_flags[*]} -np P ($mpi_version)" \
    --version "lammps=$(version lammps)" --version "liggghts=$(version liggghts)" \
    --version "openmpi=$(dpkg-query -W -f='${Version}' openmpi-bin 2>/dev/null || echo unknown)"
