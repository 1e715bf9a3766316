"""How an environment's observations and actions transform under a workspace symmetry.

Discovery finds a group :math:`G \\subset O(d)` acting on the end-effector workspace. An agent
sees observations and emits actions, so each :math:`g \\in G` has to be *lifted*: every
observation and action component gets a :class:`Kind` saying how it transforms,

========================  ==========================================================  ========
kind                      block for a workspace element :math:`g` (``d x d``)          size
========================  ==========================================================  ========
:func:`scalar`            :math:`I` (distances, cosines of relative angles)              n
:func:`pseudo_scalar`     :math:`\\det g \\cdot I` (angles, angular velocities, torques)   n
:func:`vector`            :math:`g` (positions, velocities, directions)                  d
:func:`planar_vector`     the ``xy`` block of :math:`g` (needs ``g`` to keep the plane)   2
:func:`pseudo_vector`     :math:`\\det g \\cdot g` (angular velocity in 3-D, small rotations)  d
:func:`component`         :math:`g_{ii}` (the cart's x under :math:`x \\to -x`)           1
:func:`custom`            any callable ``g -> (n, n)``                                  n
:func:`tabulated`         explicit blocks for a finite set of elements (inferred)      n
:func:`angle`             (state only, nonlinear) a direction angle ``q`` goes to the
                          angle of :math:`g (\\cos q, \\sin q)`                          1
========================  ==========================================================  ========

and an :class:`EnvSymmetrySpec` assigns kinds to the components of one environment's
observation, action and (for :func:`torchsym.verify`) simulator state. Positions are measured
from a *symmetry origin* (the point the workspace was centred on), so the observation transforms
affinely,

.. math:: g \\cdot s = o + \\rho_{obs}(g)\\,(s - o),

with :attr:`EnvSymmetrySpec.obs_offset` the vector :math:`o` (the origin placed in the positional
components, zero elsewhere); :meth:`EnvSymmetrySpec.representations` gives :math:`\\rho_{obs}` and
:math:`\\rho_{act}` as :class:`~torchsym.groups.representations.Representation` of the group,
each field checked to be a homomorphism.

The package holds the vocabulary (``kinds.py``: :class:`Kind` and its constructors), the spec
(``spec.py``: :class:`Field`, :class:`EnvSymmetrySpec`) and the registry with the built-in specs
of CartPole, InvertedPendulum, Reacher and FetchPush (``catalogue.py``). A canonicalising frame
is built from a spec elsewhere, by :func:`torchsym.models.frame_for`: a spec describes the
environment and depends on no network.

A spec says how components *would* transform; whether the dynamics agree is a separate question,
answered by :func:`torchsym.verify` against the simulator.

Example:
    >>> from torchsym.envs import get_spec
    >>> spec = get_spec("Reacher-v5")
    >>> group = spec.default_group()          # D8, a discretised O(2)
    >>> obs_rep, act_rep = spec.representations(group)
    >>> obs_rep.size, act_rep.size, group.order
    (10, 2, 16)
"""


from torchsym.envs.specs.catalogue import get_spec, register_spec, registered_specs
from torchsym.envs.specs.kinds import (
    Kind,
    angle,
    component,
    custom,
    planar_vector,
    pseudo_scalar,
    pseudo_vector,
    scalar,
    tabulated,
    vector,
)
from torchsym.envs.specs.spec import EnvSymmetrySpec, Field

__all__ = [
    "Kind",
    "Field",
    "EnvSymmetrySpec",
    "scalar",
    "pseudo_scalar",
    "vector",
    "planar_vector",
    "pseudo_vector",
    "component",
    "custom",
    "angle",
    "tabulated",
    "get_spec",
    "register_spec",
    "registered_specs",
]
