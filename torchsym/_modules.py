"""Importing a user's module by dotted name or by ``.py`` path: where their registrations live."""

from __future__ import annotations

import importlib
import importlib.util
import sys
from pathlib import Path


def import_module_or_file(name: str):
    """Import ``name``: a dotted module name, or a ``.py`` file (registered in ``sys.modules``
    under its stem, once: a second call with the same file is a no-op, as for a module)."""
    if not str(name).endswith(".py"):
        return importlib.import_module(name)
    path = Path(name)
    loaded = sys.modules.get(path.stem)
    if loaded is not None and Path(getattr(loaded, "__file__", "") or "").resolve() == path.resolve():
        return loaded
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = module
    spec.loader.exec_module(module)
    return module
