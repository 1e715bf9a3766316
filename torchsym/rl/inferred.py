"""The spec :func:`torchsym.envs.infer_spec` finds for an environment, cached on disk.

``train(env_id, agent, spec="infer")`` uses :func:`inferred_spec`: the first call infers the
spec from the simulator and stores the inference (JSON) beside the discovered groups
(:func:`torchsym.rl.discovered.cache_dir`), keyed by the env id, the settings and the torchsym
version; a later call with the same key loads it. Inference is seeded on its own
(``INFER_SEED``), so every training seed of a study uses the same spec.
"""

from __future__ import annotations

import hashlib
import json
import warnings

from torchsym.rl.discovered import cache_dir

__all__ = ["INFER_SEED", "inferred_spec"]

INFER_SEED = 0


def inferred_spec(env_id: str, *, seed: int = INFER_SEED, progress: bool = True):
    """``(inference, from_cache)``: the :class:`~torchsym.envs.SpecInference` of ``env_id``."""
    from torchsym import __version__
    from torchsym.envs.inference import SpecInference, infer_spec

    settings = {"env_id": env_id, "seed": seed, "torchsym": __version__}
    key = hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:16]
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in env_id)
    path = cache_dir() / f"infer-{safe}-{key}.json"
    if path.is_file():
        try:
            return SpecInference.load(path), True
        except ValueError:
            warnings.warn(f"ignoring a corrupt cached spec {path}; inferring again", stacklevel=2)
    result = infer_spec(env_id, seed=seed, progress=progress)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        result.save(path)
    except OSError as exc:  # a read-only home still trains; it only infers every time
        warnings.warn(f"cannot cache the inferred spec in {path.parent}: {exc.strerror}", stacklevel=2)
    return result, False
