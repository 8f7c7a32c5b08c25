"""Runs as the objects of MDAnalysis and ASE: :func:`to_mdanalysis` and :func:`to_ase`.

Neither package is installed with granrot; each function imports its own and says how to
install it when it is missing.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from . import Run

#: Type names of the species codes, as in the exports (XYZ type, LAMMPS type label).
TYPE_NAMES = np.array(["small", "big"], dtype=object)


def _require(module: str, package: str, what: str) -> Any:
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise ImportError(
            f"{what} needs {package}, which granrot does not install: "
            f"python3 -m pip install {package}"
        ) from None


def to_mdanalysis(
    run: Run, start: int | None = None, stop: int | None = None, every: int = 1
) -> Any:
    """The run's frames ``start:stop:every`` as an MDAnalysis ``Universe`` held in memory.

    One atom per grain, in particle-id order: ``ids`` (the run's ids, from 0), ``types``
    and ``names`` (``small``, ``big``), ``masses`` (m = d^3), ``radii`` (d / 2), one residue
    and one segment. The trajectory (a ``MemoryReader``) has the frames' positions,
    ``ts.dimensions`` = ``run.box.dimensions`` ([D, L, D, 90, 90, 90]) and ``ts.time`` in
    the simulation's time units (``ts.data["turn"]``, ``ts.data["step"]`` as well).

    Positions are shifted by ``-run.box.origin`` = (D/2, L/2, D/2) into MDAnalysis's box
    ``[0, D] x [0, L] x [0, D]``, as MDAnalysis's own LAMMPS reader does with the dump; add
    ``run.box.origin`` to get granrot's coordinates back. MDAnalysis treats a box as
    periodic along all three axes: only y is (``run.pbc``), so for distances across the
    cylinder pass ``box=None``, or keep to the axis.
    """
    mda = _require("MDAnalysis", "MDAnalysis", "to_mdanalysis()")
    from MDAnalysis.coordinates.memory import MemoryReader

    frames = run.frames
    r = range(*slice(start, stop, every).indices(len(frames)))
    if not r:
        raise ValueError(f"no frames in {start}:{stop}:{every} of {len(frames)}")
    xyz = frames.positions(start, stop, every) - run.box.origin
    times = frames.times[r.start : r.stop : r.step]
    p = run.particles
    n = len(p)
    u = mda.Universe.empty(n, n_residues=1, n_segments=1, atom_resindex=np.zeros(n, int),
                           trajectory=False)
    u.add_TopologyAttr("ids", np.arange(n))
    u.add_TopologyAttr("types", TYPE_NAMES[p.species])
    u.add_TopologyAttr("names", TYPE_NAMES[p.species])
    u.add_TopologyAttr("masses", p.masses)
    u.add_TopologyAttr("radii", p.diameters / 2)
    u.add_TopologyAttr("resids", [1])
    u.add_TopologyAttr("segids", ["DRUM"])
    turns = frames.turns[r.start : r.stop : r.step]
    steps = frames.steps[r.start : r.stop : r.step]
    dt = float(np.diff(times).mean()) if len(times) > 1 else 0.0
    u.load_new(xyz.astype(np.float32), format=_stamped_reader(), order="fac",
               dimensions=np.tile(run.box.dimensions, (len(times), 1)), dt=dt)
    u.trajectory.stamps = (times, turns, steps)
    u.trajectory[0]
    return u


def _stamped_reader() -> type:
    """MDAnalysis's MemoryReader whose frames keep their recorded times (its own clock is
    frame x dt, and frames need not be evenly spaced: a resumed run), with the turn and
    step in ``ts.data``."""
    global _STAMPED
    if _STAMPED is None:
        from MDAnalysis.coordinates.memory import MemoryReader

        class StampedMemoryReader(MemoryReader):  # no `format`: not registered as a reader
            stamps: tuple[Any, Any, Any] | None = None

            def _stamp(self, ts: Any) -> Any:
                if self.stamps is not None and ts.frame >= 0:
                    times, turns, steps = self.stamps
                    ts.time = float(times[ts.frame])
                    ts.data["turn"] = float(turns[ts.frame])
                    ts.data["step"] = int(steps[ts.frame])
                return ts

            def _read_next_timestep(self, ts: Any = None) -> Any:
                return self._stamp(super()._read_next_timestep(ts))

            def copy(self) -> Any:
                new = super().copy()
                new.stamps = self.stamps
                new[self.ts.frame]
                return new

        _STAMPED = StampedMemoryReader
    return _STAMPED


_STAMPED: type | None = None


def to_ase(run: Run, frame: int = -1) -> Any:
    """Frame ``frame`` of the run (an index into ``run.frames``) as ASE ``Atoms``, like
    ``ase.io.read`` gives from ``granrot-export --to xyz``: dummy atoms ``X`` (grains are
    not elements) with ``get_masses()`` = d^3, ``cell`` = ``run.box.cell`` (diag(D, L, D)),
    ``pbc`` = ``run.pbc``, ``celldisp`` = ``run.box.origin``, positions in granrot's
    coordinates, ``arrays["type"]`` (``small``, ``big``), ``arrays["radius"]``,
    ``arrays["id"]``, and ``info`` Time, Turn and Step.
    """
    ase = _require("ase", "ase", "to_ase()")
    f = run.frames[frame]
    p = run.particles
    n = len(p)
    box = run.box
    atoms = ase.Atoms(
        symbols=["X"] * n,
        positions=f.positions,
        masses=p.masses,
        cell=box.cell,
        pbc=box.pbc,
        celldisp=box.origin,
    )
    atoms.new_array("type", TYPE_NAMES[p.species].astype(str))
    atoms.new_array("radius", p.diameters / 2)
    atoms.new_array("id", np.arange(n))
    atoms.info.update({"Time": f.time, "Turn": f.turn, "Step": f.step})
    return atoms
