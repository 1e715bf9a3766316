"""The documentation site: it builds in strict mode, and every public name has a docstring and a
place on an API page (``docs/reference``)."""

import importlib
import inspect
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# the packages users import from; each name in their __all__ is public
PUBLIC = ["torchsym", "torchsym.discovery", "torchsym.groups", "torchsym.groups.representations",
          "torchsym.nn", "torchsym.nn.frames", "torchsym.models", "torchsym.envs", "torchsym.rl",
          "torchsym.rl.variants", "torchsym.envs.specs", "torchsym.datasets", "torchsym.transforms", "torchsym.plotting"]


def _public_names():
    for pkg in PUBLIC:
        mod = importlib.import_module(pkg)
        for name in mod.__all__:
            yield pkg, name, getattr(mod, name)


def _anchors(pkg: str, name: str, obj) -> set[str]:
    """The anchors an API page may give the object: under the package it is imported from, or
    under its own module (a function named like its module, ``torchsym.rl.train``, is shown
    there); torchsym.models's folder (models/) is documented module by module."""
    home = obj.__module__.replace("torchsym.models", "models", 1)
    return {f'id="{pkg}.{name}"', f'id="{home}.{name}"'}


@pytest.mark.parametrize("pkg,name,obj", list(_public_names()), ids=lambda v: v if isinstance(v, str) else "")
def test_every_public_function_and_class_has_a_docstring(pkg, name, obj):
    if inspect.isclass(obj) or inspect.isfunction(obj):
        assert (obj.__doc__ or "").strip(), f"{pkg}.{name} has no docstring"


def test_every_public_package_is_on_an_api_page():
    text = "\n".join(p.read_text() for p in (ROOT / "docs" / "reference").glob("*.md"))
    shown = set(re.findall(r"^::: (\S+)", text, flags=re.MULTILINE))
    missing = [p for p in PUBLIC if p not in shown and p != "torchsym.models"]
    assert not missing, missing
    assert {f"models.{m.stem}" for m in (ROOT / "models").glob("[!_]*.py")} <= shown


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=600, check=False,
                          env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out


def test_the_site_builds_strict_and_shows_every_public_function_and_class(site):
    html = "\n".join(p.read_text() for p in (site / "reference").rglob("*.html"))
    missing = [f"{pkg}.{name}" for pkg, name, obj in _public_names()
               if (inspect.isclass(obj) or inspect.isfunction(obj))
               and not any(a in html for a in _anchors(pkg, name, obj))]
    assert not missing, missing
    assert (site / "index.html").exists() and (site / "benchmarks" / "index.html").exists()


def test_the_readme_examples_run_in_order():
    """The README's Python blocks, one after the other in one namespace: ten lines of use, then
    the discovered group into an equivariant network (checked and exported)."""
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.DOTALL)
    assert len(blocks) >= 2
    namespace: dict = {}
    for code in blocks:
        exec(compile(code, "README.md", "exec"), namespace)  # noqa: S102 - the README's own examples
    assert namespace["report"].group.name == "D4"
    assert namespace["group"] == namespace["report"].group


# Runs the how-to guide's Python blocks in order in one namespace, in a process of its own (the
# guide registers a gymnasium id, an effector and a spec, which must not leak into other tests),
# and writes what each block printed, with the values the guide's text relies on, as JSON.
_GUIDE_RUNNER = r"""
import contextlib, io, json, re, sys
text = open(sys.argv[1]).read()
blocks = re.findall(r"```python\n(.*?)```", text, flags=re.DOTALL)
ns, printed = {}, []
for code in blocks:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, sys.argv[1], "exec"), ns)
    printed.append(out.getvalue())
facts = {name: eval(expr, ns) for name, expr in json.loads(sys.argv[3]).items()}
json.dump({"printed": printed, "facts": facts}, open(sys.argv[2], "w"))
"""
# per guide: the values its text relies on, as expressions over the guide's namespace
_FACTS = {
    "own-environment.md": {
        "report": '[report.group.name, report.conclusive]',
        "verify": '[check.passed, group.name]',
        "small": '[small.group.name, small.conclusive]',
        "d8": '[bad.passed, bad.confirmed_group().name]',
        "returns": '[len(result.eval_returns), result.config["agent"]]',
    },
    "infer-spec.md": {
        "report": '[report.group.name, report.conclusive]',
        "inferred": '[inferred.group.name, [e.status for e in inferred.kept]]',
        "verify": '[check.passed, check.confirmed_group().name]',
        "swimmer": '[swimmer.group.name, all("forward" in e.reason for e in swimmer.elements if e.label.startswith("rotation"))]',
        "cheetah": 'cheetah.group.name',
        "returns": '[len(result.eval_returns), result.config["spec"]]',
    },
}
_EXPECTED = {
    "own-environment.md": {"report": ["D4", True], "verify": [True, "D4"], "small": ["D4", False],
                           "d8": [False, "D4"], "returns": [5, "equivariant"]},
    "infer-spec.md": {"report": ["D1", True], "inferred": ["D1", ["exact", "approximate"]],
                      "verify": [True, "D1"], "swimmer": ["D1", True], "cheetah": "C1",
                      "returns": [3, "registered"]},
}


def _guide_outputs(text: str) -> list[tuple[int, str]]:
    """The guide's ```text blocks, each with the index of the ```python block it follows."""
    pairs, index = [], -1
    for lang, body in re.findall(r"```(python|text)\n(.*?)```", text, flags=re.DOTALL):
        if lang == "python":
            index += 1
        else:
            assert index >= 0, "a text block before any python block"
            pairs.append((index, body))
    return pairs


def _output_pattern(expected: str) -> str:
    """A regex for a shown output: each line must match a printed line in turn; ``...`` inside a
    line matches anything on it, a line of ``...`` alone any number of lines."""
    parts = []
    for line in expected.splitlines():
        if line.strip() == "...":
            parts.append(r"(?:[^\n]*\n)*?")
        else:
            parts.append(re.escape(line.rstrip()).replace(r"\.\.\.", r"[^\n]*") + r"\n")
    return "".join(parts)


@pytest.mark.slow
@pytest.mark.parametrize("page", sorted(_FACTS))
def test_the_how_to_guides_run_and_print_what_they_show(tmp_path, page):
    """docs/own-environment.md (the environment, effector, discovery, spec, dynamics check,
    training and the failure cases) and docs/infer-spec.md (discovery, an inferred spec, its
    check, training, and the cases without one): the Python blocks run in order in a fresh
    process, and each ```text block after a Python block is what that block prints."""
    guide = ROOT / "docs" / page
    result = tmp_path / "guide.json"
    proc = subprocess.run([sys.executable, "-c", _GUIDE_RUNNER, str(guide), str(result), json.dumps(_FACTS[page])],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600, check=False,
                          env={**os.environ, "MPLBACKEND": "Agg",
                               "TORCHSYM_CACHE": str(tmp_path / "cache")})
    assert proc.returncode == 0, proc.stdout + proc.stderr
    run = json.loads(result.read_text())
    assert run["facts"] == _EXPECTED[page]
    shown = _guide_outputs(guide.read_text())
    assert len(shown) >= 6
    for index, expected in shown:
        printed = "".join(line.rstrip() + "\n" for line in run["printed"][index].splitlines())
        assert re.fullmatch(_output_pattern(expected), printed), (
            f"docs/{page}: python block {index + 1} no longer prints what the text "
            f"block after it shows; it prints:\n{printed}")
