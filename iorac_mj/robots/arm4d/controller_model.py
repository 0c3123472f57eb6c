"""The Arm4D controller-side models, built on :mod:`iorac_mj.dynamics`: the IO-RAC
controller model (estimated links + uncertain bodies on links 3 and/or 4), its true
parameters θ*, and the true plant's terms as a :class:`ChainDynamics` (for checks).

Conventions (docs/arm4d.md A3): in the ``original`` model a link's mass and inertia sit at its
frame origin while its weight acts at the COM; in the ``rigid`` model mass, inertia and
weight are at the COM. The controller's known links follow the chosen plant convention.

Uncertain bodies (``uncertain_body``): ``"study"`` (default) has its inertia at the frame
origin and its weight on the load tetrahedron (docs/arm4d.md A5.2), so with the rigid plant
θ* does not make the model exact (the study's structure against a consistent arm);
``"consistent"`` is a rigid body in its 10 standard parameters (docs/arm4d.md A13), for the
rigid plant only, with which θ* makes the model equal the rigid plant.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from iorac_mj.dynamics.adaptive import AdaptiveChainModel, UncertainBodySpec
from iorac_mj.dynamics.chain import DIAGONAL_INERTIA_BASIS, BodyTerm, ChainDynamics, PointLoad
from iorac_mj.dynamics.consistent import ConsistentBodySpec, ConsistentChainModel
from iorac_mj.errors import ConfigError
from iorac_mj.robots.arm4d import params as P
from iorac_mj.robots.arm4d.params import PLANTS, UNCERTAIN_BODIES

#: unknown-body cases: on link 4 only (7 parameters) or on links 3 and 4 (14)
CASES = ("link4", "link34")
#: controller-model fidelity: the original code's factorisation and J̇, or the corrected one
FIDELITIES = ("original", "corrected")


def link_body_ids(model: mujoco.MjModel) -> list[int]:
    """MuJoCo body ids of link1..link4."""
    ids = []
    for name in P.LINK_NAMES:
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        if bid < 0:
            raise ConfigError(f"model '{model.names[:20]!r}' has no body named {name!r}")
        ids.append(bid)
    return ids


def link_terms(
    model: mujoco.MjModel, params: P.Arm4DParameters, plant: str = "original"
) -> tuple[list[BodyTerm], list[PointLoad]]:
    """Rigid inertias and weights of the four links of ``params``."""
    if plant not in PLANTS:
        raise ConfigError(f"plant must be one of {PLANTS}, got {plant!r}")
    ids = link_body_ids(model)
    terms, loads = [], []
    for k, (bid, link) in enumerate(zip(ids, params.links, strict=False)):
        com = np.array(link.com, float)
        offset = np.zeros(3) if plant == "original" else com
        terms.append(BodyTerm(bid, link.mass, link.tensor(), offset, name=f"link{k + 1}"))
        loads.append(PointLoad(bid, com, link.mass, name=f"link{k + 1}_weight"))
    return terms, loads


def plant_dynamics(
    model: mujoco.MjModel,
    params: P.Arm4DParameters = P.DEFAULT_PARAMETERS,
    plant: str = "original",
    jdot: str = "exact",
) -> ChainDynamics:
    """The plant's own terms (true parameters) as a :class:`ChainDynamics`."""
    terms, loads = link_terms(model, params, plant)
    return ChainDynamics(
        model, terms, loads, gravity=params.gravity, damping=np.full(4, params.damping), jdot=jdot
    )


def uncertain_specs(model: mujoco.MjModel, case: str) -> list[UncertainBodySpec]:
    """The uncertain bodies of ``case`` on ``model``'s link bodies (diagonal inertia basis,
    tetrahedron vertices in the link frames)."""
    ids = link_body_ids(model)
    bodies = {"link4": [P.UNCERTAIN_LINK4], "link34": [P.UNCERTAIN_LINK3, P.UNCERTAIN_LINK4]}[case]
    return [
        UncertainBodySpec(ids[b.link - 1], b.vertices, DIAGONAL_INERTIA_BASIS, b.parameter_names)
        for b in bodies
    ]


def check_uncertain_body(uncertain_body: str, plant: str) -> None:
    """Raise :class:`ConfigError` for an unknown body model or ``"consistent"`` with a
    plant other than ``"rigid"`` (the original plant has no first-moment coupling, so no
    rigid body reproduces it: docs/arm4d.md A13)."""
    if uncertain_body not in UNCERTAIN_BODIES:
        raise ConfigError(f"uncertain body must be one of {UNCERTAIN_BODIES}, got {uncertain_body!r}")
    if uncertain_body == "consistent" and plant != "rigid":
        raise ConfigError(
            "the consistent uncertain body needs the rigid plant (--plant rigid): the original "
            "plant has no first-moment coupling for a rigid body to match"
        )


def consistent_specs(model: mujoco.MjModel, case: str) -> list[ConsistentBodySpec]:
    """The consistent uncertain bodies of ``case`` on ``model``'s link bodies (docs/arm4d.md
    A13.2). The tetrahedron vertices only carry the representation's point masses (any four
    affinely independent points give the same model; these surround the estimated COM)."""
    ids = link_body_ids(model)
    bodies = {"link4": [P.UNCERTAIN_LINK4], "link34": [P.UNCERTAIN_LINK3, P.UNCERTAIN_LINK4]}[case]
    return [
        ConsistentBodySpec(ids[b.link - 1], b.vertices, P.consistent_parameter_names(b.link)) for b in bodies
    ]


def build_controller_model(
    model: mujoco.MjModel,
    case: str = "link34",
    fidelity: str = "original",
    plant: str = "original",
    *,
    timestep: float = P.TIMESTEP,
    uncertain_body: str = "study",
) -> AdaptiveChainModel | ConsistentChainModel:
    """The IO-RAC controller model (docs/arm4d.md A5.3).

    Args:
        model: the controller's own kinematic MjModel (e.g. ``arm4d.load()``; only its kinematics are used).
        case: ``"link4"`` (unknown body on link 4, 7 parameters; 10 consistent) or
            ``"link34"`` (14; 20 consistent).
        fidelity: ``"original"``: Ĉ in the original factorisation with the forward-difference
            J̇ (step = plant step); ``"corrected"``: consistent factorisation, exact J̇.
        plant: convention of the known links (see module docstring).
        uncertain_body: ``"study"`` (tetrahedron body, A5.2) or ``"consistent"`` (standard
            parameters, A13; needs ``plant="rigid"``).
    """
    if case not in CASES:
        raise ConfigError(f"case must be one of {CASES}, got {case!r}")
    if fidelity not in FIDELITIES:
        raise ConfigError(f"fidelity must be one of {FIDELITIES}, got {fidelity!r}")
    check_uncertain_body(uncertain_body, plant)
    params = P.ESTIMATED_LINK34 if case == "link34" else P.ESTIMATED_LINK4
    terms, loads = link_terms(model, params, plant)
    numerics = dict(
        gravity=params.gravity,
        damping=np.full(4, params.damping),
        jdot="forward" if fidelity == "original" else "exact",
        fd_step=timestep,
        factorization="original" if fidelity == "original" else "consistent",
    )
    if uncertain_body == "consistent":
        return ConsistentChainModel(model, terms, loads, consistent_specs(model, case), **numerics)
    if case == "link34":
        # spec order: (m3, I3, m4, I4, p3, p4)
        layout = [(0, j) for j in range(4)] + [(1, j) for j in range(4)]
        layout += [(0, j) for j in range(4, 7)] + [(1, j) for j in range(4, 7)]
    else:
        layout = [(0, j) for j in range(7)]
    return AdaptiveChainModel(model, terms, loads, uncertain_specs(model, case), layout=layout, **numerics)


def theta_star(case: str, uncertain_body: str = "study") -> np.ndarray:
    """True uncertain parameters θ* for ``case`` (docs/arm4d.md A5.2; ``"consistent"``:
    true rigid link − estimated rigid link in standard parameters, A13)."""
    if uncertain_body == "consistent":
        if case == "link34":
            return np.concatenate([P.THETA_STAR_CONSISTENT_LINK3, P.THETA_STAR_CONSISTENT_LINK4])
        return P.THETA_STAR_CONSISTENT_LINK4.copy()
    return P.THETA_STAR_14.copy() if case == "link34" else P.THETA_STAR_14[P.LINK4_ONLY_INDEX].copy()


def estimated_com(
    theta: np.ndarray, case: str, uncertain_body: str = "study", *, min_mass: float = 1e-12
) -> dict[int, np.ndarray]:
    """Estimated COM of each uncertain body (link frame) [m]: d̂ = Σ p_i v_i / m (study) or
    h / m (consistent). ``theta`` is one estimate (n_θ,) or a history (..., n_θ); a body
    with |m̂| < ``min_mass`` [kg] has no COM (NaN)."""
    theta = np.asarray(theta, float)
    bodies = [P.UNCERTAIN_LINK3, P.UNCERTAIN_LINK4] if case == "link34" else [P.UNCERTAIN_LINK4]
    out = {}
    for b, body in enumerate(bodies):
        if uncertain_body == "consistent":
            m, first_moment = theta[..., 10 * b], theta[..., 10 * b + 1 : 10 * b + 4]
        else:
            if case == "link34":
                m, p3 = theta[..., 4 * b], theta[..., 8 + 3 * b : 11 + 3 * b]
            else:
                m, p3 = theta[..., 0], theta[..., 4:7]
            p = np.concatenate([p3, (m - p3.sum(axis=-1))[..., None]], axis=-1)
            first_moment = p @ body.vertices
        with np.errstate(divide="ignore", invalid="ignore"):
            d = first_moment / np.asarray(m)[..., None]
        out[body.link] = np.where((np.abs(m) < min_mass)[..., None], np.nan, d)
    return out


def true_com_of_difference(link: int) -> np.ndarray:
    """True COM d of the uncertain body on ``link`` (link frame) [m]."""
    true, est = P.DEFAULT_PARAMETERS.links[link - 1], (P.LINK3_ESTIMATE if link == 3 else P.LINK4_ESTIMATE)
    dm = true.mass - est.mass
    return (true.mass * np.array(true.com) - est.mass * np.array(est.com)) / dm


def parameter_names(case: str, uncertain_body: str = "study") -> Sequence[str]:
    """Names of the adaptive parameters of ``case``, in θ order."""
    if uncertain_body == "consistent":
        links = (3, 4) if case == "link34" else (4,)
        return tuple(n for k in links for n in P.consistent_parameter_names(k))
    return (
        P.PARAMETER_NAMES_14
        if case == "link34"
        else tuple(np.array(P.PARAMETER_NAMES_14)[P.LINK4_ONLY_INDEX])
    )
