#!/usr/bin/env python3
"""How long all positions of a run take to reach numpy: `run.frames.positions()` of the
granrot package against `granrot-export --to npz` followed by `numpy.load`.

A benchmark, not a test: it prints the best of --repeat timings of each way and checks
that both give the same bits. Make the run first, e.g. (run A, 60 turns):

    target/release/granrot-sim --preset A --turns 60 -o a.mcap
    python3 python/bench/positions.py a.mcap --bin target/release

usage: positions.py RUN.mcap [--bin DIR] [--repeat K]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import tempfile
import time

import numpy as np

import granrot


def best(fn, repeat: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run")
    ap.add_argument("--bin", default=os.path.join("target", "release"),
                    help="folder holding granrot-export (default target/release)")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    def package():
        return granrot.open(args.run).frames.positions()

    with tempfile.TemporaryDirectory() as tmp:
        npz = os.path.join(tmp, "run.npz")

        def export():
            subprocess.run([os.path.join(args.bin, "granrot-export"), args.run, "--to", "npz",
                            "-o", npz], check=True, capture_output=True)
            with np.load(npz) as z:
                return z["positions"]

        t_pkg, a = best(package, args.repeat)
        t_exp, b = best(export, args.repeat)
        npz_bytes = os.path.getsize(npz)
    same = a.shape == b.shape and np.array_equal(a.view(np.uint64), b.view(np.uint64))
    frames, n, _ = a.shape
    print(f"run: {args.run}, {frames} frames x {n} particles ({a.nbytes / 1e6:.1f} MB of float64)")
    print(f"granrot.open(...).frames.positions(): {t_pkg:.3f} s (best of {args.repeat})")
    print(f"granrot-export --to npz + numpy.load: {t_exp:.3f} s (best of {args.repeat}; "
          f"npz {npz_bytes / 1e6:.1f} MB)")
    print(f"ratio: {t_exp / t_pkg:.1f}x; same bits: {same}")
    if not same:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
