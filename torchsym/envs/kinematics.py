"""Kinematic sampling: a noise-free buffer of the reachable workspace by forward kinematics.

Instead of stepping the simulator, :func:`sample_kinematics` draws joint configurations
uniformly within the joint limits of the environment's own MJCF and maps them through batched
forward kinematics (pytorch-kinematics) to the same end-effector point the exploration buffer
records (:mod:`torchsym.envs.effectors`):

* ``Reacher-v5``: the fingertip ``(x, y)`` in the world frame (the frame of
  ``env.unwrapped.get_body_com("fingertip")[:2]``), joints ``joint0`` (unlimited, drawn in
  ``[-pi, pi)``) and ``joint1`` (its XML range).
* ``FetchPush-v4``: the gripper site ``robot0:grip`` minus its position at the env's reset
  configuration, in world axes (as :class:`~torchsym.envs.effectors.FetchGripperFromReset`),
  over the 7 arm joints; the chain is rooted at ``robot0:torso_lift_link``, whose pose at reset
  (torso and base joints as the env leaves them) rotates the chain's points into world axes.
* ``InvertedPendulum-v5``: ``(x, cos theta)`` with the cart ``x`` in the slider's XML range and
  ``|theta| <= 0.2`` (the env's termination bound); no forward kinematics is needed.

.. math::

    q \\sim \\mathcal{U}\\Big(\\prod_j [\\mathrm{lo}_j, \\mathrm{hi}_j]\\Big), \\qquad
    p = R_{\\mathrm{root}}\\, \\big(\\mathrm{FK}(q) - \\mathrm{FK}(q_0)\\big) \\ \\text{(Fetch)}
    \\quad \\text{or} \\quad p = \\mathrm{FK}(q)_{xy} \\ \\text{(Reacher)}.

Joint values are drawn on the CPU from a seeded ``torch.Generator`` (the same seed gives the same
buffer on every device); forward kinematics runs in chunks on ``device`` in ``dtype``.
"""

from __future__ import annotations

import copy
import functools
import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import torch

__all__ = ["sample_kinematics", "KINEMATIC_ENVS"]

_EXTRA_HINT = "install the environment extra: pip install 'torchsym[envs]'"

#: env ids :func:`sample_kinematics` supports.
KINEMATIC_ENVS = ("InvertedPendulum-v5", "Reacher-v5", "FetchPush-v4")

_PENDULUM_MAX_ANGLE = 0.2  # InvertedPendulum-v5 terminates when |angle| > 0.2 rad
_CHUNK = 1 << 16  # FK rows per batch: bounds memory (7 joints x 4x4 transforms per row)


def _import(name: str):
    try:
        return __import__(name)
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError(
            f"kinematic sampling needs pytorch-kinematics, mujoco and gymnasium ({name} is "
            f"missing): {_EXTRA_HINT}"
        ) from exc


def _pk():
    _import("mujoco")
    return _import("pytorch_kinematics")


def _gym_mujoco_assets() -> str:
    _import("gymnasium")
    import gymnasium.envs.mujoco as gm

    return os.path.join(os.path.dirname(gm.__file__), "assets")


def _fetch_assets_dir() -> str:
    gr = _import("gymnasium_robotics")
    return os.path.join(os.path.dirname(gr.__file__), "envs", "assets")


def _joint_bounds(model, names) -> torch.Tensor:
    """``(k, 2)`` float64 [low, high] per joint from a compiled ``mujoco.MjModel``; an unlimited
    hinge gets ``[-pi, pi)``."""
    rows = []
    for name in names:
        j = model.joint(name)
        if bool(j.limited[0]):
            rows.append([float(j.range[0]), float(j.range[1])])
        else:
            rows.append([-math.pi, math.pi])
    return torch.tensor(rows, dtype=torch.float64)


def _serial_chain(pk, chain, tip: str):
    """The serial chain from ``chain``'s root to frame ``tip``, with every branch off that path
    dropped: ``SerialChain`` alone keeps the whole tree below the root (Fetch's head, cameras
    and fingers), which makes FK about three times slower."""

    def copy_with(frame, children):
        out = pk.frame.Frame(frame.name, frame.link, frame.joint)
        out.children = children  # Frame(children=...) ignores a non-None argument
        return out

    def prune(frame):
        if frame.name == tip:
            return copy_with(frame, [])
        for child in frame.children:
            kept = prune(child)
            if kept is not None:
                return copy_with(frame, [kept])
        return None

    root = prune(chain._root)
    if root is None:  # pragma: no cover - the MJCF files are fixed
        raise RuntimeError(f"frame {tip!r} not found in the kinematic chain")
    return pk.SerialChain(pk.Chain(root), tip)


@dataclass
class _Model:
    chain: object  # pytorch_kinematics.SerialChain, float64 on the CPU
    joints: list[str]
    bounds: torch.Tensor  # (k, 2) float64
    origin: torch.Tensor | None = None  # (3,) FK at the reset configuration (Fetch)
    rotation: torch.Tensor | None = None  # (3, 3) chain root -> world axes (Fetch)


def _build_reacher() -> _Model:
    pk = _pk()
    import mujoco

    path = os.path.join(_gym_mujoco_assets(), "reacher.xml")
    tree = ET.parse(path)
    worldbody = tree.getroot().find("worldbody")
    for body in worldbody.findall("body"):
        if body.get("name") == "target":  # two slide joints: pytorch-kinematics rejects them
            worldbody.remove(body)
    xml = ET.tostring(tree.getroot(), encoding="unicode")
    joints = ["joint0", "joint1"]
    chain = _serial_chain(pk, pk.build_chain_from_mjcf(xml), "fingertip").to(dtype=torch.float64)
    if chain.get_joint_parameter_names() != joints:  # pragma: no cover - the MJCF is fixed
        raise RuntimeError(f"unexpected Reacher joints {chain.get_joint_parameter_names()}")
    return _Model(chain, joints, _joint_bounds(mujoco.MjModel.from_xml_string(xml), joints))


def _fetch_reset_state(arm_joints) -> tuple[list[float], torch.Tensor]:
    """Arm joint values and the torso's world rotation at FetchPush-v4's reset (the reset arm
    pose is the same in every episode: the env restores one initial state)."""
    gym = _import("gymnasium")
    gr = _import("gymnasium_robotics")
    gym.register_envs(gr)
    env = gym.make("FetchPush-v4")
    try:
        env.reset(seed=0)
        data = env.unwrapped.data
        q0 = [float(data.joint(name).qpos[0]) for name in arm_joints]
        rot = torch.tensor(data.body("robot0:torso_lift_link").xmat, dtype=torch.float64)
    finally:
        env.close()
    return q0, rot.reshape(3, 3)


def _build_fetch() -> _Model:
    pk = _pk()
    import mujoco

    base = _fetch_assets_dir()
    fetch = os.path.join(base, "fetch")
    with open(os.path.join(fetch, "push.xml")) as fh:
        xml = fh.read()
    assets = {}
    for name in ("shared.xml", "robot.xml"):
        with open(os.path.join(fetch, name), "rb") as fh:
            assets[name] = fh.read()
    for sub in ("stls/fetch", "textures"):  # referenced as meshdir/texturedir "../<sub>"
        folder = os.path.join(base, sub)
        for name in os.listdir(folder):
            with open(os.path.join(folder, name), "rb") as fh:
                assets[f"../{sub}/{name}"] = fh.read()
    full = pk.build_chain_from_mjcf(xml, body="robot0:torso_lift_link", assets=assets)
    chain = _serial_chain(pk, full, "robot0:grip").to(dtype=torch.float64)
    joints = chain.get_joint_parameter_names()
    bounds = _joint_bounds(mujoco.MjModel.from_xml_string(xml, assets=assets), joints)
    q0, rot = _fetch_reset_state(joints)
    origin = _fk(chain, torch.tensor([q0], dtype=torch.float64))[0]
    return _Model(chain, joints, bounds, origin=origin, rotation=rot)


@functools.lru_cache(maxsize=None)
def _model(env_id: str) -> _Model:
    return {"Reacher-v5": _build_reacher, "FetchPush-v4": _build_fetch}[env_id]()


@functools.lru_cache(maxsize=None)
def _chain_on(env_id: str, dtype: torch.dtype, device: torch.device):
    # A copy per (dtype, device): pytorch-kinematics' ``Chain.to`` converts in place.
    chain = _model(env_id).chain
    if dtype == torch.float64 and device.type == "cpu":
        return chain
    return copy.deepcopy(chain).to(dtype=dtype, device=device)


def _fk(chain, q: torch.Tensor) -> torch.Tensor:
    """``(n, k)`` joint values -> ``(n, 3)`` tip positions in the chain's root frame."""
    out = [chain.forward_kinematics(part, end_only=True).get_matrix()[:, :3, 3]
           for part in q.split(_CHUNK)]
    return torch.cat(out)


def _check_args(env_id, n, seed):
    if env_id not in KINEMATIC_ENVS:
        raise ValueError(
            f"kinematic sampling supports {', '.join(KINEMATIC_ENVS)}; got env id {env_id!r}"
        )
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ValueError(f"seed must be an integer, got {seed!r}")


def sample_kinematics(env_id: str, n: int, *, seed: int = 0, device=None,
                      dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """A buffer of ``n`` end-effector points of ``env_id``'s reachable workspace.

    Joint configurations are drawn uniformly within the joint limits of the env's MJCF and
    mapped to the end-effector point by batched forward kinematics (see the module docstring
    for each env's point and frame); the points match what :func:`~torchsym.envs.collect`
    records, without simulation noise or the exploration actor's bias.

    Args:
        env_id: one of :data:`KINEMATIC_ENVS` (``"InvertedPendulum-v5"``, ``"Reacher-v5"``,
            ``"FetchPush-v4"``).
        n: number of points (>= 1).
        seed: seeds the joint sampler: the same seed gives the same buffer.
        device: where the forward kinematics runs and the buffer lives (default CPU).
        dtype: floating dtype of the forward kinematics and the result.

    Returns:
        ``(n, d)`` tensor: ``d = 2`` for InvertedPendulum ``(x, cos theta)`` and Reacher
        ``(x, y)``, ``d = 3`` for FetchPush (gripper xyz relative to its reset position).

    Raises:
        ValueError: unknown ``env_id`` (the message lists the supported ids), or bad ``n``.
        ImportError: pytorch-kinematics, mujoco or gymnasium(-robotics) missing
            (``pip install 'torchsym[envs]'``).

    Example:
        >>> pts = sample_kinematics("Reacher-v5", 1000, seed=0)
        >>> pts.shape, bool(pts.norm(dim=1).max() <= 0.21 + 1e-6)
        (torch.Size([1000, 2]), True)
    """
    _check_args(env_id, n, seed)
    device = torch.device("cpu") if device is None else torch.device(device)
    return _points(env_id, _joints(env_id, n, seed), device=device, dtype=dtype)


def _pendulum_bounds() -> torch.Tensor:
    mujoco = _import("mujoco")
    path = os.path.join(_gym_mujoco_assets(), "inverted_pendulum.xml")
    slider = _joint_bounds(mujoco.MjModel.from_xml_path(path), ["slider"])
    hinge = torch.tensor([[-_PENDULUM_MAX_ANGLE, _PENDULUM_MAX_ANGLE]], dtype=torch.float64)
    return torch.cat([slider, hinge])


def _joints(env_id: str, n: int, seed: int) -> torch.Tensor:
    """``(n, k)`` float64 joint values, uniform within the limits, drawn on the CPU: the
    InvertedPendulum's ``(slider, hinge)``, Reacher's ``(joint0, joint1)``, Fetch's 7 arm
    joints (``_model(env_id).joints``)."""
    bounds = _pendulum_bounds() if env_id == "InvertedPendulum-v5" else _model(env_id).bounds
    u = torch.rand(n, bounds.shape[0], generator=torch.Generator().manual_seed(seed),
                   dtype=torch.float64)
    return bounds[:, 0] + (bounds[:, 1] - bounds[:, 0]) * u


def _points(env_id: str, q: torch.Tensor, *, device: torch.device,
            dtype: torch.dtype) -> torch.Tensor:
    """Joint values ``(n, k)`` -> end-effector points ``(n, d)`` (see the module docstring)."""
    q = q.to(device=device, dtype=dtype)
    if env_id == "InvertedPendulum-v5":
        return torch.stack([q[:, 0], torch.cos(q[:, 1])], dim=1)
    tip = _fk(_chain_on(env_id, dtype, device), q)
    if env_id == "Reacher-v5":
        return tip[:, :2].contiguous()
    model = _model(env_id)
    origin = model.origin.to(device=device, dtype=dtype)
    rotation = model.rotation.to(device=device, dtype=dtype)
    return (tip - origin) @ rotation.T
