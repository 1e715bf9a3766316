"""The spec :func:`torchsym.envs.infer_spec` finds for an environment, cached on disk.

``train(env_id, agent, spec="infer")`` uses :func:`inferred_spec`: the first call infers the
spec from the simulator and stores the inference (JSON) beside the discovered groups
(:func:`torchsym.rl.discovered.cache_dir`), keyed by the env id, the settings and the torchsym
version; a later call with the same key loads it. Inference is seeded on its own
(``INFER_SEED``), so every training seed of a study uses the same spec.
"""

from __future__ import annotations

from torchsym.rl.discovered import cached

__all__ = ["INFER_SEED", "inferred_spec"]

INFER_SEED = 0


def inferred_spec(env_id: str, *, seed: int = INFER_SEED, progress: bool = True):
    """``(inference, from_cache)``: the :class:`~torchsym.envs.SpecInference` of ``env_id``."""
    from torchsym.envs.inference import SpecInference, infer_spec

    return cached("infer", env_id, {"seed": seed}, SpecInference.load,
                  lambda: infer_spec(env_id, seed=seed, progress=progress),
                  lambda result, path: result.save(path))
