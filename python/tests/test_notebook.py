"""examples/analysis.ipynb runs top to bottom on a short real run (nbclient, a fresh
ipykernel) and draws its four figures, through granrot.plot, to_pandas, unwrap=True and
to_mdanalysis."""

from __future__ import annotations

from pathlib import Path

import pytest

from conftest import ROOT

NOTEBOOK = ROOT / "examples" / "analysis.ipynb"


def test_analysis_notebook_executes(small_run: Path, tmp_path: Path,
                                    monkeypatch: pytest.MonkeyPatch) -> None:
    nbclient = pytest.importorskip("nbclient")
    import nbformat

    nb = nbformat.read(NOTEBOOK, as_version=4)
    # The repository keeps the notebook without outputs (no generated images in git).
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code")
    monkeypatch.setenv("GRANROT_RUN", str(small_run))
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    client = nbclient.NotebookClient(
        nb, timeout=120, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()  # raises CellExecutionError on the first failing cell
    images = [o for c in nb.cells for o in c.get("outputs", []) if "image/png" in o.get("data", {})]
    assert len(images) == 4
    text = "".join(o.get("text", "") for c in nb.cells for o in c.get("outputs", []))
    assert "N = 160" in text and "complete" in text
    assert "<Universe with 160 atoms>" in text and "bands " in text
    source = "".join(c.source for c in nb.cells if c.cell_type == "code")
    for used in ("granrot.plot.spacetime", "to_pandas()", "unwrap=True", "to_mdanalysis"):
        assert used in source, used
