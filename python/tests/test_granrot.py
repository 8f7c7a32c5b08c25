"""The granrot package against the command-line tools on real runs of granrot-sim: positions
equal granrot-export's npz to the last bit, on a complete file, a truncated copy and a file
still being written; bad inputs raise granrot.RunError."""

from __future__ import annotations

import os
import pydoc
import shutil
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

import granrot
from conftest import SMALL, binary, export_npz, run_tool


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal shapes and float64 bit patterns (NaN and -0.0 included)."""
    a = np.ascontiguousarray(a, dtype=np.float64)
    b = np.ascontiguousarray(b, dtype=np.float64)
    return a.shape == b.shape and np.array_equal(a.view(np.uint64), b.view(np.uint64))


def test_positions_equal_the_npz_export_bit_for_bit(small_run: Path, small_npz: Path) -> None:
    run = granrot.open(small_run)
    z = np.load(small_npz)
    assert run.complete and not run.damage
    xyz = run.frames.positions()
    assert xyz.dtype == np.float64 and xyz.shape == z["positions"].shape
    assert xyz.shape[0] > 20 and xyz.shape[1:] == (160, 3)
    assert same_bits(xyz, z["positions"])
    assert np.array_equal(run.frames.steps, z["steps"])
    assert same_bits(run.frames.turns, z["turns"])
    # One by one, by iteration and by slicing: the same bits.
    for k, frame in enumerate(run.frames):
        assert frame.index == k and frame.step == z["steps"][k]
        assert same_bits(frame.positions, z["positions"][k])
    assert same_bits(run.frames[-1].positions, z["positions"][-1])
    assert same_bits(run.frames[np.int64(3)].positions, z["positions"][3])
    sub = run.frames[2:15:4]
    assert [f.index for f in sub] == [2, 6, 10, 14]
    assert same_bits(run.frames.positions(2, 15, 4), z["positions"][2:15:4])
    assert same_bits(run.frames.positions(-5), z["positions"][-5:])
    assert run.frames.positions(30).shape == (0, 160, 3)


def test_constants_slices_diagnostics_checkpoints(small_run: Path, small_npz: Path) -> None:
    run = granrot.open(small_run)
    z = np.load(small_npz)
    assert run.config["length"] == 12.0 and run.config["record"]["frame_every"] == 0.1
    assert run.metadata["n_particles"] == len(run.particles) == 160
    assert run.metadata["periodic"] is True
    assert np.array_equal(run.particles.species, z["species"])
    assert same_bits(run.particles.diameters, z["diameters"])
    assert np.allclose(run.particles.masses, z["diameters"] ** 3)

    s = run.slices
    assert same_bits(s.small_fraction, z["slice_small_fraction"])
    assert same_bits(s.turns, z["slice_turns"])
    assert same_bits(s.centres, z["slice_centres"])
    assert s.small_volume.shape == s.big_volume.shape == s.small_fraction.shape

    d = run.diagnostics
    n = run.message_counts["/granrot/diagnostics"]
    assert n > 0 and all(len(v) == n for v in d.values())
    assert d["contacts"].dtype == np.uint64 and d["kinetic_translational"].dtype == np.float64
    assert np.all(np.diff(d["step"].astype(np.int64)) > 0)

    c = run.checkpoints
    # Every 0.5 turn (to the step) and at the end.
    assert np.allclose([k.turn for k in c][:4], [0.5, 1.0, 1.5, 2.0], atol=1e-3)
    last = c[-1]
    assert last.positions.shape == last.velocities.shape == (160, 3)
    assert last.arithmetic == "f64"
    frame = run.frames[-1]
    assert frame.step == last.step
    # Frames are quantised to the run's precision; checkpoints keep the full f64 state.
    p = run.metadata["frame_precision"]
    dy = (frame.positions - last.positions) % 12.0  # y may be wrapped into the periodic box
    assert np.all(np.minimum(dy, 12.0 - dy) <= p / 2 + 1e-12)


def test_a_truncated_copy_reads_as_far_as_it_goes(small_run: Path, tmp_path: Path) -> None:
    data = small_run.read_bytes()
    full = granrot.open(small_run)
    z_full = full.frames.positions()
    seen = set()
    for fraction in (0.35, 0.5, 0.6):
        cut = tmp_path / f"cut{fraction}.mcap"
        cut.write_bytes(data[: int(len(data) * fraction)])
        run = granrot.open(cut)
        assert not run.complete
        assert run.readable_bytes < run.file_size
        n = len(run.frames)
        seen.add(n)
        assert 0 < n < len(full.frames)
        xyz = run.frames.positions()
        # A prefix of the complete run, and what granrot-export reads from the same copy.
        assert same_bits(xyz, z_full[:n])
        z = np.load(export_npz(cut, tmp_path / f"cut{fraction}.npz"))
        assert same_bits(xyz, z["positions"])
    assert len(seen) > 1, "the cuts should fall into different chunks"
    # Cut before the first frame's chunk: metadata and particles, no frames.
    cut = tmp_path / "early.mcap"
    cut.write_bytes(data[: int(len(data) * 0.15)])
    run = granrot.open(cut)
    assert len(run.frames) == 0 == len(run) and list(run.frames) == [] and run
    assert run.frames.positions().shape == (0, 160, 3)


def test_a_file_still_being_written(tmp_path: Path) -> None:
    path = tmp_path / "growing.mcap"
    # Long enough to outlast the test; a checkpoint (and so a flushed chunk) every turn.
    sim = subprocess.Popen(
        [str(binary("granrot-sim")), *SMALL, "--turns", "2000", "--checkpoint-every", "1",
         "-o", str(path)],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )
    try:
        deadline = time.monotonic() + 120
        run = None
        while time.monotonic() < deadline:
            if path.exists():
                try:
                    run = granrot.open(path)
                    if len(run.frames) >= 3:
                        break
                except granrot.RunError:
                    pass  # the header is not flushed yet
            time.sleep(0.2)
        assert run is not None and len(run.frames) >= 3, "no frames were flushed in time"
        assert sim.poll() is None, "granrot-sim ended before the test"
        assert not run.complete and run.being_written
        xyz = run.frames.positions()
        n = len(run.frames)
        # granrot-export reads the same growing file (by then maybe further): same bits.
        z = np.load(export_npz(path, tmp_path / "growing.npz"))
        assert z["positions"].shape[0] >= n
        assert same_bits(xyz, z["positions"][:n])
    finally:
        sim.send_signal(signal.SIGTERM)
        code = sim.wait(timeout=60)
    assert code == 130, sim.stderr.read().decode() if sim.stderr else code
    done = granrot.open(path)
    assert done.complete and not done.being_written
    assert len(done.frames) >= n
    assert same_bits(done.frames.positions(stop=n), xyz)


def test_bad_paths_and_files_raise_run_error(tmp_path: Path, small_run: Path) -> None:
    assert issubclass(granrot.RunError, OSError)
    with pytest.raises(granrot.RunError, match="No such file"):
        granrot.open(tmp_path / "missing.mcap")
    with pytest.raises(OSError):
        granrot.open(tmp_path)  # a folder
    text = tmp_path / "notes.mcap"
    text.write_text("not a run file\n")
    with pytest.raises(granrot.RunError, match="not an MCAP file"):
        granrot.open(text)
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(granrot.RunError):
        granrot.open(empty)
    # MCAP magic, then garbage: no metadata can be found, and nothing panics.
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(small_run.read_bytes()[:8] + os.urandom(4096))
    with pytest.raises(granrot.RunError, match="metadata"):
        granrot.open(junk)
    with pytest.raises(TypeError):
        granrot.open(None)  # type: ignore[arg-type]


def test_corrupt_chunks_are_skipped_and_reported(small_run: Path, tmp_path: Path) -> None:
    data = bytearray(small_run.read_bytes())
    # Damage bytes in the middle of the file: inside some chunk's compressed data.
    mid = len(data) // 2
    data[mid : mid + 64] = bytes(64)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.warns(granrot.DamageWarning, match="corrupt chunk"):
        run = granrot.open(bad)
        n = len(run.frames)
        xyz = run.frames.positions()
    assert 0 < n <= len(granrot.open(small_run).frames)
    assert xyz.shape[0] == n
    assert run.damage and "corrupt chunk" in str(run.damage[0])


def test_index_and_argument_errors(small_run: Path) -> None:
    frames = granrot.open(small_run).frames
    with pytest.raises(IndexError):
        frames[len(frames)]
    with pytest.raises(IndexError):
        frames[-len(frames) - 1]
    with pytest.raises(TypeError):
        frames["0"]  # type: ignore[call-overload]
    with pytest.raises(ValueError):
        frames.positions(every=0)


def test_help_and_stubs() -> None:
    text = pydoc.render_doc(granrot.open, renderer=pydoc.plaintext)
    assert "RunError" in text and "complete" in text and "Example" in text
    assert "(F, N, 3)" in (granrot.Frames.positions.__doc__ or "")
    pkg = Path(granrot.__file__).parent
    assert (pkg / "py.typed").exists() and (pkg / "_granrot.pyi").exists()
    assert granrot.__version__


def test_context_manager_and_repr(small_run: Path) -> None:
    with granrot.open(small_run) as run:
        assert "N = 160" in repr(run) and f"{len(run.frames)} frames of 160" in repr(run.frames)
    tmp = small_run.with_name("copy.mcap")
    shutil.copy(small_run, tmp)
    with granrot.open(tmp) as run:
        pass
    assert repr(run) == "<granrot.Run: closed>"
    with pytest.raises(ValueError, match="closed"):
        run.frames
    tmp.unlink()


def test_info_agrees(small_run: Path) -> None:
    import json

    info = json.loads(run_tool("granrot-info", small_run, "--json").stdout)
    run = granrot.open(small_run)
    assert info["complete"] == run.complete
    assert info["message_counts"]["/granrot/frame"] == len(run.frames)
    assert info["particle_count"] == len(run.particles)


def test_a_resumed_run_reads_as_the_unbroken_one(small_run: Path, tmp_path: Path) -> None:
    """The same 2 turns in two pieces: found from the last piece, or listed, they give the
    unbroken run's frames and slices; pieces that do not chain raise RunError."""
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    run_tool(
        "granrot-sim", *SMALL, "--turns", "0.8", "--frame-every", "0.1",
        "--checkpoint-every", "0.5", "-o", a,
    )
    run_tool("granrot-sim", "--resume", a, "--turns", "2", "-q", "-o", b)
    whole = granrot.open(small_run)
    for run in (granrot.open(b), granrot.open([a, b])):
        assert run.pieces == [str(a), str(b)]
        assert len(run.frames) == len(whole.frames)
        assert np.array_equal(run.frames.positions(), whole.frames.positions())
        assert np.array_equal(run.slices.small_fraction, whole.slices.small_fraction)
    assert granrot.open(b, alone=True).pieces == [str(b)]
    with pytest.raises(granrot.RunError, match="not pieces of one run|does not hold|run of its own"):
        granrot.open([small_run, a])
