"""The example notebooks run end to end (nbclient, a real kernel) on a tiny budget, and the ones
committed with their outputs keep them."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")
pytest.importorskip("gymnasium")

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
NOTEBOOKS = sorted(p.name for p in EXAMPLES.glob("*.ipynb"))
# the files each notebook writes into its working folder
WRITES = {
    "reacher_pipeline.ipynb": {"reacher_discovery.png", "reacher_verify.png", "reacher_curves.png"},
    "discovery_tour.ipynb": {"tour_square.png", "tour_square_turned.png", "tour_box_tilted.png",
                             "tour_cube_paper.png"},
    "paper_environments.ipynb": {"paper_invertedpendulum.png", "paper_reacher.png", "paper_fetchpush.png",
                                 "calibrated_invertedpendulum.png", "calibrated_reacher.png",
                                 "calibrated_fetchpush.png", "kinematic_fetchpush.png"},
    "layer_library.ipynb": set(),
    "centre_and_online.ipynb": {"centre_triangle.png", "online_reacher.png"},
}
# committed with the outputs of a default-budget run (read on GitHub without running them): all of them
WITH_OUTPUTS = ("discovery_tour.ipynb", "paper_environments.ipynb", "layer_library.ipynb", "reacher_pipeline.ipynb",
                "centre_and_online.ipynb")
MAX_BYTES = 1_500_000


def _code_cells(nb):
    return [c for c in nb.cells if c.cell_type == "code"]


def _errors(nb):
    return [o for c in _code_cells(nb) for o in c.get("outputs", []) if o.get("output_type") == "error"]


@pytest.mark.slow
@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_runs(name, tmp_path, monkeypatch):
    nb = nbformat.read(EXAMPLES / name, as_version=4)
    # the kernel inherits the environment: a tiny training budget, small buffers and few seeds
    monkeypatch.setenv("TORCHSYM_NOTEBOOK_STEPS", "300")
    monkeypatch.setenv("TORCHSYM_NOTEBOOK_SMALL", "1")
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    assert not _errors(nb)
    # the figures the notebook writes land in its working folder, not in the repository
    assert WRITES.get(name, set()) <= set(os.listdir(tmp_path))


def test_every_notebook_is_listed():
    assert set(WRITES) == set(NOTEBOOKS), "add the notebook (and the files it writes) to WRITES"
    assert set(WITH_OUTPUTS) <= set(NOTEBOOKS)


@pytest.mark.parametrize("name", WITH_OUTPUTS)
def test_committed_outputs(name):
    path = EXAMPLES / name
    nb = nbformat.read(path, as_version=4)
    cells = _code_cells(nb)
    missing = [i for i, c in enumerate(cells) if c.get("execution_count") is None]
    assert not missing, f"{name}: code cells {missing} were not executed; run it and save its outputs"
    counts = [c["execution_count"] for c in cells]
    assert counts == list(range(1, len(cells) + 1)), f"{name}: cells executed out of order ({counts})"
    assert not _errors(nb), f"{name}: saved with an error output"
    assert path.stat().st_size < MAX_BYTES, f"{name}: {path.stat().st_size} bytes (figures at a lower dpi?)"
