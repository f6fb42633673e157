"""The notebooks run top to bottom on the CPU (executed with nbclient, so they never rot)."""
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((Path(__file__).parents[1] / "notebooks").glob("*.ipynb"))


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, tmp_path, monkeypatch):
    # the notebooks run in a scratch folder; 04 reads the measured tables of this checkout
    monkeypatch.setenv("DEM_WARP_RESULTS", str(Path(__file__).parents[1] / "benchmarks" / "results"))
    nb = nbformat.read(path, as_version=4)
    NotebookClient(nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    # figures show in the notebook itself (no backend forced off), and the stored copy has them
    assert any("image/png" in o.get("data", {}) for o in outputs)
    stored = nbformat.read(path, as_version=4)
    assert any("image/png" in o.get("data", {}) for c in stored.cells if c.cell_type == "code"
               for o in c.get("outputs", []))
