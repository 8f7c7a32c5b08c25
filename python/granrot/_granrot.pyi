"""Type stubs of the extension module built from python/src/bindings.rs (PyO3).

This is the engine under the ``granrot`` package; use ``granrot.open`` rather than
``Reader`` directly.
"""

from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str

class RunError(OSError):
    """A run file that cannot be opened or read (missing, not MCAP, no granrot metadata,
    messages that do not decode); the message is the reader's."""

class Reader:
    """A run opened by granrot's Rust reader (``schemas::RunChain``): one file, or the
    pieces of a resumed run."""

    def __init__(self, paths: list[str], alone: bool = False) -> None: ...
    @property
    def path(self) -> str: ...
    @property
    def pieces(self) -> list[str]: ...
    @property
    def complete(self) -> bool: ...
    @property
    def file_size(self) -> int: ...
    @property
    def readable_bytes(self) -> int: ...
    def being_written(self) -> bool: ...
    def damage(self) -> list[dict[str, Any]]: ...
    def metadata(self) -> dict[str, Any]: ...
    def run_toml(self) -> str | None: ...
    def message_counts(self) -> dict[str, int]: ...
    def particles(
        self,
    ) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.float64]] | None: ...
    def frame_table(self) -> dict[str, Any]:
        """steps (uint64), times, turns (float64), counts (uint32) arrays; orphaned (int)."""
    def frame(self, i: int) -> tuple[int, float, float, npt.NDArray[np.float64]]:
        """(step, time, turn, positions (N, 3)); IndexError outside 0 <= i < len."""
    def positions(self, start: int, stop: int, every: int) -> npt.NDArray[np.float64]:
        """(F, N, 3) for frames start, start + every, ... below stop (non-negative)."""
    def slices(self) -> dict[str, Any]: ...
    def diagnostics(self) -> dict[str, npt.NDArray[Any]]: ...
    def checkpoints(self) -> list[dict[str, Any]]:
        """In step order, the checkpoints a resumed run's pieces resumed from included."""
    def bands_json(
        self,
        window: float,
        persistence: float,
        smoothing: float,
        threshold: float,
        min_width: float,
        samples: int,
        drift_window: float,
    ) -> str:
        """granrot-bands' tracker over the slice history: its --json summary and report."""
