"""The documentation site: it builds in strict mode, and every public name has a docstring and a
place on an API page (``docs/reference``)."""

import importlib
import inspect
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
    shown = set(re.findall(r"^::: (\S+)", text, flags=re.M))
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
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)
    assert len(blocks) >= 2
    namespace: dict = {}
    for code in blocks:
        exec(compile(code, "README.md", "exec"), namespace)  # noqa: S102 - the README's own examples
    assert namespace["report"].group.name == "D4"
    assert namespace["group"] == namespace["report"].group
