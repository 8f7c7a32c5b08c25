"""The Python package's twin of tests/tests/flip.rs: one flipped byte costs at most its record.

A small run file gets one byte flipped at a time (every record header byte and a sample of
the rest), and the package, under a 1 GiB address-space limit, opens it, reads the run's
parameters unchanged, reads every frame, slice and checkpoint outside a damaged chunk, and
lists in ``run.damage`` whatever it lost. The reading runs in a child process so that the
limit, and any crash, stay out of pytest's.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from conftest import run_tool

CHILD = r"""
import json, resource, sys
resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30))
import granrot

def contents(path):
    run = granrot.open(path, alone=True)
    return {
        "metadata": run.metadata,
        "config": run.config,
        "particles": run.particles.species.tolist(),
        "frames": len(run.frames),
        "positions": run.frames.positions().shape[0],
        "slices": int(run.slices.small_fraction.shape[0]),
        "checkpoints": len(run.checkpoints),
        "damage": [str(d) for d in run.damage],
    }

original, flipped, offsets = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
want = contents(original)
data = bytearray(open(original, "rb").read())
out = []
for at in offsets:
    x = 1 + (at * 37 % 255)
    data[at] ^= x
    open(flipped, "wb").write(data)
    data[at] ^= x
    try:
        got = contents(flipped)
    except granrot.RunError as e:
        out.append({"at": at, "refused": str(e)})
        continue
    problems = [k for k in ("metadata", "config", "particles") if got[k] != want[k]]
    lost = [k for k in ("frames", "slices", "checkpoints") if got[k] < want[k]]
    if got["positions"] != got["frames"]:
        problems.append("positions")
    if lost and not got["damage"]:
        problems.append("lost without a warning: " + ",".join(lost))
    if problems:
        out.append({"at": at, "problems": problems})
print(json.dumps(out))
"""


def records(data: bytes) -> list[tuple[int, int, int]]:
    out, pos = [], 8
    while pos + 9 <= len(data):
        length = int.from_bytes(data[pos + 1 : pos + 9], "little")
        out.append((data[pos], pos, pos + 9 + length))
        if data[pos] == 0x02:
            break
        pos += 9 + length
    return out


def test_one_flipped_byte_costs_at_most_its_record(tmp_path: Path) -> None:
    original = tmp_path / "run.mcap"
    run_tool(
        "granrot-sim", "--preset", "A", "--length", "8", "--diameter", "6", "--turns", "0.03",
        "--threads", "1", "--checkpoint-every", "0.01", "--frame-every", "0.005", "-q",
        "-o", original,
    )
    data = original.read_bytes()
    layout = records(data)
    assert sum(1 for r in layout if r[0] == 0x06) >= 4
    # The magic, every record header, and every 53rd byte of the rest.
    offsets = sorted(
        set(range(8))
        | {at for _, start, _ in layout for at in range(start, start + 9)}
        | set(range(0, len(data), 53))
        | set(range(len(data) - 37, len(data)))
    )
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    child = subprocess.run(
        [sys.executable, "-c", CHILD, str(original), str(tmp_path / "f.mcap"), json.dumps(offsets)],
        capture_output=True, text=True, timeout=600, env=env,
    )
    assert child.returncode == 0, f"the reader died: {child.returncode}\n{child.stderr[-2000:]}"
    failures = json.loads(child.stdout)
    assert failures == [], failures[:5]
    assert len(offsets) > 500
