"""A controller model that is linear in a vector of uncertain-body parameters.

The model is a :class:`~iorac_mj.dynamics.chain.ChainDynamics` holding the known terms
(links with their estimated parameters, their weights) plus, for every uncertain body,

* a rigid inertia at the carrying body's frame origin: mass ``m`` and tensor
  ``Σ_j θ_j E_j`` (body axes; basis ``E_j`` e.g. the diagonal or a full symmetric basis),
* four point weights at the load-tetrahedron vertices with masses ``p_1, p_2, p_3`` and
  ``p_4 = m − p_1 − p_2 − p_3`` (its weight; the inertia mass itself has none).

Per body the parameters are ``(m, θ_1, ..., θ_k, p_1, p_2, p_3)``; the full vector is any
permutation of the concatenation, given by ``layout`` (the IO-RAC study groups the Arm4D
vector as (body-3 inertial, body-4 inertial, body-3 vertices, body-4 vertices)).

``compensation(ζ, ζ̇) = M̂ ζ̇ + Ĉ ζ − Q̂_F − Q̂_U`` is evaluated with the *current* parameters
through the model's own terms (so the ``original`` factorisation of Ĉ is honoured), and
``regressor(ζ, ζ̇)`` returns Φ with ``compensation(θ) − compensation(0) = Φᵀ θ`` exactly for
the ``consistent`` factorisation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import mujoco
import numpy as np

from iorac_mj.dynamics.chain import (
    BodyTerm,
    ChainDynamics,
    PointLoad,
    inertial_regressor,
    tetrahedron_regressor,
)


@dataclass(frozen=True)
class UncertainBodySpec:
    """An uncertain body rigidly attached to ``body_id``.

    Attributes:
        body_id: carrying MuJoCo body (its frame origin holds the inertia).
        vertices: (4, 3) tetrahedron vertices in the body frame [m].
        inertia_basis: basis matrices (body axes) of the inertia parameters.
        names: parameter names in local order (m, inertia..., p1, p2, p3).
        rotation_body_id: body whose orientation rotates the inertia in the regressor
            (normally ``body_id``; the TAWE original used a neighbouring frame).
    """

    body_id: int
    vertices: np.ndarray
    inertia_basis: tuple[np.ndarray, ...]
    names: tuple[str, ...]
    rotation_body_id: int | None = None

    @property
    def n_params(self) -> int:
        return 1 + len(self.inertia_basis) + 3


class AdaptiveChainModel:
    """Known chain terms + uncertain tetrahedron bodies, linear in θ.

    Args:
        model: kinematic MuJoCo model (the controller's own; never the plant's data).
        known_terms, known_loads: the known part (e.g. links with estimated values).
        uncertain: the uncertain bodies.
        layout: ``layout[i] = (body_index, local_index)`` of entry i of θ; default: body by
            body in local order.
        gravity, damping: g [m/s²] and joint damping [N·m·s/rad] of the model.
        jdot: ``"exact"`` or ``"forward"`` (see ChainDynamics); fd_step its step [s].
        factorization: Ĉ factorisation used by :meth:`compensation`.
        input_matrix: B (nv × n_u), generalized force = B u; default identity.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        known_terms: Sequence[BodyTerm],
        known_loads: Sequence[PointLoad],
        uncertain: Sequence[UncertainBodySpec],
        *,
        layout: Sequence[tuple[int, int]] | None = None,
        gravity: float = 9.81,
        damping: np.ndarray | None = None,
        jdot: str = "exact",
        fd_step: float = 0.002,
        factorization: str = "consistent",
        input_matrix: np.ndarray | None = None,
    ):
        self._input_matrix = None if input_matrix is None else np.asarray(input_matrix, float)
        self.uncertain = list(uncertain)
        self.factorization = factorization
        terms = list(known_terms)
        loads = list(known_loads)
        self._unc_term = []
        self._unc_loads = []
        for b, spec in enumerate(self.uncertain):
            self._unc_term.append(len(terms))
            terms.append(BodyTerm(spec.body_id, 0.0, np.zeros((3, 3)), np.zeros(3), name=f"uncertain{b}"))
            self._unc_loads.append(np.arange(len(loads), len(loads) + 4))
            for v, vertex in enumerate(np.asarray(spec.vertices, float)):
                loads.append(PointLoad(spec.body_id, vertex, 0.0, name=f"uncertain{b}_p{v + 1}"))
        self.chain = ChainDynamics(
            model, terms, loads, gravity=gravity, damping=damping, jdot=jdot, fd_step=fd_step
        )
        if layout is None:
            layout = [(b, j) for b, s in enumerate(self.uncertain) for j in range(s.n_params)]
        self.layout = [(int(b), int(j)) for b, j in layout]
        self.parameter_names = tuple(self.uncertain[b].names[j] for b, j in self.layout)
        self.theta = np.zeros(len(self.layout))
        self._scatter = [np.array([i for i, (bb, _) in enumerate(self.layout) if bb == b]) for b in range(len(self.uncertain))]
        self._local = [np.array([j for (bb, j) in self.layout if bb == b]) for b in range(len(self.uncertain))]
        self._load_z_idx = None

    @property
    def nv(self) -> int:
        return self.chain.nv

    def set_parameters(self, theta: np.ndarray) -> None:
        """Write θ into the uncertain bodies' terms and loads."""
        theta = np.asarray(theta, float)
        self.theta = theta.copy()
        for b, spec in enumerate(self.uncertain):
            local = np.zeros(spec.n_params)
            local[self._local[b]] = theta[self._scatter[b]]
            k = len(spec.inertia_basis)
            m = local[0]
            inertia = np.tensordot(local[1 : 1 + k], np.array(spec.inertia_basis), axes=1)
            self.chain.set_term(self._unc_term[b], m, inertia)
            p = local[1 + k : 4 + k]
            self.chain.set_load_mass(self._unc_loads[b], np.array([p[0], p[1], p[2], m - p.sum()]))

    def update(self, q: np.ndarray, qd: np.ndarray) -> None:
        self.chain.update(q, qd)

    def observe(self, measurement) -> tuple[np.ndarray, np.ndarray]:
        """IO-RAC model protocol: evaluate at the measured joint state (control
        coordinates = joint coordinates)."""
        self.chain.update(measurement.q, measurement.qd)
        return self.chain.q, self.chain.qd

    def input_matrix(self) -> np.ndarray | None:
        """B with generalized force = B u; ``None`` means the identity (pure joint
        torques, as for Arm4D where J_u = I)."""
        return self._input_matrix

    def mass_matrix(self) -> np.ndarray:
        return self.chain.mass_matrix()

    def coriolis_matrix(self, factorization: str | None = None) -> np.ndarray:
        return self.chain.coriolis_matrix(factorization or self.factorization)

    def generalized_force(self) -> np.ndarray:
        """Q̂_F + Q̂_U: weights (links and tetrahedron loads) and damping (right-hand side)."""
        return self.chain.gravity_force() + self.chain.damping_force()

    def compensation(self, zeta: np.ndarray, zeta_dot: np.ndarray) -> np.ndarray:
        """``M̂ ζ̇ + Ĉ ζ − Q̂_F − Q̂_U`` with the current parameters (generalized force)."""
        return self.mass_matrix() @ zeta_dot + self.coriolis_matrix() @ zeta - self.generalized_force()

    def regressor(self, zeta: np.ndarray, zeta_dot: np.ndarray) -> np.ndarray:
        """Φ (n_θ × nv) in ``layout`` order (consistent factorisation of the inertial part)."""
        chain = self.chain
        load_z = chain.load_z_jacobians()
        out = np.empty((len(self.layout), chain.nv))
        for b, spec in enumerate(self.uncertain):
            Jv, Jw, Jv_dot, Jw_dot = chain.term_jacobians(self._unc_term[b])
            rot_body = spec.body_id if spec.rotation_body_id is None else spec.rotation_body_id
            R = chain.rotation[rot_body]
            inertial = inertial_regressor(
                Jv, Jw, Jv_dot, Jw_dot, R, chain.qd, zeta, zeta_dot, spec.inertia_basis
            )
            local = tetrahedron_regressor(inertial, load_z[self._unc_loads[b]], chain.gravity)
            out[self._scatter[b]] = local[self._local[b]]
        return out
