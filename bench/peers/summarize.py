#!/usr/bin/env python3
"""Reads the peer benchmark's logs, checks each run, prints the table and writes results.json.

A peer number is reported only if its run exited 0, its log has the code's own timing line
("Loop time of X on P procs for S steps with N atoms"), it kept all N atoms, and the bed
tumbled: the particles' mean x (granrot's frame) averaged over the timed segment is above
TUMBLE_MIN_MEAN_X. A bed that lies still at the bottom has |mean x| < 0.03.
"""

import argparse
import datetime
import json
import math
import os
import re
import sys

LOOP = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")
# LAMMPS (not LIGGGHTS) says how much CPU its ranks got: the sign of a shared machine.
CPU_USE = re.compile(r"([0-9.]+)% CPU use with")
TUMBLE_MIN_MEAN_X = 0.5
CODES = {"lammps": "LAMMPS", "liggghts": "LIGGGHTS"}


def last_thermo_block(text):
    """Rows (dicts) of the last thermo table in a LAMMPS-family log."""
    rows, header = [], None
    for line in text.splitlines():
        words = line.split()
        if words[:2] == ["Step", "Time"]:
            header, rows = words, []
        elif header and words[:2] == ["Loop", "time"]:
            header = None
        elif header and len(words) == len(header):
            # Warnings can sit between the rows; anything that is not numbers is skipped.
            try:
                rows.append(dict(zip(header, map(float, words))))
            except ValueError:
                pass
    return rows


def bed_tilt_degrees(path, frame):
    """Angle of the bed's cross-section major axis from +x towards +z, granrot's frame.

    For a bed filling a fifth of the cross-section the major axis runs along the free
    surface, so this is the surface's tilt: positive when the surface rises towards +x.
    """
    xs, zs, section = [], [], None
    with open(path) as f:
        for line in f:
            words = line.split()
            if not words:
                continue
            if words[0].isalpha():
                section = words[0]
                continue
            if section == "Atoms" and len(words) >= 7:
                x, y, z = map(float, words[4:7])
                xs.append(x if frame == "y" else -y)
                zs.append(z)
    if not xs:
        return None, 0
    n = len(xs)
    mx, mz = sum(xs) / n, sum(zs) / n
    cxx = sum((x - mx) ** 2 for x in xs) / n
    czz = sum((z - mz) ** 2 for z in zs) / n
    cxz = sum((x - mx) * (z - mz) for x, z in zip(xs, zs)) / n
    angle = 0.5 * math.degrees(math.atan2(2 * cxz, cxx - czz))
    return angle, n


def read_text(path):
    try:
        with open(path, errors="replace") as f:
            return f.read()
    except OSError:
        return None


def peer_run(work, code, procs, atoms_expected):
    stem = os.path.join(work, f"{code}_np{procs}")
    run = {"code": CODES[code], "procs": procs}
    rc_text = read_text(stem + ".rc")
    run["exit_code"] = int(rc_text) if rc_text and rc_text.strip().lstrip("-").isdigit() else None
    load = read_text(stem + ".load")
    run["load_average_before"] = float(load.split()[0]) if load else None
    text = read_text(stem + ".log")
    problems = []
    if run["exit_code"] is None:
        problems.append(rc_text.strip() if rc_text else "no exit code recorded")
    elif run["exit_code"] != 0:
        problems.append(f"exit code {run['exit_code']}")
    if text is None:
        problems.append("no log")
        text = ""
    if "ERROR" in text:
        problems.append("log has ERROR: " + next(l for l in text.splitlines() if "ERROR" in l).strip())
    loops = LOOP.findall(text)
    if loops:
        seconds, p, steps, atoms = loops[-1]
        run.update(loop_seconds=float(seconds), steps=int(steps), atoms=int(atoms))
        if int(p) != procs:
            problems.append(f"ran on {p} procs, not {procs}")
        if int(atoms) != atoms_expected:
            problems.append(f"{atoms} atoms at the end, not {atoms_expected}")
    else:
        problems.append("no 'Loop time' line")
    cpu = CPU_USE.findall(text)
    if cpu:
        run["cpu_use_percent"] = float(cpu[-1])
    rows = last_thermo_block(text)
    if rows:
        # Thermo keys differ by code: LAMMPS prints c_mx, LIGGGHTS mx.
        key = lambda r, k: r.get(f"c_{k}", r.get(k))
        mean_x = [key(r, "mx") for r in rows]
        run["mean_x_start"] = mean_x[0]
        run["mean_x_end"] = mean_x[-1]
        run["mean_x_time_average"] = sum(mean_x) / len(mean_x)
        run["mean_z_time_average"] = sum(key(r, "mz") for r in rows) / len(rows)
        if run["mean_x_time_average"] <= TUMBLE_MIN_MEAN_X:
            problems.append(
                f"bed did not tumble: time-averaged mean x {run['mean_x_time_average']:.3f}"
                f" <= {TUMBLE_MIN_MEAN_X}"
            )
    else:
        problems.append("no thermo rows")
    final = stem + "_final.data"
    if os.path.exists(final):
        tilt, n = bed_tilt_degrees(final, "y" if code == "lammps" else "x")
        run["final_bed_tilt_degrees"] = tilt
        if n != atoms_expected:
            problems.append(f"final data file holds {n} atoms")
    else:
        problems.append("no final data file")
    run["ok"] = not problems
    run["problems"] = problems
    if run["ok"]:
        run["particle_steps_per_second"] = run["atoms"] * run["steps"] / run["loop_seconds"]
    return run


def granrot_entry(path, note):
    if not path:
        return {"ran": False, "note": note, "runs": []}
    text = read_text(path) or ""
    start = min((i for i in (text.find("["), text.find("{")) if i >= 0), default=-1)
    try:
        data = json.loads(text[start:]) if start >= 0 else None
    except json.JSONDecodeError as e:
        return {"ran": False, "note": f"{note}; could not parse its JSON: {e}", "runs": []}
    rows = data if isinstance(data, list) else [data]
    rows = [r for r in rows if isinstance(r, dict) and "particle_steps_per_second" in r]
    rows = [r for r in rows if r.get("scene", "A") == "A"]
    if not rows:
        return {"ran": False, "note": f"{note}; no particle_steps_per_second in its output", "runs": []}
    return {"ran": True, "note": note, "runs": rows}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--work", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--procs", default="1 2")
    p.add_argument("--atoms", type=int, required=True)
    p.add_argument("--kn", type=float, required=True)
    p.add_argument("--omega", type=float, required=True)
    p.add_argument("--settle-capped", type=int, required=True)
    p.add_argument("--settle-free", type=int, required=True)
    p.add_argument("--steps", type=int, required=True)
    p.add_argument("--granrot-json", default="")
    p.add_argument("--granrot-note", default="")
    p.add_argument("--granrot-command", default="")
    p.add_argument("--version", action="append", default=[], help="NAME=VERSION")
    p.add_argument("--mpirun", default="")
    args = p.parse_args()

    procs = [int(x) for x in args.procs.split()]
    runs = [peer_run(args.work, code, n, args.atoms) for code in CODES for n in procs]
    granrot = granrot_entry(args.granrot_json, args.granrot_note)
    if args.granrot_command:
        granrot["command"] = args.granrot_command

    ratios = {}
    ok_peers = [r for r in runs if r["ok"]]
    for g in granrot["runs"]:
        for r in ok_peers:
            if r["procs"] == g.get("threads"):
                ratios[f"granrot/{r['code']} on {r['procs']} core(s)"] = (
                    g["particle_steps_per_second"] / r["particle_steps_per_second"]
                )
    if granrot["runs"]:
        best = max(g["particle_steps_per_second"] for g in granrot["runs"])
        for code in CODES.values():
            peer = [r["particle_steps_per_second"] for r in ok_peers if r["code"] == code]
            if peer:
                ratios[f"granrot best/{code} best"] = best / max(peer)

    summary = {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": {"cores": os.cpu_count(), "load_average_at_end": os.getloadavg()[0]},
        "versions": dict(v.split("=", 1) for v in args.version),
        "mpirun": args.mpirun,
        "scene": {
            "preset": "A",
            "atoms": args.atoms,
            "kn": args.kn,
            "gamma_n": 5.0,
            "settle_steps_capped_speed": args.settle_capped,
            "settle_steps_free": args.settle_free,
            "timed_steps": args.steps,
            "dt": 0.005,
            "omega": args.omega,
        },
        "tumble_check": f"time-averaged mean x over the timed segment > {TUMBLE_MIN_MEAN_X}",
        "peers": runs,
        "granrot": granrot,
        "ratios": ratios,
    }
    with open(args.out, "w") as f:
        json.dump(summary, f, indent=2)
        f.write("\n")

    print(f"{'code':<9} {'procs':>5} {'steps':>6} {'atoms':>6} {'loop s':>8} "
          f"{'particle-steps/s':>17} {'<x> avg':>8} {'tilt deg':>8} {'load':>5} {'cpu%':>5}  status")
    for r in runs:
        pss = f"{r['particle_steps_per_second']:.4g}" if r["ok"] else "-"
        tilt = r.get("final_bed_tilt_degrees")
        print(f"{r['code']:<9} {r['procs']:>5} {r.get('steps', '-'):>6} {r.get('atoms', '-'):>6} "
              f"{r.get('loop_seconds', float('nan')):>8.2f} {pss:>17} "
              f"{r.get('mean_x_time_average', float('nan')):>8.3f} "
              f"{(tilt if tilt is not None else float('nan')):>8.1f} "
              f"{r['load_average_before'] or float('nan'):>5.2f} "
              f"{r.get('cpu_use_percent', float('nan')):>5.1f}  "
              f"{'ok' if r['ok'] else 'NOT REPORTED: ' + '; '.join(r['problems'])}")
    for g in granrot["runs"]:
        print(f"{'granrot':<9} {g.get('threads', '?'):>5} {g.get('steps', '-'):>6} "
              f"{g.get('particles', '-'):>6} {g.get('wall_seconds', float('nan')):>8.2f} "
              f"{g['particle_steps_per_second']:>17.4g}   (threads)")
    if granrot["ran"]:
        for name, value in ratios.items():
            print(f"ratio {name}: {value:.2f}")
        if not ratios:
            print("no ratio: no peer run passed its checks")
    else:
        print(f"granrot: not run ({granrot['note']})")
    print(f"wrote {args.out}")
    return 0 if all(r["ok"] for r in runs) else 1


if __name__ == "__main__":
    sys.exit(main())
