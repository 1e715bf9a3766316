"""The example notebooks run end to end (nbclient, a real kernel) on a tiny training budget."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")
pytest.importorskip("gymnasium")

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
WRITES = {"reacher_pipeline.ipynb": {"reacher_discovery.png", "reacher_verify.png", "reacher_curves.png"}}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(p.name for p in EXAMPLES.glob("*.ipynb")))
def test_notebook_runs(name, tmp_path, monkeypatch):
    nb = nbformat.read(EXAMPLES / name, as_version=4)
    monkeypatch.setenv("TORCHSYM_NOTEBOOK_STEPS", "300")  # the kernel inherits the environment
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors
    # the figures the notebook writes land in its working folder, not in the repository
    assert WRITES.get(name, set()) <= set(os.listdir(tmp_path))
