"""Read granrot run files (MCAP) into numpy arrays.

A run file is read by granrot's own Rust reader (the ``schemas`` crate, the same one the
command-line tools use), so positions come out exactly as ``granrot-export`` writes them,
and files cut short or still being written are read up to their last complete chunk::

    import granrot

    run = granrot.open("a.mcap")
    run.config["omega"], run.complete         # configuration; False if cut short
    run.particles.species, run.particles.diameters
    len(run.frames), run.frames[-1].positions  # (N, 3) float64, particle-id order
    xyz = run.frames.positions(every=10)       # (F, N, 3), built in Rust
    run.slices.small_fraction                  # (snapshots, slices)
    run.diagnostics["kinetic_translational"]   # 1-D arrays, one per field
    run.checkpoints[-1].velocities             # full f64 state
    run.box.dimensions, run.pbc                # [D, L, D, 90, 90, 90], (False, True, False)
    run.frames.positions(unwrap=True)          # y continued across the periodic ends
    run.slices.to_pandas(), run.bands().to_pandas()   # pandas DataFrames
    granrot.to_mdanalysis(run), granrot.to_ase(run, -1)   # MDAnalysis Universe, ASE Atoms

Units are the simulation's reduced units: length = nominal small diameter, mass = d^3,
time such that g = 5; the cylinder axis is y, centred on the origin, gravity along -z.
Errors are raised as :class:`RunError` (an ``OSError``) with the reader's message.
"""

from __future__ import annotations

import json
import operator
import os
import tomllib
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, overload

import numpy as np
import numpy.typing as npt

from ._granrot import Reader as _Reader
from ._granrot import RunError, __version__

__all__ = [
    "open",
    "Run",
    "Box",
    "Frames",
    "Frame",
    "Particles",
    "Slices",
    "Diagnostics",
    "Bands",
    "Checkpoint",
    "Damage",
    "DamageWarning",
    "RunError",
    "to_mdanalysis",
    "to_ase",
    "__version__",
]


class DamageWarning(UserWarning):
    """A run file has corrupt records that the reader skipped (see ``run.damage``)."""


def _caller_level() -> int:
    """The ``stacklevel`` of the first caller outside this package, which a warning names."""
    import sys

    here = os.path.dirname(os.path.abspath(__file__))
    frame, level = sys._getframe(1), 1
    while frame is not None and os.path.dirname(os.path.abspath(frame.f_code.co_filename)) == here:
        frame, level = frame.f_back, level + 1
    return level


def _pandas() -> Any:
    """pandas, which only the ``to_pandas`` methods need."""
    try:
        import pandas
    except ImportError:
        raise ImportError(
            "to_pandas() needs pandas, which granrot does not install: "
            "python3 -m pip install pandas"
        ) from None
    return pandas

# A batch of frames decoded at once while iterating: one call into Rust per batch, and a
# bounded amount of memory however long the run.
_BATCH_BYTES = 32 << 20


@dataclass(frozen=True)
class Particles:
    """Per-particle constants, indexed by particle id."""

    species: npt.NDArray[np.uint8]
    """0 = small, 1 = big."""
    diameters: npt.NDArray[np.float64]
    """Diameter in small-particle diameters."""

    @property
    def masses(self) -> npt.NDArray[np.float64]:
        """m = d^3, the model's mass (density 1 in units of the small diameter)."""
        return self.diameters**3

    def __len__(self) -> int:
        return len(self.species)


@dataclass(frozen=True)
class Box:
    """The container's bounding box, the simulation cell of the exports: ``[-D/2, D/2] x
    [-L/2, L/2] x [-D/2, D/2]``, periodic along the axis y for periodic runs. It does not
    move: the cylinder turns inside it, so every frame has this box."""

    origin: npt.NDArray[np.float64]
    """Lower corner (x, y, z)."""
    lengths: npt.NDArray[np.float64]
    """Edge lengths (D, L, D)."""
    pbc: tuple[bool, bool, bool]
    """Periodic along x, y, z: (False, True, False) for periodic runs, else all False."""

    @property
    def dimensions(self) -> npt.NDArray[np.float64]:
        """MDAnalysis's ``u.dimensions``: [D, L, D, 90, 90, 90]."""
        return np.concatenate([self.lengths, [90.0, 90.0, 90.0]])

    @property
    def cell(self) -> npt.NDArray[np.float64]:
        """ASE's ``atoms.cell``: the 3 x 3 matrix of cell vectors, diag(D, L, D)."""
        return np.diag(self.lengths)

    @property
    def upper(self) -> npt.NDArray[np.float64]:
        """Upper corner (x, y, z)."""
        return self.origin + self.lengths


@dataclass(frozen=True)
class Frame:
    """One recorded configuration."""

    index: int
    """Position of the frame in ``run.frames``."""
    step: int
    time: float
    """Simulated time (reduced units)."""
    turn: float
    """Cylinder turns, time * omega / (2 pi)."""
    positions: npt.NDArray[np.float64]
    """(N, 3) float64 in particle-id order, within frame_precision / 2 of the simulation."""


@dataclass(frozen=True)
class Slices:
    """The axial concentration history: one row per snapshot, one column per slice."""

    steps: npt.NDArray[np.uint64]
    times: npt.NDArray[np.float64]
    turns: npt.NDArray[np.float64]
    centres: npt.NDArray[np.float64]
    """Slice centres along the axis y."""
    y_min: float
    slice_width: float
    small_fraction: npt.NDArray[np.float64]
    """Small-particle volume / particle volume per slice; NaN where a slice is empty."""
    small_volume: npt.NDArray[np.float64]
    big_volume: npt.NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.steps)

    def to_pandas(self, wide: bool = False) -> Any:
        """The snapshots as a pandas DataFrame (pandas is needed, not installed with granrot).

        Long form (default): one row per snapshot and slice, columns step, time, turn,
        slice (its index), y (its centre), small_fraction, small_volume, big_volume.
        ``wide=True``: the small fraction as a snapshots x slices table, indexed by turn,
        one column per slice centre y (the space-time diagram's matrix).
        """
        pd = _pandas()
        if wide:
            return pd.DataFrame(
                self.small_fraction,
                index=pd.Index(self.turns, name="turn"),
                columns=pd.Index(self.centres, name="y"),
            )
        n, m = self.small_fraction.shape if self.small_fraction.ndim == 2 else (0, 0)
        return pd.DataFrame(
            {
                "step": np.repeat(self.steps, m),
                "time": np.repeat(self.times, m),
                "turn": np.repeat(self.turns, m),
                "slice": np.tile(np.arange(m), n),
                "y": np.tile(self.centres, n),
                "small_fraction": self.small_fraction.reshape(-1),
                "small_volume": self.small_volume.reshape(-1),
                "big_volume": self.big_volume.reshape(-1),
            }
        )


class Diagnostics(dict[str, npt.NDArray[Any]]):
    """One 1-D array per field of the diagnostics messages (a dict, as before), with
    :meth:`to_pandas`."""

    def to_pandas(self) -> Any:
        """The diagnostics as a pandas DataFrame, one row per message and one column per
        field (pandas is needed, not installed with granrot)."""
        return _pandas().DataFrame(dict(self))


@dataclass(frozen=True)
class Bands:
    """The bands of a run as ``granrot-bands`` finds and tracks them (the same code):
    see :meth:`Run.bands`. Lengths in small-particle diameters, times in turns."""

    summary: dict[str, Any]
    """Table I's view: initial, final_count, min, max, table ("8 -> 6"), stable_from_turn,
    final_wavelength."""
    report: dict[str, Any]
    """Everything ``granrot-bands --json`` reports: tracks, counts, transitions, timeline,
    drift, final_bands, grid, params."""
    turns: npt.NDArray[np.float64] = field(repr=False)
    """Turns of the timeline's samples."""
    count: npt.NDArray[np.int64] = field(repr=False)
    """Bands at each sample (0 when the bed is mixed or uniform)."""

    @property
    def final(self) -> list[dict[str, Any]]:
        """The bands at the end: id, species, centre, width, purity, contrast, ..."""
        return list(self.report["final_bands"])

    def to_pandas(self, what: str = "states") -> Any:
        """A pandas DataFrame (pandas is needed, not installed with granrot) of:

        - ``"states"``: every track's sampled states, one row per (turn, band): turn, id,
          species, centre, width, purity (``granrot-bands --csv``);
        - ``"tracks"``: one row per track: id, species, start_turn, end_turn, mean_width,
          mean_purity, travel, parents, children;
        - ``"timeline"``: one row per sample: turn, count, offset, wavelength;
        - ``"final"``: the final bands.
        """
        pd = _pandas()
        if what == "states":
            rows = [
                {"turn": s["turn"], "id": t["id"], "species": t["species"],
                 "centre": s["centre"], "width": s["width"], "purity": s["purity"]}
                for t in self.report["tracks"]
                for s in t["samples"]
            ]
            cols = ["turn", "id", "species", "centre", "width", "purity"]
            df = pd.DataFrame(rows, columns=cols)
            return df.sort_values(["turn", "id"], kind="stable").reset_index(drop=True)
        if what == "tracks":
            cols = ["id", "species", "start_turn", "end_turn", "mean_width", "mean_purity",
                    "travel", "parents", "children"]
            return pd.DataFrame([{c: t[c] for c in cols} for t in self.report["tracks"]],
                                columns=cols)
        if what == "timeline":
            rows = [
                {"turn": s["turn"], "count": s["count"], "offset": s["offset"],
                 "wavelength": (s.get("wavelength") or {}).get("wavelength")}
                for s in self.report["timeline"]
            ]
            return pd.DataFrame(rows, columns=["turn", "count", "offset", "wavelength"])
        if what == "final":
            return pd.DataFrame(self.final)
        raise ValueError(f"what must be states, tracks, timeline or final, not {what!r}")


@dataclass(frozen=True)
class Checkpoint:
    """Full f64 state of the run at one step (arrays (N, 3) in particle-id order)."""

    step: int
    time: float
    turn: float
    positions: npt.NDArray[np.float64]
    velocities: npt.NDArray[np.float64]
    angular_velocities: npt.NDArray[np.float64]
    accelerations: npt.NDArray[np.float64]
    angular_accelerations: npt.NDArray[np.float64]
    rng_state: npt.NDArray[np.uint64]
    rebuilds: int
    """Neighbour-list rebuilds so far."""
    arithmetic: str
    """"f64" or "f32": the arithmetic of the run's force loop."""


@dataclass(frozen=True)
class Damage:
    """A corrupt record that the reader skipped: a chunk (its messages are lost), or a record
    whose content was read from its copy (the summary, the run's parameters)."""

    offset: int
    """Byte offset of the record in the file."""
    what: str
    """Which record: "chunk", "summary", "granrot.run metadata record", ..."""
    reason: str
    lost: dict[str, int]
    """Messages it held, per topic, when the file's indexes say."""
    message: str

    def __str__(self) -> str:
        return self.message


def _range(n: int, start: int | None, stop: int | None, every: int) -> range:
    if not isinstance(every, int) or every < 1:
        raise ValueError(f"every must be a positive integer, not {every!r}")
    return range(*slice(start, stop, every).indices(n))


def _unwrap_y(xyz: npt.NDArray[np.float64], length: float) -> npt.NDArray[np.float64]:
    """Continues y across the periodic ends: each frame's y minus the whole box lengths
    that the minimum-image displacements from the frame before add up to."""
    if len(xyz) < 2:
        return xyz
    y = xyz[:, :, 1]
    jumps = np.rint(np.diff(y, axis=0) / length)
    shift = np.concatenate([np.zeros_like(y[:1]), np.cumsum(jumps, axis=0)])
    out = xyz.copy()
    out[:, :, 1] = y - length * shift
    return out


def _indices(n: int, key: Any) -> list[int] | None:
    """Frame indices of a list, array or boolean mask (negative indices allowed); None if
    ``key`` is none of these."""
    if isinstance(key, (str, bytes)) or not isinstance(key, (Sequence, np.ndarray)):
        return None
    a = np.asarray(key)
    if a.ndim == 0:
        return None  # a 0-d array: one index (operator.index takes it)
    if a.dtype == bool:
        if a.shape != (n,):
            raise IndexError(f"a boolean mask of {a.shape} for {n} frames")
        return [int(k) for k in np.flatnonzero(a)]
    if a.size == 0:
        return []
    if a.ndim != 1 or not np.issubdtype(a.dtype, np.integer):
        raise TypeError(f"frame indices must be integers, not {a.dtype} of shape {a.shape}")
    out = []
    for k in a.tolist():
        if k < -n or k >= n:
            raise IndexError(f"frame {k} out of range (the run has {n} frames)")
        out.append(k % n)
    return out


class Frames(Sequence[Frame]):
    """The position frames of a run, in file order: ``len()``, indexing (negative indices,
    slices, lists and integer arrays of indices, boolean masks), iteration, and
    :meth:`positions` for many frames as one array.

    Only frames the reader can decode are listed (a delta frame whose keyframe was in a
    corrupt chunk is left out). ``steps``, ``times`` and ``turns`` are known without
    decoding any positions. Frames pickle as their run (reopened by path).
    """

    def __init__(self, reader: _Reader, run: Run | None = None) -> None:
        self._reader = reader
        self._run = run
        table = reader.frame_table()
        self.steps: npt.NDArray[np.uint64] = table["steps"]
        self.times: npt.NDArray[np.float64] = table["times"]
        self.turns: npt.NDArray[np.float64] = table["turns"]
        self.counts: npt.NDArray[np.uint32] = table["counts"]
        """Particles per frame."""
        self.orphaned: int = table["orphaned"]
        """Delta frames left out because their keyframe is lost."""
        # The width of an empty selection: the frames' count, else the run's.
        self._n = int(self.counts[0]) if len(self.counts) else reader.metadata()["n_particles"]
        self._checked()

    def _checked(self) -> None:
        if self._run is not None:
            self._run._warn_damage()

    def __len__(self) -> int:
        return len(self.steps)

    def __reduce__(self) -> tuple[Any, ...]:
        if self._run is None:
            raise TypeError("these frames have no run to reopen")
        return (operator.attrgetter("frames"), (self._run,))

    def _frame(self, i: int, positions: npt.NDArray[np.float64]) -> Frame:
        return Frame(
            index=i,
            step=int(self.steps[i]),
            time=float(self.times[i]),
            turn=float(self.turns[i]),
            positions=positions,
        )

    @overload
    def __getitem__(self, i: int) -> Frame: ...
    @overload
    def __getitem__(self, i: slice | Sequence[int] | npt.NDArray[Any]) -> list[Frame]: ...
    def __getitem__(
        self, i: int | slice | Sequence[int] | npt.NDArray[Any]
    ) -> Frame | list[Frame]:
        if isinstance(i, slice):
            r = _range(len(self), i.start, i.stop, 1 if i.step is None else i.step)
            if not r:
                return []
            block = self._reader.positions(r.start, r.stop, r.step)
            self._checked()
            return [self._frame(k, block[j]) for j, k in enumerate(r)]
        many = _indices(len(self), i)
        if many is not None:
            return [self[k] for k in many]
        try:
            k = operator.index(i)  # type: ignore[arg-type]
        except TypeError:
            raise TypeError(
                "frame indices must be integers, slices, lists or arrays of integers or "
                f"boolean masks, not {type(i).__name__}"
            ) from None
        n = len(self)
        if k < -n or k >= n:
            raise IndexError(f"frame {i} out of range (the run has {n} frames)")
        k %= n
        _, _, _, positions = self._reader.frame(k)
        self._checked()
        return self._frame(k, positions)

    def __iter__(self) -> Iterator[Frame]:
        n = len(self)
        if n == 0:
            return
        per = max(1, _BATCH_BYTES // max(1, 24 * int(self.counts.max())))
        for start in range(0, n, per):
            stop = min(n, start + per)
            block = self._reader.positions(start, stop, 1)
            self._checked()
            for j in range(stop - start):
                yield self._frame(start + j, block[j])

    def positions(
        self,
        start: int | None = None,
        stop: int | None = None,
        every: int = 1,
        unwrap: bool = False,
    ) -> npt.NDArray[np.float64]:
        """Positions of frames ``start:stop:every`` (Python slice rules, negative indices
        allowed) as one (F, N, 3) float64 array, decoded and assembled in Rust.

        Every frame in the range must have the same particle count. The frames taken are
        ``frames.steps[start:stop:every]`` (and likewise ``times``, ``turns``).

        ``unwrap=True`` continues y (the periodic axis) across the box's ends, as
        MDAnalysis's and mdtraj's unwrapping do: the first frame taken is as recorded
        (inside the box), and each later one adds to it each grain's displacement from the
        frame before by the minimum image. That is right while no grain moves half the
        box length L/2 along the axis between two frames taken (grains creep along the
        axis by far less than a diameter per turn). x and z are never wrapped; for runs
        with capped ends nothing changes.
        """
        r = _range(len(self), start, stop, every)
        if not r:
            return np.empty((0, self._n, 3), dtype=np.float64)
        xyz = self._reader.positions(r.start, r.stop, r.step)
        self._checked()
        if unwrap:
            m = self._reader.metadata()
            if m["periodic"]:
                xyz = _unwrap_y(xyz, float(m["length"]))
        return xyz

    def __repr__(self) -> str:
        if not len(self):
            return "<granrot.Frames: none>"
        return (
            f"<granrot.Frames: {len(self)} frames of {int(self.counts[0])} particles, "
            f"turns {self.turns[0]:.3f} .. {self.turns[-1]:.3f}>"
        )


class Run:
    """A granrot run file opened for reading; see :func:`open`.

    Attributes are read from the file when first used and then kept (the file is mapped
    once, at opening: a file still being written is seen as it was then; open it again to
    see more).
    """

    def __init__(
        self,
        path: str | os.PathLike[str] | Sequence[str | os.PathLike[str]],
        alone: bool = False,
    ) -> None:
        paths = [path] if isinstance(path, (str, os.PathLike)) else list(path)
        names = [os.fspath(p) for p in paths]
        self._open: _Reader | None = _Reader(names, alone)
        # What reopens the run elsewhere (a pickle sent to another process).
        self._args = ([os.path.abspath(p) for p in names], alone)
        self._cache: dict[str, Any] = {}
        self._warned = 0
        self._warn_damage()

    def _warn_damage(self) -> None:
        """Warns (DamageWarning) of corrupt records found since the last warning."""
        if self._open is None:
            return
        damage = self._open.damage()
        if len(damage) > self._warned:
            new = damage[self._warned :]
            self._warned = len(damage)
            lost = "; ".join(d["message"] for d in new[:3])
            more = f" (and {len(new) - 3} more)" if len(new) > 3 else ""
            warnings.warn(
                f"{self._open.path}: {len(new)} corrupt record(s) skipped: {lost}{more}; "
                "run.damage lists them",
                DamageWarning,
                stacklevel=_caller_level(),
            )

    def __reduce__(self) -> tuple[Any, ...]:
        """A run pickles as the paths of its files: unpickling opens them again (so it
        can go to multiprocessing or dask workers that see the same files)."""
        if self._open is None:
            raise ValueError("a closed run cannot be pickled")
        return (Run, self._args)

    @property
    def _reader(self) -> _Reader:
        if self._open is None:
            raise ValueError("the run was closed")
        return self._open

    def _cached(self, name: str, make: Any) -> Any:
        if name not in self._cache:
            self._cache[name] = make()
        return self._cache[name]

    @property
    def path(self) -> str:
        """The run's last file."""
        return self._reader.path

    @property
    def pieces(self) -> list[str]:
        """The run's files, oldest first: one, unless the run was stopped and resumed
        (``granrot-sim --resume a.mcap -o b.mcap``), when the pieces are read as one run."""
        return self._reader.pieces

    @property
    def complete(self) -> bool:
        """True when the writer finished (summary and footer present). False for a file
        cut short or still being written: it is read up to its last complete chunk."""
        return self._reader.complete

    @property
    def being_written(self) -> bool:
        """True while a granrot-sim process holds the file's writer lock (checked now)."""
        return self._reader.being_written()

    @property
    def file_size(self) -> int:
        return self._reader.file_size

    @property
    def readable_bytes(self) -> int:
        """Bytes from the start that could be read (less than file_size when cut short)."""
        return self._reader.readable_bytes

    @property
    def damage(self) -> list[Damage]:
        """Corrupt chunks skipped so far (empty for a sound file). A chunk's checksum is
        checked when it is first decompressed, so this can grow as more is read."""
        return [Damage(**d) for d in self._reader.damage()]

    @property
    def box(self) -> Box:
        """The container's box (see :class:`Box`); the same for every frame."""

        def make() -> Box:
            m = self.metadata
            lengths = np.array([m["diameter"], m["length"], m["diameter"]], dtype=np.float64)
            return Box(origin=-lengths / 2, lengths=lengths, pbc=self.pbc)

        return self._cached("box", make)

    @property
    def pbc(self) -> tuple[bool, bool, bool]:
        """Periodic along (x, y, z): only the axis y, and only for runs with periodic ends."""
        return (False, bool(self.metadata["periodic"]), False)

    @property
    def metadata(self) -> dict[str, Any]:
        """The ``granrot.run`` metadata record: name, n_particles, length, diameter,
        periodic, omega, dt, big_diameter, seed, steps_per_turn, slice_width,
        frame_precision, granrot_version, and other keys (as text) under "extra"."""
        return self._cached("metadata", self._reader.metadata)

    @property
    def config(self) -> dict[str, Any]:
        """The run configuration (the ``run.toml`` attachment: every parameter, with the
        recording settings under "record"), as ``granrot-sim --print-config`` prints it.
        Without that attachment, the metadata record."""

        def make() -> dict[str, Any]:
            text = self._reader.run_toml()
            if text is None:
                return dict(self.metadata)
            return tomllib.loads(text)

        return self._cached("config", make)

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages per topic, as the file's index counts them."""
        return self._reader.message_counts()

    @property
    def particles(self) -> Particles:
        """Species and diameters per particle id."""

        def make() -> Particles:
            p = self._reader.particles()
            if p is None:
                raise RunError(f"{self.path}: the file has no /granrot/particles message")
            return Particles(species=p[0], diameters=p[1])

        return self._cached("particles", make)

    @property
    def frames(self) -> Frames:
        """The position frames (see :class:`Frames`)."""
        return self._cached("frames", lambda: Frames(self._reader, self))

    def __len__(self) -> int:
        """The number of frames, ``len(run.frames)``."""
        return len(self.frames)

    def __bool__(self) -> bool:
        """A run is true even without frames (``len(run) == 0``, e.g. cut short early)."""
        return True

    @overload
    def __getitem__(self, i: int) -> Frame: ...
    @overload
    def __getitem__(self, i: slice | Sequence[int] | npt.NDArray[Any]) -> list[Frame]: ...
    def __getitem__(
        self, i: int | slice | Sequence[int] | npt.NDArray[Any]
    ) -> Frame | list[Frame]:
        """``run[i]`` is ``run.frames[i]`` (integers, slices, index lists and arrays, masks)."""
        return self.frames[i]

    def __iter__(self) -> Iterator[Frame]:
        """Iterates over the frames, as ``for ts in u.trajectory`` in MDAnalysis."""
        return iter(self.frames)

    def _read(self, make: Any) -> Any:
        out = make()
        self._warn_damage()
        return out

    @property
    def slices(self) -> Slices:
        """The slice snapshots (see :class:`Slices`)."""
        return self._cached("slices", lambda: self._read(lambda: Slices(**self._reader.slices())))

    @property
    def diagnostics(self) -> Diagnostics:
        """One 1-D array per field of the diagnostics messages: step, time, turn,
        kinetic_translational, kinetic_rotational, potential (energies), max_overlap,
        mean_overlap (d_ij - r), contacts, rebuilds (cumulative), particle_steps_per_second,
        wall_seconds (continued across the pieces of a resumed run, from the wall time the
        earlier pieces took up to the step each next one resumed at), live_lost (``--live``:
        data messages lost by slow viewers so far, 0 without; the file's ``/granrot/events``
        record of kind ``live`` has the final count). A dict with ``to_pandas()``."""
        return self._cached(
            "diagnostics", lambda: self._read(lambda: Diagnostics(self._reader.diagnostics()))
        )

    @property
    def checkpoints(self) -> list[Checkpoint]:
        """Every checkpoint (full state, with velocities), in step order; for a resumed run
        the ones each piece resumed from included."""
        return self._cached(
            "checkpoints",
            lambda: self._read(lambda: [Checkpoint(**c) for c in self._reader.checkpoints()]),
        )

    def bands(
        self,
        window: float = 1.0,
        persistence: float = 5.0,
        smoothing: float = 3.0,
        threshold: float = 0.2,
        min_width: float = 3.0,
        samples: int = 400,
        drift_window: float = 100.0,
    ) -> Bands:
        """Bands detected and tracked through the slice history by ``granrot-bands``'s own
        code (the same options, the same defaults, the same numbers as its ``--json``).

        Args:
            window: turns of slice snapshots averaged into each analysed profile (0: each).
            persistence: turns a changed band pattern must last to be accepted.
            smoothing: axial smoothing window, small-particle diameters.
            threshold: least difference in mean smoothed small fraction to each neighbour.
            min_width: least band width, small-particle diameters.
            samples: samples of the band count kept over the run.
            drift_window: turns over which the pattern's drift speed is fitted.

        Returns:
            :class:`Bands`: ``summary`` (Table I's "8 -> 6"), ``turns`` and ``count``, the
            full ``report``, and ``to_pandas()``.
        """
        text = self._reader.bands_json(
            float(window), float(persistence), float(smoothing), float(threshold),
            float(min_width), int(samples), float(drift_window),
        )
        self._warn_damage()
        v = json.loads(text)
        timeline = v["report"]["timeline"]
        return Bands(
            summary=v["summary"],
            report=v["report"],
            turns=np.array([s["turn"] for s in timeline], dtype=np.float64),
            count=np.array([s["count"] for s in timeline], dtype=np.int64),
        )

    def close(self) -> None:
        """Releases the file (its memory map) once no other reference holds it."""
        self._cache.clear()
        self._open = None

    def __enter__(self) -> Run:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        if self._open is None:
            return "<granrot.Run: closed>"
        m = self.metadata
        state = "complete" if self.complete else "truncated"
        return f"<granrot.Run {self.path!r}: {m['name']}, N = {m['n_particles']}, {state}>"


def open(  # noqa: A001 - the package's entry point
    path: str | os.PathLike[str] | Sequence[str | os.PathLike[str]],
    alone: bool = False,
) -> Run:
    """Open a granrot run file (.mcap) for reading.

    Works on complete files, on files cut short (a killed run) and on files that
    ``granrot-sim`` is still writing: everything up to the last complete chunk is read, and
    ``run.complete`` tells which. Nothing is decoded until it is asked for.

    A resumed run is read as one run, as the command-line tools read it: a list of files
    is its pieces, oldest first (checked to chain); one file is read together with the
    earlier pieces found beside it (``run.pieces`` lists them) unless ``alone``.

    Args:
        path: the run file, as written by ``granrot-sim -o``, or a list of its pieces.
        alone: read only the file given, not the earlier pieces of its run.

    Returns:
        A :class:`Run` with ``config``, ``metadata``, ``particles``, ``frames``,
        ``slices``, ``diagnostics``, ``checkpoints``, ``box``, ``pbc``, ``complete`` and
        ``damage``; ``len(run)`` frames, ``run[i]`` a frame. It pickles as its paths.

    Warns:
        DamageWarning: (``warnings.warn``) corrupt records were skipped, at opening or
            whenever reading finds more; ``run.damage`` lists them.

    Raises:
        RunError: (an ``OSError``) the file is missing or unreadable, is not MCAP, or lacks
            granrot's run metadata; the message is the reader's.

    Example::

        run = granrot.open("a.mcap")
        xyz = run.frames.positions()   # (frames, particles, 3) float64
    """
    return Run(path, alone)


from ._bridges import to_ase, to_mdanalysis  # noqa: E402
