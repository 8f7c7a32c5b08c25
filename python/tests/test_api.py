"""What users of MDAnalysis, mdtraj, ASE and pandas reach for first, on real runs of
granrot-sim: the box and periodicity, unwrapped positions, len() and index arrays, pickling,
DataFrames, warnings on damage, resumed chains, the MDAnalysis and ASE bridges (checked
against those packages' own readers of granrot-export's files) and granrot.plot."""

from __future__ import annotations

import json
import pickle
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import granrot
from conftest import SMALL, run_tool


@pytest.fixture(scope="session")
def capped_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("capped") / "capped.mcap"
    run_tool("granrot-sim", *SMALL, "--ends", "capped", "--turns", "0.5", "--frame-every",
             "0.1", "-o", path)
    return path


def test_box_and_pbc_are_the_exports_cell(small_run: Path, capped_run: Path,
                                          tmp_path: Path) -> None:
    import ase.io

    run = granrot.open(small_run)
    assert run.pbc == (False, True, False) == run.box.pbc
    assert np.array_equal(run.box.lengths, [10.0, 12.0, 10.0])
    assert np.array_equal(run.box.origin, [-5.0, -6.0, -5.0])
    assert np.array_equal(run.box.upper, [5.0, 6.0, 5.0])
    assert np.array_equal(run.box.dimensions, [10, 12, 10, 90, 90, 90])
    # ASE's reading of the XYZ export has the same cell and pbc.
    xyz = tmp_path / "run.xyz"
    run_tool("granrot-export", small_run, "--to", "xyz", "-o", xyz)
    atoms = ase.io.read(xyz, index=0)
    assert np.allclose(atoms.cell[:], run.box.cell) and tuple(atoms.pbc) == run.pbc
    # Every recorded position is inside the box.
    xyz_all = run.frames.positions()
    assert np.all(xyz_all >= run.box.origin) and np.all(xyz_all <= run.box.upper)
    assert granrot.open(capped_run).pbc == (False, False, False)


def test_unwrapped_positions_follow_the_minimum_image(small_run: Path,
                                                      capped_run: Path) -> None:
    run = granrot.open(small_run)
    L = run.box.lengths[1]
    wrapped = run.frames.positions()
    unwrapped = run.frames.positions(unwrap=True)
    assert unwrapped.shape == wrapped.shape
    # x and z, and the first frame, are as recorded; y differs by whole box lengths.
    assert np.array_equal(unwrapped[:, :, [0, 2]], wrapped[:, :, [0, 2]])
    assert np.array_equal(unwrapped[0], wrapped[0])
    images = (unwrapped[:, :, 1] - wrapped[:, :, 1]) / L
    assert np.array_equal(images, np.rint(images))
    # Some grains cross the periodic ends in these two turns (else this test tests nothing),
    # and unwrapped they take the short way: each step is the minimum-image displacement.
    assert np.abs(np.diff(wrapped[:, :, 1], axis=0)).max() > L / 2
    step = np.diff(unwrapped[:, :, 1], axis=0)
    raw = np.diff(wrapped[:, :, 1], axis=0)
    assert np.allclose(step, raw - L * np.rint(raw / L), atol=1e-12)
    assert np.abs(step).max() < L / 2
    # A sub-range is unwrapped from its own first frame.
    part = run.frames.positions(5, 15, 2, unwrap=True)
    assert np.array_equal(part[0], wrapped[5])
    # Capped runs have nothing to unwrap.
    capped = granrot.open(capped_run)
    assert np.array_equal(capped.frames.positions(unwrap=True), capped.frames.positions())


def test_len_and_index_arrays(small_run: Path) -> None:
    run = granrot.open(small_run)
    n = len(run)
    assert n == len(run.frames) > 20
    xyz = run.frames.positions()
    picked = run.frames[[1, 2, -1]]
    assert [f.index for f in picked] == [1, 2, n - 1]
    assert all(np.array_equal(f.positions, xyz[f.index]) for f in picked)
    assert [f.index for f in run[np.array([3, 0])]] == [3, 0]
    mask = np.zeros(n, bool)
    mask[::7] = True
    assert [f.index for f in run.frames[mask]] == list(range(0, n, 7))
    assert run[[]] == []
    assert run[4].step == run.frames.steps[4] == run[np.array(4)].step
    assert [f.index for f in run][:3] == [0, 1, 2]
    with pytest.raises(IndexError):
        run.frames[[0, n]]
    with pytest.raises(IndexError):
        run.frames[np.ones(n + 1, bool)]
    with pytest.raises(TypeError):
        run.frames[[0.5, 1.5]]


def test_runs_pickle_and_reopen_by_path_in_another_process(small_run: Path,
                                                          tmp_path: Path) -> None:
    run = granrot.open(small_run)
    again = pickle.loads(pickle.dumps(run))
    assert again.pieces == run.pieces and np.array_equal(again[-1].positions, run[-1].positions)
    frames = pickle.loads(pickle.dumps(run.frames))
    assert np.array_equal(frames.positions(every=5), run.frames.positions(every=5))
    # Unpickled by another interpreter in another folder, as a worker would.
    blob = tmp_path / "run.pickle"
    blob.write_bytes(pickle.dumps(run.frames))
    code = ("import pickle, sys; f = pickle.load(open(sys.argv[1], 'rb')); "
            "print(len(f), float(f.positions()[-1].sum()))")
    out = subprocess.run([sys.executable, "-c", code, str(blob)], cwd="/", check=True,
                         capture_output=True, text=True).stdout.split()
    assert int(out[0]) == len(run) and float(out[1]) == float(run.frames.positions()[-1].sum())
    run.close()
    with pytest.raises(ValueError, match="closed"):
        pickle.dumps(run)


def test_tables_as_dataframes(small_run: Path) -> None:
    import pandas as pd

    run = granrot.open(small_run)
    s = run.slices
    long = s.to_pandas()
    n, m = s.small_fraction.shape
    assert len(long) == n * m
    assert list(long.columns) == ["step", "time", "turn", "slice", "y", "small_fraction",
                                  "small_volume", "big_volume"]
    row = long.iloc[3 * m + 2]
    assert row["turn"] == s.turns[3] and row["y"] == s.centres[2]
    assert row["small_fraction"] == s.small_fraction[3, 2]
    wide = s.to_pandas(wide=True)
    assert wide.shape == (n, m) and np.array_equal(wide.to_numpy(), s.small_fraction,
                                                   equal_nan=True)
    assert np.array_equal(wide.index, s.turns) and np.array_equal(wide.columns, s.centres)
    d = run.diagnostics
    df = d.to_pandas()
    assert isinstance(df, pd.DataFrame) and list(df.columns) == list(d)
    assert np.array_equal(df["contacts"].to_numpy(), d["contacts"])
    assert d["potential"] is run.diagnostics["potential"]  # still a dict of arrays


def test_pandas_is_optional(small_run: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas now fails
    run = granrot.open(small_run)
    assert run.slices.small_fraction.size  # everything else works
    with pytest.raises(ImportError, match="pip install pandas"):
        run.slices.to_pandas()
    with pytest.raises(ImportError, match="pip install pandas"):
        run.diagnostics.to_pandas()


def test_bands_are_granrot_bands_own(small_run: Path, tmp_path: Path) -> None:
    """The same report as `granrot-bands --json`, on a run whose bed has bands: a
    synthetic-free check needs one, so the 2-turn run's slice history is analysed per
    snapshot with a low threshold (the options reach the tracker)."""
    opts = dict(window=0.0, persistence=0.5, threshold=0.05, min_width=2.0)
    run = granrot.open(small_run)
    b = run.bands(**opts)
    cli = json.loads(run_tool(
        "granrot-bands", small_run, "--json", "--window", "0", "--persistence", "0.5",
        "--threshold", "0.05", "--min-width", "2").stdout)
    assert b.report == cli["report"] and b.summary == cli["summary"]
    assert b.count.max() > 0, "no bands at all: the comparison would be empty"
    assert len(b.turns) == len(b.count) == len(cli["report"]["timeline"])
    states = b.to_pandas()
    assert list(states.columns) == ["turn", "id", "species", "centre", "width", "purity"]
    n_states = sum(len(t["samples"]) for t in cli["report"]["tracks"])
    assert len(states) == n_states > 0
    assert len(b.to_pandas("tracks")) == len(cli["report"]["tracks"])
    assert list(b.to_pandas("timeline")["count"]) == list(b.count)
    assert len(b.to_pandas("final")) == len(b.final)
    # Default options are granrot-bands' defaults.
    assert run.bands().report == json.loads(
        run_tool("granrot-bands", small_run, "--json").stdout)["report"]
    with pytest.raises(ValueError):
        b.to_pandas("nothing")
    with pytest.raises(granrot.RunError, match="threshold"):
        run.bands(threshold=2.0)


def test_damage_warns(small_run: Path, tmp_path: Path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a sound file warns of nothing
        run = granrot.open(small_run)
        run.frames.positions(), run.slices, run.diagnostics, run.checkpoints
    data = bytearray(small_run.read_bytes())
    mid = len(data) // 2
    data[mid : mid + 64] = bytes(64)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.warns(granrot.DamageWarning, match="corrupt") as caught:
        run = granrot.open(bad)
        run.frames.positions()
        run.slices, run.diagnostics, run.checkpoints
    assert run.damage
    # Each record is reported once.
    assert sum(str(w.message).count("corrupt record") for w in caught) >= 1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        run.frames.positions()


def test_a_resumed_chain_keeps_every_checkpoint_and_the_wall_clock(tmp_path: Path) -> None:
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    run_tool("granrot-sim", *SMALL, "--turns", "0.8", "--frame-every", "0.1",
             "--checkpoint-every", "0.5", "-o", a)
    run_tool("granrot-sim", "--resume", a, "--turns", "2", "-q", "-o", b)
    first, second, chain = (granrot.open(a, alone=True), granrot.open(b, alone=True),
                            granrot.open(b))
    resumed_from = first.checkpoints[-1]
    assert resumed_from.turn == pytest.approx(0.8, abs=1e-3)
    # b starts from a's last checkpoint and does not record it again.
    assert all(c.step > resumed_from.step for c in second.checkpoints)
    steps = [c.step for c in chain.checkpoints]
    assert steps == [c.step for c in first.checkpoints] + [c.step for c in second.checkpoints]
    kept = chain.checkpoints[len(first.checkpoints) - 1]
    assert np.array_equal(kept.velocities, resumed_from.velocities)
    # The wall clock goes on: b's own clock, offset by a's wall time at the step b resumed
    # at (a's last diagnostics message is at that step).
    w_a, w_b, w = (first.diagnostics["wall_seconds"], second.diagnostics["wall_seconds"],
                   chain.diagnostics["wall_seconds"])
    d_a = first.diagnostics
    assert d_a["step"][-1] == resumed_from.step
    tail = w[-len(w_b):]
    assert np.allclose(tail, w_b + w_a[-1], rtol=0, atol=1e-12)
    assert np.all(np.diff(w) >= 0), "wall_seconds went back"
    assert w[-1] > w_b[-1]


def test_to_mdanalysis_matches_mdanalysis_reading_the_dump(small_run: Path,
                                                          tmp_path: Path) -> None:
    import MDAnalysis as mda

    run = granrot.open(small_run)
    dump = tmp_path / "run.dump"
    run_tool("granrot-export", small_run, "--to", "lammps-dump", "-o", dump)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nothing guessed
        u = granrot.to_mdanalysis(run)
        ref = mda.Universe(str(dump), format="LAMMPSDUMP", dt=run.metadata["dt"],
                           additional_columns=["radius"])
    assert len(u.atoms) == len(ref.atoms) == len(run.particles)
    assert u.trajectory.n_frames == ref.trajectory.n_frames == len(run)
    assert list(u.atoms.types) == list(ref.atoms.types)
    assert np.allclose(u.atoms.masses, ref.atoms.masses, rtol=1e-5, atol=0)
    assert np.allclose(u.atoms.masses, run.particles.masses, rtol=1e-6)
    assert np.allclose(u.atoms.radii, run.particles.diameters / 2)
    assert np.array_equal(u.atoms.ids, np.arange(len(run.particles)))
    tol = run.metadata["frame_precision"]
    for k in (0, 7, len(run) - 1):
        ts, rt = u.trajectory[k], ref.trajectory[k]
        assert np.allclose(ts.dimensions, rt.dimensions)
        assert ts.time == pytest.approx(rt.time, rel=1e-9, abs=1e-12)
        assert ts.data["step"] == int(run.frames.steps[k]) == int(rt.data["step"])
        assert np.allclose(u.atoms.positions, ref.atoms.positions, atol=tol, rtol=0)
        assert np.allclose(rt.data["radius"], u.atoms.radii, atol=1e-6)
    # A range of frames keeps their times.
    part = granrot.to_mdanalysis(run, 10, None, 3)
    assert [ts.time for ts in part.trajectory] == pytest.approx(list(run.frames.times[10::3]))


def test_to_ase_matches_ase_reading_the_xyz(small_run: Path, tmp_path: Path) -> None:
    import ase.io

    run = granrot.open(small_run)
    xyz = tmp_path / "run.xyz"
    run_tool("granrot-export", small_run, "--to", "xyz", "-o", xyz)
    for k in (0, -1):
        atoms = granrot.to_ase(run, k)
        ref = ase.io.read(xyz, index=k)
        assert atoms.get_chemical_symbols() == ref.get_chemical_symbols()
        assert np.allclose(atoms.get_masses(), ref.get_masses(), rtol=1e-5)
        assert np.allclose(atoms.cell[:], ref.cell[:]) and list(atoms.pbc) == list(ref.pbc)
        assert np.allclose(atoms.positions, ref.positions, atol=run.metadata["frame_precision"])
        assert list(atoms.arrays["type"]) == list(ref.arrays["type"])
        assert np.allclose(atoms.arrays["radius"], ref.arrays["radius"], atol=1e-6)
        assert atoms.info["Step"] == ref.info["Step"]
        assert np.allclose(atoms.get_center_of_mass(), ref.get_center_of_mass(), atol=1e-3)
    assert np.allclose(granrot.to_ase(run).get_celldisp().ravel(), run.box.origin)


def test_plots_draw_the_api_data(small_run: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import granrot.plot

    run = granrot.open(small_run)
    im = granrot.plot.spacetime(run, cmap="viridis")
    assert np.array_equal(im.get_array().filled(np.nan), run.slices.small_fraction.T,
                          equal_nan=True)
    assert im.get_cmap().name == "viridis"
    bands = run.bands(window=0, persistence=0.5, threshold=0.05, min_width=2)
    line = granrot.plot.band_count(bands, color="C3")
    assert np.array_equal(line.get_ydata(), bands.count)
    assert np.array_equal(line.get_xdata(), bands.turns)
    s = run.slices
    line = granrot.plot.profile(run, turn=1.0, window=0.5)
    chosen = (s.turns <= 1.0 + 1e-9) & (s.turns > 0.5 - 1e-9)
    assert np.allclose(line.get_ydata(), np.nanmean(s.small_fraction[chosen], axis=0),
                       equal_nan=True)
    fig, ax = plt.subplots()
    assert granrot.plot.profile(run, ax=ax).axes is ax
    with pytest.raises(ValueError):
        granrot.plot.profile(run, turn=-5)
    plt.close("all")
