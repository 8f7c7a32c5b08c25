"""The paper's views of a run drawn with matplotlib from the API, so they can be styled like
any matplotlib figure: :func:`spacetime` (the space-time diagram of the axial bands),
:func:`band_count` (bands against turns, from :meth:`granrot.Run.bands`) and
:func:`profile` (the axial concentration profile at one time).

Each draws into ``ax`` (a new figure's axes when None), passes extra keyword arguments to
the matplotlib call that draws the data, and returns the artist it made, so colours, sizes
and labels stay the user's. matplotlib is not installed with granrot::

    import granrot, granrot.plot
    run = granrot.open("a.mcap")
    im = granrot.plot.spacetime(run)
    im.axes.figure.savefig("a-spacetime.pdf")
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import Bands, Run


def _pyplot() -> Any:
    try:
        import matplotlib.pyplot as plt
    except ImportError:
        raise ImportError(
            "granrot.plot needs matplotlib, which granrot does not install: "
            "python3 -m pip install matplotlib"
        ) from None
    return plt


def _axes(ax: Any, figsize: tuple[float, float]) -> Any:
    if ax is not None:
        return ax
    _, ax = _pyplot().subplots(figsize=figsize)
    return ax


def spacetime(run: Run, ax: Any = None, colorbar: bool = True, **imshow: Any) -> Any:
    """The space-time diagram: the small-grain volume fraction of each axial slice (rows,
    y) at each slice snapshot (columns, turns); dark = small, light = big, as in the
    paper. Bands are horizontal stripes. Keyword arguments go to ``ax.imshow`` (e.g.
    ``cmap``); returns the image.
    """
    s = run.slices
    if len(s) == 0:
        raise ValueError(f"{run.path}: the run has no slice snapshots")
    ax = _axes(ax, (9, 3.5))
    y_max = s.y_min + s.slice_width * len(s.centres)
    # Each snapshot's column spans half the gap to its neighbours on either side.
    t = s.turns
    half = (t[-1] - t[0]) / (2 * max(1, len(t) - 1))
    opts = dict(origin="lower", aspect="auto", cmap="gray_r", vmin=0, vmax=1,
                interpolation="nearest", extent=[t[0] - half, t[-1] + half, s.y_min, y_max])
    opts.update(imshow)
    im = ax.imshow(s.small_fraction.T, **opts)
    ax.set_xlabel("turns")
    ax.set_ylabel("axial position y [d]")
    if colorbar:
        ax.figure.colorbar(im, ax=ax, label="small-grain volume fraction")
    return im


def band_count(run_or_bands: Run | Bands, ax: Any = None, **step: Any) -> Any:
    """The number of bands against turns, as ``granrot-bands`` tracks it (a
    :class:`granrot.Bands`, or a run whose default ``run.bands()`` is taken). Keyword
    arguments go to ``ax.step``; returns its line.
    """
    bands = run_or_bands.bands() if isinstance(run_or_bands, Run) else run_or_bands
    ax = _axes(ax, (6, 3))
    opts = dict(where="post")
    opts.update(step)
    (line,) = ax.step(bands.turns, bands.count, **opts)
    ax.set_xlabel("turns")
    ax.set_ylabel("bands")
    from matplotlib.ticker import MaxNLocator

    top = int(bands.count.max()) if len(bands.count) else 0
    ax.set_ylim(-0.3, max(top, 1) + 0.5)
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    return line


def profile(run: Run, turn: float | None = None, window: float = 1.0, ax: Any = None,
            **plot: Any) -> Any:
    """The axial profile: the small-grain volume fraction per slice against y, averaged
    over the slice snapshots of the ``window`` turns that end at ``turn`` (the last
    snapshot when None; empty slices left out), with the profile's mean as a dashed line
    (the reference bands are told from). Keyword arguments go to ``ax.plot``; returns its
    line.
    """
    s = run.slices
    if len(s) == 0:
        raise ValueError(f"{run.path}: the run has no slice snapshots")
    end = s.turns[-1] if turn is None else float(turn)
    chosen = (s.turns <= end + 1e-9) & (s.turns > end - window - 1e-9)
    if not chosen.any():
        raise ValueError(f"no slice snapshot in the {window} turns up to turn {end}")
    rows = s.small_fraction[chosen]
    counts = np.isfinite(rows).sum(axis=0)
    c = np.where(counts > 0, np.nansum(rows, axis=0) / np.maximum(counts, 1), np.nan)
    ax = _axes(ax, (7, 3))
    (line,) = ax.plot(s.centres, c, **plot)
    ax.axhline(np.nanmean(c), color=line.get_color(), linestyle="--", linewidth=0.8)
    ax.set_xlabel("axial position y [d]")
    ax.set_ylabel("small-grain volume fraction")
    ax.set_ylim(0, 1)
    ax.set_title(f"turns {max(end - window, s.turns[0]):.1f} .. {end:.1f}", fontsize="medium")
    return line
