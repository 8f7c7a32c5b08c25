"""Fixtures: the built granrot binaries and short real runs made with them.

The binaries are looked up in $GRANROT_BIN, else $CARGO_TARGET_DIR/release, else the
workspace's target/release; build them first with
`cargo build --release -p granrot-sim -p granrot-tools --bins` (CI builds the workspace).
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# A drum of 160 grains: two turns take well under a second. Checkpoints every half turn
# flush a chunk each, so the file has several chunks to cut between.
SMALL = ["--length", "12", "--diameter", "10", "--density", "0.3", "--threads", "1", "-q"]


def bin_dir() -> Path:
    if "GRANROT_BIN" in os.environ:
        return Path(os.environ["GRANROT_BIN"])
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return target / "release"


def binary(name: str) -> Path:
    p = bin_dir() / name
    if not p.exists():
        pytest.fail(
            f"{p} is not built: run `cargo build --release -p granrot-sim -p granrot-tools "
            "--bins` first (or set GRANROT_BIN)"
        )
    return p


def run_tool(name: str, *args: str | os.PathLike[str]) -> subprocess.CompletedProcess[str]:
    out = subprocess.run(
        [str(binary(name)), *map(str, args)], capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, f"{name} {args}: exit {out.returncode}\n{out.stderr}"
    return out


@pytest.fixture(scope="session")
def small_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A complete 2-turn run: frames every 0.1 turn, checkpoints every 0.5 turn."""
    path = tmp_path_factory.mktemp("run") / "small.mcap"
    run_tool(
        "granrot-sim", *SMALL, "--turns", "2", "--frame-every", "0.1",
        "--checkpoint-every", "0.5", "-o", path,
    )
    return path


def export_npz(run: Path, out: Path) -> Path:
    run_tool("granrot-export", run, "--to", "npz", "-o", out)
    return out


@pytest.fixture(scope="session")
def small_npz(small_run: Path) -> Path:
    return export_npz(small_run, small_run.with_suffix(".npz"))
