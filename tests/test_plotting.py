"""report.plot writes a real, non-empty PNG, atomically."""

import pytest

import torchsym
from torchsym.datasets import demo_points

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("name,method", [("triangle", "calibrated"), ("band", "paper"), ("box", "paper")])
def test_plot_writes_png(tmp_path, name, method):
    report = torchsym.discover(demo_points(name, 600, seed=1), method=method, seed=1)
    path = report.plot(tmp_path / "fig.png")
    data = path.read_bytes()
    assert data[:8] == PNG and len(data) > 10_000
    assert [p.name for p in tmp_path.iterdir()] == ["fig.png"]


def test_plot_after_load_uses_saved_points(tmp_path):
    report = torchsym.discover(demo_points("square", 500))
    back = torchsym.SymmetryReport.load(report.save(tmp_path / "r.json"))
    assert back.points is not None and back.points.shape == (500, 2)
    assert back.plot(tmp_path / "fig.png").stat().st_size > 10_000


def test_plot_rejects_other_formats(tmp_path):
    report = torchsym.discover(demo_points("square", 300), method="paper")
    with pytest.raises(ValueError, match=".png"):
        report.plot(tmp_path / "fig.pdf")
    assert not list(tmp_path.iterdir())
