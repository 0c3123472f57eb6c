"""A controller model linear in the standard inertial parameters of its uncertain bodies.

Each uncertain body is a rigid body fixed to a carrying body frame, described by its 10
standard (physically consistent) inertial parameters about that frame's origin O, in the
frame's axes (docs/arm4d.md A13):

    θ_b = (m, h_x, h_y, h_z, I_xx, I_yy, I_zz, I_xy, I_xz, I_yz)

with m the mass [kg], h = m·c the first moment [kg·m] (c the COM) and I_O the inertia about
O [kg·m²] (MuJoCo's ``fullinertia`` order). Its kinetic energy is
½ m|v_O|² + m v_O·(ω × c) + ½ ωᵀ I_O ω and its weight acts at c, so M, C and g are all
linear in θ_b and every rigid body is one θ_b: unlike the study's tetrahedron body
(:mod:`iorac_mj.dynamics.adaptive`), this one can equal a link difference exactly.

Representation. θ_b is evaluated through the chain machinery of
:mod:`iorac_mj.dynamics.chain` as four point masses p_1..p_4 at affinely independent points
v_1..v_4 of the carrying frame (inertia *and* weight) plus a massless symmetric tensor ΔI at
O. The map is a linear bijection, :func:`representation_matrix`::

    Σ p_i = m,   Σ p_i v_i = h,   ΔI = I_O − Σ p_i (|v_i|² 1 − v_i v_iᵀ)

so M, C (either factorisation of the rotational part) and the weights are the chain's for
those terms, and the regressor is Φ = Tᵀ Φ_rep with Φ_rep the rows of the point masses and
the tensor basis (consistent factorisation):

* point mass i: ``Jv_iᵀ (Jv_i ζ̇ + J̇v_i ζ) + g Jv_i,z``
* tensor basis E_j at O: ``Jωᵀ R (E_j a' + ω' × E_j b')``, a' = Rᵀ(Jω ζ̇ + J̇ω ζ),
  b' = Rᵀ Jω ζ, ω' = Rᵀ Jω q̇ (carrying-frame axes).

The pseudo-inertia of θ_b (:func:`pseudo_inertia`), J = [[½ tr(I_O) 1 − I_O, h], [hᵀ, m]],
is positive semidefinite iff θ_b is the inertia of some mass distribution (Wensing, Kim and
Slotine, IEEE RA-L 2018): the robust law projects onto that set.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from iorac_mj.dynamics.chain import BodyTerm, ChainDynamics, ChainModel, PointLoad, factorization_code
from iorac_mj.kernels import iorac_chain as K

#: names of a body's standard parameters, local order
STANDARD_PARAMETER_SUFFIXES = ("m", "hx", "hy", "hz", "Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")
#: parameters per body
N_STANDARD = 10

# (row, column) of each tensor entry of θ_b[4:10] (fullinertia order)
_TENSOR_INDEX = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def tensor_basis() -> np.ndarray:
    """(6, 3, 3) symmetric basis E_j with I = Σ θ_{4+j} E_j (fullinertia order)."""
    E = np.zeros((6, 3, 3))
    for j, (r, c) in enumerate(_TENSOR_INDEX):
        E[j, r, c] = E[j, c, r] = 1.0
    return E


def tensor_from_vector(v: np.ndarray) -> np.ndarray:
    """The symmetric 3×3 tensor of (Ixx, Iyy, Izz, Ixy, Ixz, Iyz)."""
    return np.tensordot(np.asarray(v, float), tensor_basis(), axes=1)


def vector_from_tensor(I: np.ndarray) -> np.ndarray:
    """(Ixx, Iyy, Izz, Ixy, Ixz, Iyz) of a symmetric 3×3 tensor."""
    return np.array([I[r, c] for r, c in _TENSOR_INDEX])


def point_inertia(v: np.ndarray) -> np.ndarray:
    """Inertia about the origin of a unit point mass at v: |v|² 1 − v vᵀ [m²]."""
    v = np.asarray(v, float)
    return (v @ v) * np.eye(3) - np.outer(v, v)


def standard_parameters(mass: float, com: np.ndarray, inertia_about_com: np.ndarray) -> np.ndarray:
    """θ_b of a rigid body (mass [kg], COM [m], 3×3 inertia about its COM [kg·m²], all in
    the carrying frame): (m, m c, I_c + m(|c|² 1 − c cᵀ))."""
    c = np.asarray(com, float)
    I_O = np.asarray(inertia_about_com, float) + mass * point_inertia(c)
    return np.concatenate([[mass], mass * c, vector_from_tensor(I_O)])


def pseudo_inertia(theta_b: np.ndarray) -> np.ndarray:
    """The 4×4 pseudo-inertia J(θ_b) = [[Σ, h], [hᵀ, m]], Σ = ½ tr(I_O) 1 − I_O = ∫ x xᵀ dm."""
    theta_b = np.asarray(theta_b, float)
    I = tensor_from_vector(theta_b[4:10])
    J = np.empty((4, 4))
    J[:3, :3] = 0.5 * np.trace(I) * np.eye(3) - I
    J[:3, 3] = J[3, :3] = theta_b[1:4]
    J[3, 3] = theta_b[0]
    return J


def pseudo_inertia_basis() -> np.ndarray:
    """(10, 4, 4) matrices J_j with J(θ_b) = Σ_j θ_j J_j."""
    return np.array([pseudo_inertia(np.eye(N_STANDARD)[j]) for j in range(N_STANDARD)])


def representation_matrix(points: np.ndarray) -> np.ndarray:
    """T (10×10) with (p_1..p_4, ΔI (6)) = T θ_b for the four points ``points`` (4×3,
    carrying frame [m], affinely independent)."""
    V = np.asarray(points, float).reshape(4, 3)
    A = np.vstack([np.ones(4), V.T])  # [m; h] = A p
    if not np.linalg.cond(A) < 1e10:  # scale-free test of affine independence
        raise ValueError("the representation points must be affinely independent")
    A_inv = np.linalg.inv(A)
    T = np.zeros((N_STANDARD, N_STANDARD))
    T[:4, :4] = A_inv
    # ΔI = I_O − Σ_i p_i S(v_i), p = A⁻¹ [m; h]
    S = np.array([vector_from_tensor(point_inertia(v)) for v in V])  # (4, 6)
    T[4:, :4] = -S.T @ A_inv
    T[4:, 4:] = np.eye(6)
    return T


@dataclass(frozen=True)
class ConsistentBodySpec:
    """An uncertain rigid body fixed to ``body_id`` with standard parameters θ_b.

    Attributes:
        body_id: carrying MuJoCo body (θ_b is about its frame origin, in its axes).
        points: (4, 3) affinely independent points of the carrying frame [m] that carry
            the representation's point masses (any choice gives the same dynamics; points
            around the expected COM keep the map well conditioned).
        names: the 10 parameter names, local order (m, hx, hy, hz, Ixx, ..., Iyz).
    """

    body_id: int
    points: np.ndarray
    names: tuple[str, ...]


class ConsistentChainModel(ChainModel):
    """Known chain terms + uncertain bodies in standard parameters (module docstring); an
    :class:`~iorac_mj.interfaces.AdaptiveModel` for the IO-RAC law.

    Args:
        model: kinematic MuJoCo model (the controller's own).
        known_terms, known_loads: the known part (links with estimated values).
        uncertain: the uncertain bodies; θ is their θ_b concatenated in this order.
        gravity, damping: g [m/s²] along −z_world and joint damping [N·m·s/rad].
        jdot, fd_step: J̇ exact or forward difference (see ChainDynamics).
        factorization: Ĉ factorisation of :meth:`compensation` (``"consistent"`` or
            ``"original"``); the regressor is the consistent one.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        known_terms: Sequence[BodyTerm],
        known_loads: Sequence[PointLoad],
        uncertain: Sequence[ConsistentBodySpec],
        *,
        gravity: float = 9.81,
        damping: np.ndarray | None = None,
        jdot: str = "exact",
        fd_step: float = 0.002,
        factorization: str = "consistent",
    ):
        self.uncertain = list(uncertain)
        self.factorization = factorization
        factorization_code(factorization)  # an unknown name fails here
        # per body: 4 point-mass terms then the tensor term, and 4 weights at the same points
        n_terms, n_loads, n_bodies = len(known_terms), len(known_loads), len(self.uncertain)
        terms, loads = list(known_terms), list(known_loads)
        for b, spec in enumerate(self.uncertain):
            pts = np.asarray(spec.points, float).reshape(4, 3)
            for i, v in enumerate(pts):
                terms.append(BodyTerm(spec.body_id, 0.0, np.zeros((3, 3)), v, name=f"uncertain{b}_p{i + 1}"))
            terms.append(BodyTerm(spec.body_id, 0.0, np.zeros((3, 3)), np.zeros(3), name=f"uncertain{b}_I"))
            for i, v in enumerate(pts):
                loads.append(PointLoad(spec.body_id, v, 0.0, name=f"uncertain{b}_w{i + 1}"))
        self.chain = ChainDynamics(
            model, terms, loads, gravity=gravity, damping=damping, jdot=jdot, fd_step=fd_step
        )
        self.parameter_names = tuple(n for s in self.uncertain for n in s.names)
        self.theta = np.zeros(N_STANDARD * n_bodies)
        #: (B, 10, 10) per body T, with (p_1..p_4, ΔI) = T θ_b
        self.representation = np.array([representation_matrix(s.points) for s in self.uncertain]).reshape(
            -1, N_STANDARD, N_STANDARD
        )
        first = n_terms + 5 * np.arange(n_bodies, dtype=np.int64)
        self._point_term_index = first[:, None] + np.arange(4, dtype=np.int64)
        self._tensor_term_index = first + 4
        self._point_load_index = (n_loads + 4 * np.arange(n_bodies, dtype=np.int64))[:, None] + np.arange(
            4, dtype=np.int64
        )
        # rows of jac of every representation point and of each carrying origin
        rows = [
            [self.chain.term_point(t) for t in (*points, tensor)]
            for points, tensor in zip(self._point_term_index, self._tensor_term_index, strict=True)
        ]
        rows = np.array(rows, dtype=np.int64).reshape(-1, 5)
        self._point_rows, self._origin_rows = rows[:, :4].copy(), rows[:, 4].copy()
        self._body_ids = np.array([s.body_id for s in self.uncertain], dtype=np.int64)
        self.set_parameters(self.theta)

    # -------------------------------------------------------------------- parameters
    def set_parameters(self, theta: np.ndarray) -> None:
        """Use θ (concatenated θ_b) from now on: the representation's point masses,
        tensors and weights (:func:`iorac_mj.kernels.iorac_chain.consistent_set_parameters`)."""
        self.theta[:] = theta
        a = self.chain.arrays
        K.consistent_set_parameters(
            self.theta,
            self.representation,
            self._point_term_index,
            self._tensor_term_index,
            self._point_load_index,
            a.term_mass,
            a.term_inertia,
            a.load_mass,
            a.term_slot,
            a.mass_point_mass,
            a.mass_point_inertia,
        )

    # ---------------------------------------------------------------- model protocol
    def input_matrix(self) -> np.ndarray | None:
        """``None``: generalized force = u (pure joint torques)."""
        return None

    def regressor(self, zeta: np.ndarray, zeta_dot: np.ndarray) -> np.ndarray:
        """Φ (n_θ × nv): ``compensation(θ) − compensation(0) = Φᵀ θ`` for the consistent
        factorisation (module docstring; :func:`iorac_mj.kernels.iorac_chain.consistent_regressor`)."""
        ch = self.chain
        out = np.empty((len(self.theta), ch.nv))
        K.consistent_regressor(
            ch.jac,
            ch.jac_dot,
            ch.arrays.rotation,
            self._point_rows,
            self._origin_rows,
            self._body_ids,
            self.representation,
            ch.gravity,
            ch.qd,
            np.asarray(zeta, float),
            np.asarray(zeta_dot, float),
            out,
        )
        return out

    def control_terms(
        self, zeta: np.ndarray, zeta_dot: np.ndarray, xi: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """``(compensation(ζ, ζ̇), regressor(ζ, ζ̇), ξᵀ M̂ ξ)``."""
        return self.compensation(zeta, zeta_dot), self.regressor(zeta, zeta_dot), self.mass_quadratic(xi)
