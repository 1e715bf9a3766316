"""examples/reproduce_paper.py computes its table and writes it between the README markers."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _script():
    spec = importlib.util.spec_from_file_location("reproduce_paper", ROOT / "examples" / "reproduce_paper.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_table_is_computed_and_written(tmp_path):
    mod = _script()
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{mod.START}\nold\n{mod.END}\noutro\n")
    assert mod.main(["--quick", "--seeds", "1", "--envs", "InvertedPendulum-v5,Reacher-v5",
                     "--readme", str(readme)]) == 0
    text = readme.read_text()
    assert text.startswith("intro\n") and text.endswith("outro\n") and "old" not in text
    rows = [line for line in text.splitlines() if line.startswith("| InvertedPendulum") or line.startswith("| Reacher")]
    assert len(rows) == 4
    # the pendulum's calibrated answer is the single mirror x -> -x; the paper's eps = 2 accepts everything
    assert rows[0].rstrip(" |").endswith("D1") and "**O(2)**" in rows[1]


def test_the_real_readme_has_the_markers():
    mod = _script()
    text = (ROOT / "README.md").read_text()
    assert mod.START in text and mod.END in text


def test_a_partial_run_leaves_the_readme_alone(capsys):
    mod = _script()
    before = (ROOT / "README.md").read_bytes()
    assert mod.main(["--quick", "--seeds", "1", "--envs", "InvertedPendulum-v5"]) == 0
    assert (ROOT / "README.md").read_bytes() == before
    out = capsys.readouterr().out
    assert "| InvertedPendulum-v5 |" in out and "not written" in out
