"""What the Arm4D IO-RAC model can identify of its uncertain bodies (docs/arm4d.md A11).

The controller's parameters θ (7 for ``link4``, 14 for ``link34``, order of
:func:`~iorac_mj.robots.arm4d.parameter_names`) enter M, C and g linearly. With bodies on
links 3 and 4 two directions of θ change none of them (exact null directions, because
joint 4 turns link 4 about the x axis it shares with link 3):

* ``inertia_split``: n = (−1, −1, +1, +1) on (I3yy, I3zz, I4yy, I4zz) moves the tensor
  1 − x̂x̂ᵀ from link 3 to link 4; ω₄ − ω₃ is along x̂, so the kinetic energy does not
  change (ΔC along n is skew with ΔC q̇ = 0);
* ``first_moment_x_split``: p3_1 − p3_2 − p4_1 + p4_2 moves weight along the common x
  axis from link 4's tetrahedron to link 3's (v₁ − v₂ = −2r x̂): the total weight and its
  moment about every joint stay the same.

The study's update θ̂ ← θ̂ − Δt Γ⁻¹ Φ ξ conserves nᵀΓθ̂ for each (Γ = diag(1/γ⁻¹));
when the other directions converge, the estimate ends at θ* + α n with
α = nᵀΓ(θ₀ − θ*) / nᵀΓn (:func:`predicted_null_offset`).

The identifiable quantities reported (:func:`identifiable_quantities`), 7 for ``link4``
and 12 = 14 − 2 for ``link34``: the masses, the x moments (I3xx, I4xx), the moment
combinations of the paper's Eq. 22, and the weights' first moments h_k = Σ_i p_i v_i
[kg·m] (link-k frame) with only h3_x + h4_x for the shared x axis.

With the consistent bodies of the rigid plant (``uncertain_body="consistent"``, 10 standard
parameters per body, docs/arm4d.md A13.3) ``link4`` has no null direction and ``link34``
three, each moving something that joint 4 cannot tell apart from link 3 (p = the frame-4
origin in frame 3, x̂ the joint-4 axis, shared by both frames):

* ``mass_at_joint4``: a point mass at the frame-4 origin moved from body 3 to body 4
  (m4 +1; m3 −1, h3 −p, I3 −S(p), S(p) = |p|²1 − ppᵀ);
* ``first_moment_x``: a first moment along the joint axis moved likewise (h4x +1; h3x −1,
  I3 −D, D = dS(p + s x̂)/ds = 2 p_x 1 − x̂pᵀ − p x̂ᵀ);
* ``inertia_split``: a tensor 1 − x̂x̂ᵀ moved from body 3 to body 4 (as for the study body).

The 17 identifiable quantities are the regrouped (base) parameters: link 3 with what it
cannot separate from link 4 lumped in (m3 + m4, h3 + m4 p + h4x x̂, and the 6 entries of
I3 + m4 S(p) + h4x D + I4zz (1 − x̂x̂ᵀ)) and link 4's remaining h4y, h4z, I4xx, I4yy − I4zz,
I4xy, I4xz, I4yz.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import mujoco
import numpy as np

from iorac_mj.dynamics.consistent import point_inertia, tensor_from_vector, vector_from_tensor
from iorac_mj.errors import ConfigError
from iorac_mj.robots.arm4d import params as P
from iorac_mj.robots.arm4d.controller_model import CASES, parameter_names

__all__ = [
    "null_directions",
    "predicted_null_offset",
    "predicted_null_offsets",
    "first_moments",
    "identifiable_quantities",
    "identifiable_matrix",
]


def _check(case: str) -> None:
    if case not in CASES:
        raise ConfigError(f"case must be one of {CASES}, got {case!r}")


def _vector(case: str, coefficients: dict[str, float], uncertain_body: str = "study") -> np.ndarray:
    names = list(parameter_names(case, uncertain_body))
    v = np.zeros(len(names))
    for name, c in coefficients.items():
        v[names.index(name)] = c
    return v


#: the exact null directions of the ``link34`` model, as coefficients on named parameters
NULL_DIRECTIONS_LINK34 = {
    "inertia_split": {"I3yy": -1.0, "I3zz": -1.0, "I4yy": 1.0, "I4zz": 1.0},
    "first_moment_x_split": {"p3_1": 1.0, "p3_2": -1.0, "p4_1": -1.0, "p4_2": 1.0},
}


#: the joint-4 axis in frames 3 and 4 (the model's hinge axis of j4; checked by the tests)
JOINT4_AXIS = np.array([1.0, 0.0, 0.0])


@functools.cache
def _joint4_origin() -> tuple[float, float, float]:
    spec = mujoco.MjSpec.from_file(str(P.ROBOT_MJCF))
    return tuple(float(v) for v in spec.body("link4").pos)


def joint4_origin() -> np.ndarray:
    """p: the frame-4 origin in frame 3 [m] (the MJCF's ``link4`` body position)."""
    return np.array(_joint4_origin())


def _D(p: np.ndarray) -> np.ndarray:
    """dS(p + s x̂)/ds at s = 0, S the point inertia (the first moment moved along joint 4)."""
    x = JOINT4_AXIS
    return 2.0 * (p @ x) * np.eye(3) - np.outer(x, p) - np.outer(p, x)


#: body 3's tensor entries (fullinertia order, as the consistent parameters)
_I3_NAMES = P.consistent_parameter_names(3)[4:]


def _consistent_null_directions() -> dict[str, dict[str, float]]:
    p = joint4_origin()
    x = JOINT4_AXIS
    mass = {"m4": 1.0, "m3": -1.0, "h3x": -p[0], "h3y": -p[1], "h3z": -p[2]}
    mass.update({n: -v for n, v in zip(_I3_NAMES, vector_from_tensor(point_inertia(p)), strict=True)})
    moment = {"h4x": 1.0, "h3x": -1.0}
    moment.update({n: -v for n, v in zip(_I3_NAMES, vector_from_tensor(_D(p)), strict=True)})
    split = dict(zip(_I3_NAMES, vector_from_tensor(np.eye(3) - np.outer(x, x)), strict=True))
    split.update({"I4yy": -1.0, "I4zz": -1.0, "I4xx": 0.0})
    clean = lambda d: {k: v for k, v in d.items() if v != 0.0}  # noqa: E731
    return {"mass_at_joint4": clean(mass), "first_moment_x": clean(moment), "inertia_split": clean(split)}


def null_directions(case: str, uncertain_body: str = "study") -> dict[str, np.ndarray]:
    """The exact null directions of ``case`` (name → θ-vector): none for ``link4``, the two
    (study body) or three (consistent body) of the module docstring for ``link34``."""
    _check(case)
    if case == "link4":
        return {}
    if uncertain_body == "consistent":
        return {n: _vector(case, c, uncertain_body) for n, c in _consistent_null_directions().items()}
    return {name: _vector(case, c) for name, c in NULL_DIRECTIONS_LINK34.items()}


def predicted_null_offset(
    direction: np.ndarray, theta0: np.ndarray, theta_star: np.ndarray, gamma_inv: np.ndarray
) -> float:
    """α with θ̂ → θ* + α n: the offset along ``direction`` n that the conserved nᵀΓθ̂
    (Γ = diag(1/``gamma_inv``)) leaves when every other direction has converged."""
    w = np.asarray(direction, float) / np.asarray(gamma_inv, float)
    return float(w @ (np.asarray(theta0, float) - np.asarray(theta_star, float)) / (w @ direction))


def predicted_null_offsets(
    directions: Sequence[np.ndarray], theta0: np.ndarray, theta_star: np.ndarray, gamma_inv: np.ndarray
) -> np.ndarray:
    """α (one per direction) with θ̂ → θ* + Σ α_i n_i: the offsets that the conserved
    n_iᵀΓθ̂ leave when every other direction has converged, α = (NᵀΓN)⁻¹ NᵀΓ(θ₀ − θ*).
    Directions with disjoint supports (the study's body) decouple into
    :func:`predicted_null_offset` each (computed so, to the same bits); the consistent
    body's three overlap and are solved jointly."""
    if len(directions) == 0:
        return np.zeros(0)
    N = np.column_stack([np.asarray(n, float) for n in directions])
    G = N.T @ (N / np.asarray(gamma_inv, float)[:, None])
    if np.count_nonzero(G - np.diag(np.diag(G))) == 0:
        return np.array([predicted_null_offset(n, theta0, theta_star, gamma_inv) for n in directions])
    rhs = N.T @ ((np.asarray(theta0, float) - np.asarray(theta_star, float)) / np.asarray(gamma_inv, float))
    return np.linalg.solve(G, rhs)


def _bodies(case: str) -> list[P.UncertainBody]:
    return [P.UNCERTAIN_LINK3, P.UNCERTAIN_LINK4] if case == "link34" else [P.UNCERTAIN_LINK4]


def first_moments(theta: np.ndarray, case: str) -> dict[int, np.ndarray]:
    """h_k = Σ_i p_i v_i (3) [kg·m] of each uncertain body's weight, link-k frame
    (p₄ = m − p₁ − p₂ − p₃), keyed by link number."""
    _check(case)
    th = np.asarray(theta, float)
    out = {}
    for b, body in enumerate(_bodies(case)):
        m, p3 = (th[4 * b], th[8 + 3 * b : 11 + 3 * b]) if case == "link34" else (th[0], th[4:7])
        out[body.link] = np.r_[p3, m - p3.sum()] @ body.vertices
    return out


def _consistent_quantities(theta: np.ndarray, case: str) -> dict[str, float]:
    v = dict(zip(parameter_names(case, "consistent"), np.asarray(theta, float), strict=True))
    body4 = {n: v[n] for n in ("h4y", "h4z", "I4xx")}
    body4["I4yy-I4zz"] = v["I4yy"] - v["I4zz"]
    body4.update({n: v[n] for n in ("I4xy", "I4xz", "I4yz")})
    if case == "link4":
        return {"m4": v["m4"], "h4x": v["h4x"], **body4, "I4zz": v["I4zz"]}
    p, x = joint4_origin(), JOINT4_AXIS
    h = np.array([v["h3x"], v["h3y"], v["h3z"]]) + v["m4"] * p + v["h4x"] * x
    I3 = tensor_from_vector([v[n] for n in _I3_NAMES])
    I = I3 + v["m4"] * point_inertia(p) + v["h4x"] * _D(p) + v["I4zz"] * (np.eye(3) - np.outer(x, x))
    out = {"m3+m4": v["m3"] + v["m4"], "h3x_R": h[0], "h3y_R": h[1], "h3z_R": h[2]}
    out.update({f"{n}_R": float(e) for n, e in zip(_I3_NAMES, vector_from_tensor(I), strict=True)})
    out.update(body4)
    return out


def identifiable_quantities(theta: np.ndarray, case: str, uncertain_body: str = "study") -> dict[str, float]:
    """The identifiable quantities of ``case`` at ``theta`` (name → value; kg, kg·m²,
    kg·m), see the module docstring. All are linear in θ (:func:`identifiable_matrix`).
    Consistent bodies: the regrouped parameters (``_R``: link 3 with link 4's inseparable
    part lumped in)."""
    _check(case)
    if uncertain_body == "consistent":
        return _consistent_quantities(theta, case)
    th = np.asarray(theta, float)
    names = list(parameter_names(case))
    v = dict(zip(names, th, strict=True))
    h = first_moments(th, case)
    if case == "link4":
        return {
            "m4": v["m4"],
            "I4xx": v["I4xx"],
            "I4yy": v["I4yy"],
            "I4zz": v["I4zz"],
            "h4_x": h[4][0],
            "h4_y": h[4][1],
            "h4_z": h[4][2],
        }
    return {
        "m3": v["m3"],
        "m4": v["m4"],
        "I3xx": v["I3xx"],
        "I4xx": v["I4xx"],
        "I4yy-I4zz": v["I4yy"] - v["I4zz"],
        "I3yy+I4zz": v["I3yy"] + v["I4zz"],
        "I3zz+I4zz": v["I3zz"] + v["I4zz"],
        "h3_y": h[3][1],
        "h3_z": h[3][2],
        "h4_y": h[4][1],
        "h4_z": h[4][2],
        "h3_x+h4_x": h[3][0] + h[4][0],
    }


def identifiable_matrix(case: str, uncertain_body: str = "study") -> tuple[Sequence[str], np.ndarray]:
    """(names, A): the identifiable quantities as rows of A (k × n_θ), A θ =
    :func:`identifiable_quantities` (θ); A has full row rank and A n = 0 for every null
    direction."""
    n = len(parameter_names(case, uncertain_body))
    base = identifiable_quantities(np.zeros(n), case, uncertain_body)
    names = list(base)
    cols = [
        np.array(list(identifiable_quantities(np.eye(n)[j], case, uncertain_body).values())) for j in range(n)
    ]
    return names, np.column_stack(cols) - np.array(list(base.values()))[:, None]
