#!/usr/bin/env python3
"""Reads the peer benchmark's logs, checks each run, prints the table and writes results.json.

One directory per preset under --work (A/, J/, T/), each with the meta.json run.sh wrote.
A peer number is reported only if its run exited 0, its log has the code's own timing line
("Loop time of X on P procs for S steps with N atoms"), it kept all N atoms, and the bed
tumbled: the particles' mean x (granrot's frame) averaged over the timed segment is above
TUMBLE_MIN_MEAN_X. A bed that lies still at the bottom has |mean x| < 0.03.

results.json has one entry per preset under "presets"; when A was run, its entry's fields
(scene, peers, granrot, ratios) are also at the top level, where they were before J and T.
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


def thermo_blocks(text):
    """Rows (dicts) of each thermo table in a LAMMPS-family log, one list per run."""
    blocks, header = [], None
    for line in text.splitlines():
        words = line.split()
        if words[:2] == ["Step", "Time"]:
            header = words
            blocks.append([])
        elif header and words[:2] == ["Loop", "time"]:
            header = None
        elif header and len(words) == len(header):
            # Warnings can sit between the rows; anything that is not numbers is skipped.
            try:
                blocks[-1].append(dict(zip(header, map(float, words))))
            except ValueError:
                pass
    return blocks


def last_thermo_block(text):
    """Rows (dicts) of the last thermo table in a LAMMPS-family log."""
    blocks = thermo_blocks(text)
    return blocks[-1] if blocks else []


def key(row, name):
    # Thermo keys differ by code: LAMMPS prints c_mx, LIGGGHTS mx.
    return row.get(f"c_{name}", row.get(name))


def settle_run(work, code, atoms_expected, capped_steps):
    """What the untimed settling segment did: reported, not a condition for the numbers.

    The fall from the lattice has landed when the bed's mean z has stopped sinking by the end
    of the capped-speed phase: fall_mean_z_change_per_1000_steps (over its last >= 250 steps)
    is not clearly negative. A bed still falling at the capped speed 3 sinks by up to 15 per
    1000 steps; a landed bed is carried up the rising wall, +1.5 per 1000 steps in A.
    """
    stem = os.path.join(work, f"{code}_settle")
    text = read_text(stem + ".log") or ""
    rc_text = read_text(stem + ".rc")
    out = {"code": CODES[code],
           "exit_code": int(rc_text) if rc_text and rc_text.strip().lstrip("-").isdigit() else None}
    loops = LOOP.findall(text)
    if loops:
        out["atoms_at_end"] = int(loops[-1][3])
        out["all_atoms_kept"] = int(loops[-1][3]) == atoms_expected
    blocks = [b for b in thermo_blocks(text) if b]
    if capped_steps > 0 and blocks:
        fall = blocks[0]
        out["fall_mean_z_end"] = key(fall[-1], "mz")
        out["fall_kinetic_energy_end"] = fall[-1].get("KinEng")
        end = fall[-1]["Step"]
        before = [r for r in fall if r["Step"] <= end - 250]
        if before:
            r0 = before[-1]
            out["fall_mean_z_change_per_1000_steps"] = (
                1000 * (key(fall[-1], "mz") - key(r0, "mz")) / (end - r0["Step"]))
    if blocks:
        out["mean_x_end"] = key(blocks[-1][-1], "mx")
        out["mean_z_end"] = key(blocks[-1][-1], "mz")
    return out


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


def granrot_entry(path, note, preset):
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
    rows = [r for r in rows if r.get("scene", preset) == preset]
    if not rows:
        return {"ran": False, "note": f"{note}; no particle_steps_per_second in its output", "runs": []}
    return {"ran": True, "note": note, "runs": rows}


PAPER_DT = 0.005


def paper_turns(preset):
    """The preset's run length in Table I (model/data/table1.csv), if found."""
    path = os.path.join(os.path.dirname(__file__), "..", "..", "model", "data", "table1.csv")
    text = read_text(path) or ""
    lines = text.splitlines()
    if not lines:
        return None
    head = lines[0].split(",")
    for line in lines[1:]:
        row = dict(zip(head, line.split(",")))
        if row.get("id") == preset and row.get("turns"):
            return float(row["turns"])
    return None


def time_to_result(meta, runs, omega):
    """Seconds per turn: the peers at the paper's dt from their timed segment, granrot from
    its --turns rows (recording on); the ratios on the same core count, and the paper's
    length in hours."""
    turns = paper_turns(meta["preset"])
    steps_per_turn = 2 * math.pi / (omega * PAPER_DT)
    rows = []
    for r in runs:
        if r["ok"]:
            spt = r["loop_seconds"] / r["steps"] * steps_per_turn
            rows.append({"code": r["code"], "procs": r["procs"], "dt": PAPER_DT, "recording": False,
                         "seconds_per_turn": spt, "paper_hours": turns * spt / 3600 if turns else None})
    text = read_text(meta.get("ttr_json", "")) if meta.get("ttr_json") else None
    granrot = []
    if text:
        try:
            granrot = json.loads(text)
        except json.JSONDecodeError:
            granrot = []
    for g in granrot:
        m = g["median"]
        rows.append({"code": "granrot", "procs": m["threads"], "dt": m["dt"], "recording": m["recording"],
                     "seconds_per_turn": m["seconds_per_turn"], "rounds": g["rounds"],
                     "paired_speedup_over_first_dt": g["speedup"],
                     "paper_hours": turns * m["seconds_per_turn"] / 3600 if turns else None})
    ratios = {}
    for g in (x for x in rows if x["code"] == "granrot"):
        for r in (x for x in rows if x["code"] != "granrot" and x["procs"] == g["procs"]):
            ratios[f"{r['code']} dt {r['dt']} / granrot dt {g['dt']} on {g['procs']} core(s)"] = (
                r["seconds_per_turn"] / g["seconds_per_turn"])
    peers = [x for x in rows if x["code"] != "granrot"]
    for code in CODES.values():
        best = min((x["seconds_per_turn"] for x in peers if x["code"] == code), default=None)
        for g in (x for x in rows if x["code"] == "granrot") if best else ():
            ratios[f"{code} best dt {PAPER_DT} / granrot dt {g['dt']} on {g['procs']} thread(s)"] = (
                best / g["seconds_per_turn"])
    return {"paper_turns": turns, "command": meta.get("ttr_command", ""), "rows": rows, "ratios": ratios}


def preset_entry(work, meta, procs, kn, omega):
    """Checks, granrot rows and ratios of one preset (the fields A's results.json had)."""
    atoms = meta["atoms"]
    runs = [peer_run(work, code, n, atoms) for code in CODES for n in procs]
    granrot = granrot_entry(meta.get("granrot_json", ""), meta.get("granrot_note", ""), meta["preset"])
    if meta.get("granrot_command"):
        granrot["command"] = meta["granrot_command"]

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
    return {
        "scene": {
            "preset": meta["preset"],
            "length": meta["length"],
            "diameter": meta["diameter"],
            "ends": meta["ends"],
            "atoms": atoms,
            "kn": kn,
            "gamma_n": 5.0,
            "settle_steps_capped_speed": meta["settle_capped"],
            "settle_steps_free": meta["settle_free"],
            "timed_steps": meta["steps"],
            "dt": 0.005,
            "omega": omega,
        },
        "settle": [settle_run(work, code, atoms, meta["settle_capped"]) for code in CODES],
        "peers": runs,
        "granrot": granrot,
        "ratios": ratios,
        "time_to_result": time_to_result(meta, runs, omega),
    }


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--work", required=True, help="holds one directory per preset")
    p.add_argument("--out", required=True)
    p.add_argument("--procs", default="1 2")
    p.add_argument("--presets", default="A J T")
    p.add_argument("--kn", type=float, required=True)
    p.add_argument("--omega", type=float, required=True)
    p.add_argument("--version", action="append", default=[], help="NAME=VERSION")
    p.add_argument("--mpirun", default="")
    args = p.parse_args()

    procs = [int(x) for x in args.procs.split()]
    entries = {}
    for preset in args.presets.split():
        pw = os.path.join(args.work, preset)
        with open(os.path.join(pw, "meta.json")) as f:
            meta = json.load(f)
        entries[preset] = preset_entry(pw, meta, procs, args.kn, args.omega)

    summary = {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": {"cores": os.cpu_count(), "load_average_at_end": os.getloadavg()[0]},
        "versions": dict(v.split("=", 1) for v in args.version),
        "mpirun": args.mpirun,
        "tumble_check": f"time-averaged mean x over the timed segment > {TUMBLE_MIN_MEAN_X}",
    }
    # Readers of the A-only results.json find A where it was.
    if "A" in entries:
        summary.update(entries["A"])
    summary["presets"] = entries
    with open(args.out, "w") as f:
        json.dump(summary, f, indent=2)
        f.write("\n")

    print(f"{'preset':<6} {'code':<9} {'procs':>5} {'steps':>6} {'atoms':>6} {'loop s':>8} "
          f"{'particle-steps/s':>17} {'<x> avg':>8} {'tilt deg':>8} {'load':>5} {'cpu%':>5}  status")
    for preset, e in entries.items():
        for r in e["peers"]:
            pss = f"{r['particle_steps_per_second']:.4g}" if r["ok"] else "-"
            tilt = r.get("final_bed_tilt_degrees")
            print(f"{preset:<6} {r['code']:<9} {r['procs']:>5} {r.get('steps', '-'):>6} "
                  f"{r.get('atoms', '-'):>6} "
                  f"{r.get('loop_seconds', float('nan')):>8.2f} {pss:>17} "
                  f"{r.get('mean_x_time_average', float('nan')):>8.3f} "
                  f"{(tilt if tilt is not None else float('nan')):>8.1f} "
                  f"{r['load_average_before'] or float('nan'):>5.2f} "
                  f"{r.get('cpu_use_percent', float('nan')):>5.1f}  "
                  f"{'ok' if r['ok'] else 'NOT REPORTED: ' + '; '.join(r['problems'])}")
        for g in e["granrot"]["runs"]:
            print(f"{preset:<6} {'granrot':<9} {g.get('threads', '?'):>5} {g.get('steps', '-'):>6} "
                  f"{g.get('particles', '-'):>6} {g.get('wall_seconds', float('nan')):>8.2f} "
                  f"{g['particle_steps_per_second']:>17.4g}   (threads)")
    for preset, e in entries.items():
        for s in e["settle"]:
            dz = s.get("fall_mean_z_change_per_1000_steps")
            if dz is not None:
                print(f"{preset:<6} {s['code']:<9} settling: mean z {s['fall_mean_z_end']:.3f} at the end "
                      f"of the capped fall (changing by {dz:+.3f} per 1000 steps), "
                      f"{s.get('atoms_at_end', '?')} atoms at the end of settling")
    for preset, e in entries.items():
        if e["granrot"]["ran"]:
            for name, value in e["ratios"].items():
                print(f"ratio {preset} {name}: {value:.2f}")
            if not e["ratios"]:
                print(f"{preset}: no ratio: no peer run passed its checks")
        else:
            print(f"{preset} granrot: not run ({e['granrot']['note']})")
    for preset, e in entries.items():
        t = e["time_to_result"]
        if not any(r["code"] == "granrot" for r in t["rows"]):
            continue
        print(f"time to result, {preset} ({t['paper_turns'] or '?'} turns in Table I): "
              f"{'code':<9} {'procs':>5} {'dt':>7} {'record':>6} {'s/turn':>8} {'paper h':>8}")
        for r in t["rows"]:
            h = r["paper_hours"]
            print(f"{'':<{len(preset) + 35}}{r['code']:<9} {r['procs']:>5} {r['dt']:>7} "
                  f"{'on' if r['recording'] else 'off':>6} {r['seconds_per_turn']:>8.3f} "
                  f"{(h if h is not None else float('nan')):>8.2f}")
        for name, value in t["ratios"].items():
            print(f"time to result {preset}: {name}: {value:.2f}")
    print(f"wrote {args.out}")
    return 0 if all(r["ok"] for e in entries.values() for r in e["peers"]) else 1


if __name__ == "__main__":
    sys.exit(main())
