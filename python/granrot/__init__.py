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

Units are the simulation's reduced units: length = nominal small diameter, mass = d^3,
time such that g = 5; the cylinder axis is y, centred on the origin, gravity along -z.
Errors are raised as :class:`RunError` (an ``OSError``) with the reader's message.
"""

from __future__ import annotations

import operator
import os
import tomllib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any, overload

import numpy as np
import numpy.typing as npt

from ._granrot import Reader as _Reader
from ._granrot import RunError, __version__

__all__ = [
    "open",
    "Run",
    "Frames",
    "Frame",
    "Particles",
    "Slices",
    "Checkpoint",
    "Damage",
    "RunError",
    "__version__",
]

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


class Frames(Sequence[Frame]):
    """The position frames of a run, in file order: ``len()``, indexing (negative indices
    and slices too), iteration, and :meth:`positions` for many frames as one array.

    Only frames the reader can decode are listed (a delta frame whose keyframe was in a
    corrupt chunk is left out). ``steps``, ``times`` and ``turns`` are known without
    decoding any positions.
    """

    def __init__(self, reader: _Reader) -> None:
        self._reader = reader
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

    def __len__(self) -> int:
        return len(self.steps)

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
    def __getitem__(self, i: slice) -> list[Frame]: ...
    def __getitem__(self, i: int | slice) -> Frame | list[Frame]:
        if isinstance(i, slice):
            r = _range(len(self), i.start, i.stop, 1 if i.step is None else i.step)
            if not r:
                return []
            block = self._reader.positions(r.start, r.stop, r.step)
            return [self._frame(k, block[j]) for j, k in enumerate(r)]
        try:
            k = operator.index(i)
        except TypeError:
            raise TypeError(
                f"frame indices must be integers or slices, not {type(i).__name__}"
            ) from None
        n = len(self)
        if k < -n or k >= n:
            raise IndexError(f"frame {i} out of range (the run has {n} frames)")
        k %= n
        _, _, _, positions = self._reader.frame(k)
        return self._frame(k, positions)

    def __iter__(self) -> Iterator[Frame]:
        n = len(self)
        if n == 0:
            return
        per = max(1, _BATCH_BYTES // max(1, 24 * int(self.counts.max())))
        for start in range(0, n, per):
            stop = min(n, start + per)
            block = self._reader.positions(start, stop, 1)
            for j in range(stop - start):
                yield self._frame(start + j, block[j])

    def positions(
        self, start: int | None = None, stop: int | None = None, every: int = 1
    ) -> npt.NDArray[np.float64]:
        """Positions of frames ``start:stop:every`` (Python slice rules, negative indices
        allowed) as one (F, N, 3) float64 array, decoded and assembled in Rust.

        Every frame in the range must have the same particle count. The frames taken are
        ``frames.steps[start:stop:every]`` (and likewise ``times``, ``turns``).
        """
        r = _range(len(self), start, stop, every)
        if not r:
            return np.empty((0, self._n, 3), dtype=np.float64)
        return self._reader.positions(r.start, r.stop, r.step)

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
        self._open: _Reader | None = _Reader([os.fspath(p) for p in paths], alone)
        self._cache: dict[str, Any] = {}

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
        return self._cached("frames", lambda: Frames(self._reader))

    @property
    def slices(self) -> Slices:
        """The slice snapshots (see :class:`Slices`)."""
        return self._cached("slices", lambda: Slices(**self._reader.slices()))

    @property
    def diagnostics(self) -> dict[str, npt.NDArray[Any]]:
        """One 1-D array per field of the diagnostics messages: step, time, turn,
        kinetic_translational, kinetic_rotational, potential (energies), max_overlap,
        mean_overlap (d_ij - r), contacts, rebuilds (cumulative), particle_steps_per_second,
        wall_seconds."""
        return self._cached("diagnostics", self._reader.diagnostics)

    @property
    def checkpoints(self) -> list[Checkpoint]:
        """Every checkpoint (full state, with velocities), in file order."""
        return self._cached(
            "checkpoints", lambda: [Checkpoint(**c) for c in self._reader.checkpoints()]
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
        ``slices``, ``diagnostics``, ``checkpoints``, ``complete`` and ``damage``.

    Raises:
        RunError: (an ``OSError``) the file is missing or unreadable, is not MCAP, or lacks
            granrot's run metadata; the message is the reader's.

    Example::

        run = granrot.open("a.mcap")
        xyz = run.frames.positions()   # (frames, particles, 3) float64
    """
    return Run(path, alone)
