"""``train(env_id, agent, group="online")``: the group discovered from the agent's own stream.

The agent acts from step 0 with no symmetry (the trivial group). Its training env reports the
end effector after every step (:func:`torchsym.envs.wrap_effector`), and an
:class:`~torchsym.discovery.online.OnlineDiscovery` watches that stream, set up as for
exploration (:func:`torchsym.discovery.streams.stream_tracker`). Every ``every`` points the tracker is updated, and when its
confirmed group changes the agent takes it up in place:

* ``augment``: the augmenter is rebuilt on the new group's representations (a continuous group
  through its discretisation, :data:`~torchsym.rl.train.CONTINUOUS_CHECK` turns);
* ``canonical``: the frame of every network (actor, critics and their targets) is replaced by
  the new group's (:func:`torchsym.models.frame_for`); the networks keep their weights, which
  now read canonical observations of a larger group.

The weight-sharing ``equivariant`` agent is not offered: its layers are built for one group,
and a larger group means other layers (fewer free weights); rebuilding them mid-run would throw
the training away. Discover first (``group="discover"``) for that agent.

A group is taken up only when the dynamics check accepts it (when asked and the env's state can
be set), the spec can lift it to observations and actions, and its centre is the spec's symmetry
origin (an effector measured elsewhere needs :meth:`~torchsym.envs.EnvSymmetrySpec.with_origin`
first). A refused group is tried again once a later proposal has moved its centre or refined
its elements. Every proposal, confirmation, take-up and refusal is an event with its env step, in
``TrainResult.group_events`` and ``config.json``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from torchsym.groups.group import Group

__all__ = ["ONLINE_AGENTS", "OnlineGroup"]

ONLINE_AGENTS = ("augment", "canonical")
"""The agents that can take up a group in place during training."""

EVERY = 500  # effector points per tracker update


class OnlineGroup:
    """Watches a training env's effector stream and hands each newly confirmed group to ``learner``.

    Args:
        env_id: the env (for its effector's dimension and the spec).
        spec: its :class:`~torchsym.envs.EnvSymmetrySpec`.
        learner: the agent (:class:`~torchsym.rl.SAC` or :class:`~torchsym.rl.DQN`), variant
            ``augment`` or ``canonical``.
        seed: the tracker's seed.
        check: ``check(group)`` raises ``ValueError`` when the dynamics contradict ``group``
            (``None``: no check).
        continuous_check: turns per coset for a continuous group's discretisation.
        every: points per tracker update.
    """

    def __init__(self, env_id: str, spec, learner, *, seed: int, check: Callable[[Group], None] | None,
                 continuous_check: int, every: int = EVERY):
        from torchsym.discovery.streams import stream_tracker

        if learner.variant not in ONLINE_AGENTS:
            raise ValueError(f"group='online' needs agent in {ONLINE_AGENTS}, got {learner.variant!r}")
        self.env_id, self.spec, self.learner = env_id, spec, learner
        self.check, self.continuous_check, self.every = check, continuous_check, every
        self.tracker = stream_tracker(env_id, spec.dim, seed)
        self.group = Group.trivial(spec.dim)  # what the agent uses now
        self.events: list[dict] = []
        self._pending: list[np.ndarray] = []
        self._step = 0
        self._origin = None
        self._refused: list[tuple[Group, torch.Tensor | None]] = []  # with the centre it was refused about

    def record(self, point: np.ndarray) -> None:
        """One effector point of the training stream (:class:`~torchsym.rl.rollout.EnvLoop`'s hook)."""
        self._pending.append(np.asarray(point, dtype=np.float64))

    def after_step(self, step: int) -> None:
        """Update the tracker once ``every`` points are in; take up a newly confirmed group."""
        if len(self._pending) < self.every:
            return
        self._step = step
        for e in self.tracker.update(torch.from_numpy(np.stack(self._pending))):
            self.events.append({"step": step, "event": e["event"], "group": e["group"], "points": e["points"]})
        self._pending = []
        found = self.tracker.confirmed_group
        if found == self.group or found.order == 1 or self._was_refused(found):
            return
        if found.order <= self.group.order:
            return  # a group is only ever grown: a revoked larger one leaves the agent's as it is
        self._take(found)

    def _take(self, found: Group) -> None:
        used = found if found.is_finite or self.learner.variant == "canonical" else found.discretize(self.continuous_check)
        finite = used if used.is_finite else used.discretize(self.continuous_check)
        try:
            self._check_origin(finite)
            if self.check is not None:
                self.check(finite)
            obs_rep, act_rep = self.spec.representations(finite)
            if self.learner.variant == "augment":
                from torchsym.rl.augment import Augmenter

                self.learner.augmenter = Augmenter(obs_rep, act_rep, self.learner.offset.numpy())
            else:
                from torchsym.models import frame_for

                _swap_frame(self.learner, frame_for(self.spec, used))
        except ValueError as exc:
            self.events.append({"step": self._step, "event": "refused", "group": found.name, "why": str(exc)})
            self._refused.append((found, self._centre()))
            return
        self.group = found
        self.events.append({"step": self._step, "event": "taken up", "group": used.name})

    def _centre(self) -> torch.Tensor | None:
        return self.tracker.confirmed_centre  # not report(): that builds every hypothesis's dict

    def _was_refused(self, found: Group) -> bool:
        """``found`` was refused about the centre the tracker reports now. A later proposal,
        on more points, re-estimates the centre and refines the elements (a mirror tilted by a
        degree, a centre a few millimetres off, are refused by the spec): the group is tried
        again then, at most once per proposal (``O(log N)`` times)."""
        centre = self._centre()
        for group, at in self._refused:
            same_centre = (at is None) == (centre is None) and (at is None or torch.equal(at, centre))
            if group == found and same_centre:
                return True
        return False

    def _check_origin(self, group: Group) -> None:
        """The confirmed centre is the spec's origin in the directions ``group`` moves, within the
        tolerance by which the tracker tells two centres apart."""
        from torchsym.discovery.centre import moved_directions
        from torchsym.discovery.proposals import CENTRE_TOL

        centre = self._centre()
        if centre is None:
            return
        if self._origin is None:
            self._origin = torch.as_tensor(np.asarray(self.spec.origin_point(), dtype=np.float64))
        basis = moved_directions(group.elements.double())
        gap = float((basis.T @ (centre - self._origin)).norm())
        if gap > CENTRE_TOL * self.tracker.spread:
            raise ValueError(f"the confirmed centre {centre.tolist()} is {gap:.3g} from the spec's symmetry origin "
                             f"{self._origin.tolist()} where {group.name} moves points (use spec.with_origin)")


def _swap_frame(learner, frame) -> None:
    """Every canonicalising network of ``learner`` (targets included) reads ``frame`` from now on."""
    from torchsym.nn.frames import Frame

    learner.frame = frame
    for value in vars(learner).values():
        if isinstance(value, torch.nn.Module):
            for module in value.modules():
                if isinstance(getattr(module, "frame", None), Frame):
                    module.frame = frame
