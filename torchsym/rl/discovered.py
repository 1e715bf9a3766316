"""The group that discovery finds for an environment, cached on disk, and how it differs from the spec's.

``train(env_id, agent, group="discover")`` uses :func:`discovered_group`: the first call runs
:func:`torchsym.discover` on the env (the exploration actor's buffer, the calibrated test) and
stores the group in ``$TORCHSYM_CACHE`` (default ``$XDG_CACHE_HOME/torchsym``, else
``~/.cache/torchsym``), keyed by the env id, the discovery settings and the torchsym version; a
later call with the same key loads it. Discovery is seeded on its own (``DISCOVERY_SEED``), not
by the training seed: every training seed of a study then uses the same group.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from pathlib import Path

from torchsym.groups.group import Group

__all__ = ["DISCOVERY_SEED", "cache_dir", "cached", "compare_groups", "discovered_group"]

DISCOVERY_SEED = 0
BUFFER_SIZE = 1000  # discover(env_id)'s default buffer


def cache_dir() -> Path:
    """Where discovered groups are kept (created on first use)."""
    root = os.environ.get("TORCHSYM_CACHE")
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "torchsym"


def cached(kind: str, env_id: str, settings: dict, load, make, save):
    """``(value, from_cache)``: ``load(path)`` of the file in :func:`cache_dir` keyed by
    ``kind``, ``env_id``, ``settings`` and the torchsym version, else ``make()`` stored with
    ``save(value, path)`` (a corrupt file is made again; an unwritable cache only warns)."""
    from torchsym import __version__

    key = hashlib.sha256(json.dumps({**settings, "env_id": env_id, "torchsym": __version__},
                                    sort_keys=True).encode()).hexdigest()[:16]
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in env_id)
    path = cache_dir() / f"{kind}-{safe}-{key}.json"
    if path.is_file():
        try:
            return load(path), True
        except ValueError:
            warnings.warn(f"ignoring a corrupt cached {kind} file {path}; computing it again", stacklevel=3)
    value = make()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        save(value, path)
    except OSError as exc:  # a read-only home still trains; it only recomputes every time
        warnings.warn(f"cannot cache the {kind} result in {path.parent}: {exc.strerror}", stacklevel=3)
    return value, False


def discovered_group(env_id: str, *, buffer_size: int = BUFFER_SIZE, seed: int = DISCOVERY_SEED,
                     progress: bool = True) -> tuple[Group, bool]:
    """``(group, from_cache)``: the group ``discover(env_id)`` finds with these settings."""
    from torchsym.discovery import discover

    settings = {"buffer_size": buffer_size, "seed": seed, "method": "calibrated", "source": "explore"}
    return cached("discover", env_id, settings, Group.load,
                  lambda: discover(env_id, buffer_size=buffer_size, seed=seed, progress=progress).group,
                  lambda group, path: group.save(path))


def compare_groups(found: Group, spec_group: Group) -> str | None:
    """``None`` when ``found`` equals ``spec_group``; else a sentence naming what differs."""
    if found == spec_group:
        return None
    if found.is_finite and spec_group.is_finite:
        extra = [g for g in found.elements if not spec_group.contains(g, atol=1e-6)]
        missing = [g for g in spec_group.elements if not found.contains(g, atol=1e-6)]
        from torchsym.transforms import element_label

        parts = []
        if extra:
            parts.append("found but not in the spec's: " + ", ".join(element_label(g) for g in extra[:6]))
        if missing:
            parts.append("in the spec's but not found: " + ", ".join(element_label(g) for g in missing[:6]))
        return f"the discovered group {found.name} differs from the spec's {spec_group.name} ({'; '.join(parts)})"
    return f"the discovered group {found.name} differs from the spec's {spec_group.name}"
