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
the ``consistent`` factorisation. Rows of Φ for one body (docs/arm4d.md A6.1):

* ``Y_m   = Jvᵀ (Jv ζ̇ + J̇v ζ) + g Jv_z(v_4)``
* ``Y_E   = Jωᵀ Eʷ (Jω ζ̇ + J̇ω ζ) + Jωᵀ [ω]× Eʷ Jω ζ``,  ``Eʷ = R E Rᵀ``, ``ω = Jω q̇``
* ``Y_pi  = g (Jv_z(v_i) − Jv_z(v_4))``, i = 1, 2, 3 (the weights moved to the left-hand side).

The per-tick algebra runs in compiled kernels (:mod:`iorac_mj.kernels.iorac_chain`) on the
chain's :class:`~iorac_mj.dynamics.chain.ChainArrays`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import mujoco
import numpy as np

from iorac_mj.dynamics.chain import BodyTerm, ChainDynamics, ChainModel, PointLoad, factorization_code
from iorac_mj.kernels import iorac_chain as K

#: most parameters one uncertain body may have (the kernels' local buffer)
MAX_BODY_PARAMETERS = 16


class RegressorArrays(NamedTuple):
    """The uncertain bodies as the kernels of :mod:`iorac_mj.kernels.iorac_chain` take them
    (constant after construction).

    Attributes:
        unc_index: (B, 7) per body: its mass point, the body rotating its inertia basis in
            the regressor, the number k of basis tensors, its four vertex loads.
        unc_basis: (B, k_max, 3, 3) the inertia basis tensors (body axes).
        layout: (n_θ, 2) (body, local index) of every entry of θ.
    """

    unc_index: np.ndarray
    unc_basis: np.ndarray
    layout: np.ndarray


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


class AdaptiveChainModel(ChainModel):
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
        #: the kernels' code of ``factorization``
        self.factorization_code = factorization_code(factorization)
        for spec in self.uncertain:
            if spec.n_params > MAX_BODY_PARAMETERS:
                raise ValueError(f"an uncertain body may have at most {MAX_BODY_PARAMETERS} parameters")
        terms = list(known_terms)
        loads = list(known_loads)
        unc_term, unc_loads = [], []
        for b, spec in enumerate(self.uncertain):
            unc_term.append(len(terms))
            terms.append(BodyTerm(spec.body_id, 0.0, np.zeros((3, 3)), np.zeros(3), name=f"uncertain{b}"))
            unc_loads.append(list(range(len(loads), len(loads) + 4)))
            for v, vertex in enumerate(np.asarray(spec.vertices, float)):
                loads.append(PointLoad(spec.body_id, vertex, 0.0, name=f"uncertain{b}_p{v + 1}"))
        self.chain = ChainDynamics(
            model, terms, loads, gravity=gravity, damping=damping, jdot=jdot, fd_step=fd_step
        )
        if layout is None:
            layout = [(b, j) for b, s in enumerate(self.uncertain) for j in range(s.n_params)]
        self.layout = [(int(b), int(j)) for b, j in layout]
        self.parameter_names = tuple(self.uncertain[b].names[j] for b, j in self.layout)
        #: the current θ (updated in place: a kernel may write it, see set_parameters)
        self.theta = np.zeros(len(self.layout))
        # the kernels' description of the uncertain bodies (see iorac_mj.kernels.iorac_chain)
        n_bodies = len(self.uncertain)
        k_max = max((len(s.inertia_basis) for s in self.uncertain), default=0)
        #: (B,) the chain term of every uncertain body
        self.uncertain_terms = np.array(unc_term, dtype=np.int64)
        self._unc_index = np.zeros((n_bodies, 7), dtype=np.int64)
        self._unc_basis = np.zeros((n_bodies, max(k_max, 1), 3, 3))
        for b, spec in enumerate(self.uncertain):
            rot = spec.body_id if spec.rotation_body_id is None else spec.rotation_body_id
            k = len(spec.inertia_basis)
            self._unc_index[b] = [self.chain.term_mass_point(unc_term[b]), rot, k, *unc_loads[b]]
            self._unc_basis[b, :k] = np.asarray(spec.inertia_basis, float).reshape(k, 3, 3)
        self._layout = np.array(self.layout, dtype=np.int64).reshape(-1, 2)
        a = self.chain.arrays
        self._geometry = (a.jac, a.jac_dot, a.rotation)
        self._mass_points = (a.mass_point, a.mass_point_body, a.mass_point_mass, a.mass_point_inertia)
        self._load_points = (a.load_point, a.load_body, a.load_offset)
        self.regressor_arrays = RegressorArrays(self._unc_index, self._unc_basis, self._layout)

    def set_parameters(self, theta: np.ndarray) -> None:
        """Write θ into :attr:`theta` (in place) and the uncertain bodies' terms and loads
        (:func:`~iorac_mj.kernels.iorac_chain.set_parameters`, which a fused tick may call
        itself on :attr:`theta`, :attr:`uncertain_terms` and the chain's arrays)."""
        self.theta[:] = theta
        a = self.chain.arrays
        K.set_parameters(
            self.theta,
            self._layout,
            self.uncertain_terms,
            self._unc_index,
            self._unc_basis,
            a.term_mass,
            a.term_inertia,
            a.term_slot,
            a.mass_point_mass,
            a.mass_point_inertia,
            a.load_mass,
        )

    def input_matrix(self) -> np.ndarray | None:
        """B with generalized force = B u; ``None`` means the identity (pure joint
        torques, as for Arm4D where J_u = I)."""
        return self._input_matrix

    def control_terms(
        self, zeta: np.ndarray, zeta_dot: np.ndarray, xi: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """One control tick's terms in one compiled pass: ``(compensation(ζ, ζ̇),
        regressor(ζ, ζ̇), ξᵀ M̂ ξ)`` (the same values as the three separate methods)."""
        ch = self.chain
        compensation = np.empty(ch.nv)
        phi = np.empty((len(self.layout), ch.nv))
        xMx = K.control_terms(
            *self._geometry,
            *self._mass_points,
            *self._load_points,
            ch.arrays.load_mass,
            ch.gravity,
            ch.damping,
            ch.qd,
            np.asarray(zeta, float),
            np.asarray(zeta_dot, float),
            np.asarray(xi, float),
            self.factorization_code,
            *self.regressor_arrays,
            compensation,
            phi,
        )
        return compensation, phi, float(xMx)

    def regressor(self, zeta: np.ndarray, zeta_dot: np.ndarray) -> np.ndarray:
        """Φ (n_θ × nv) in ``layout`` order (consistent factorisation of the inertial part)."""
        ch = self.chain
        out = np.empty((len(self.layout), ch.nv))
        K.regressor(
            *self._geometry,
            self._mass_points[0],
            *self._load_points,
            ch.gravity,
            ch.qd,
            np.asarray(zeta, float),
            np.asarray(zeta_dot, float),
            *self.regressor_arrays,
            out,
        )
        return out
