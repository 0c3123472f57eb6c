"""The controller-side TAWE model: known terms, input matrices, the reduced 2-DOF
dynamics and the IO-RAC controller model (docs/tawe.md T5, docs/tawe.md T8–T10).

Everything here evaluates on a MuJoCo model of the TAWE kinematics (:func:`load`) through
:mod:`iorac_mj.dynamics`: the full-coordinate terms of known bodies, weights and the
uncertain body (:class:`~iorac_mj.dynamics.adaptive.AdaptiveChainModel`), projected onto
the closed chain's preserved coordinates (q_RUD, q_FE)
(:class:`~iorac_mj.dynamics.reduced.ReducedChainModel`).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from iorac_mj.dynamics.adaptive import AdaptiveChainModel, UncertainBodySpec
from iorac_mj.dynamics.chain import FULL_INERTIA_BASIS, BodyTerm, PointLoad
from iorac_mj.dynamics.reduced import ReducedChainModel, ReducedDynamics
from iorac_mj.errors import ConfigError, UserError
from iorac_mj.interfaces import Measurement
from iorac_mj.kernels import tawe_model as km
from iorac_mj.kernels import tawe_wrist as kw
from iorac_mj.robots.tawe.model import (
    COORDINATE_NAMES,
    INERTIAL_BODIES,
    TETRAHEDRON_SITES,
    TIMESTEP,
    dof_indices,
    load,
)
from iorac_mj.robots.tawe.params import (
    CONTROLLER_NO_WKI,
    DEFAULT_PARAMETERS,
    UNCERTAIN_PARAMETER_NAMES,
    TaweParameters,
)
from iorac_mj.robots.tawe.wrist import (
    WristPreservedCoordinates,
    closed_chain,
    wrist_angles,
)

__all__ = [
    "DAMPING_PARAMETER_NAMES",
    "InputIds",
    "wrist_damping_force",
    "input_matrices",
    "dynamics_terms",
    "reduced_model",
    "TaweIORACModel",
]

#: names of the 9 damping-compensator parameters (docs/tawe.md T9 p̂₂), one per study coordinate
DAMPING_PARAMETER_NAMES = tuple(f"b_{name.removeprefix('q_')}" for name in COORDINATE_NAMES)


def wrist_damping_force(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    b_hand: float,
    b_exo: float,
    pc: WristPreservedCoordinates | None = None,
) -> np.ndarray:
    """Damping generalized force (nv,) in model coordinates [N m]: ``−b_hand Gᵀ G θ̇`` on
    the wrist hinges (the study's ``−b1 q̇_i`` on q_RUD, q_FE, q_SP) and ``−b_exo q̇`` on
    the exo hinges (``Sᵀ(−b ∘ S q̇)`` with S of :func:`study_jacobian`, by blocks;
    compiled: :func:`iorac_mj.kernels.tawe_model.damping_force`)."""
    pc = pc or WristPreservedCoordinates(model)
    out = np.empty(model.nv)
    status = km.damping_force(
        data.qpos, data.qvel, pc.qpos, pc.dofs, pc.exo_dofs, float(b_hand), float(b_exo), out
    )
    if status != kw.OK:
        wrist_angles(data.qpos[pc.qpos])  # raises the singularity message
    return out


@dataclass(frozen=True)
class InputIds:
    """Model indices used by :func:`input_matrices` (looked up once per model)."""

    tawe_dofs: tuple[int, int]
    hand: int
    wrist_base: int
    tetrahedron_sites: tuple[int, ...]

    @classmethod
    def of(cls, model: mujoco.MjModel) -> InputIds:
        return cls(
            tuple(int(i) for i in dof_indices(model, ("w1", "w2"))),
            int(model.body("hand").id),
            int(model.body("wrist_base").id),
            tuple(int(model.site(s).id) for s in TETRAHEDRON_SITES),
        )


def input_matrices(
    model: mujoco.MjModel, data: mujoco.MjData, g: float, ids: InputIds | None = None
) -> dict[str, np.ndarray]:
    """Full input matrices (generalized force = B u), model coordinates (docs/tawe.md T5.3):
    ``"tawe"`` (nv × 2) torques on w1, w2; ``"human"`` (nv × 2) torques u1 about the wrist
    base z axis and u2 about the hand x axis, on the hand; ``"mu"`` (nv × 4) the vertical
    loads ``−g μ_k ẑ`` at the tetrahedron vertices. Needs current kinematics. ``ids``:
    :meth:`InputIds.of` the model (looked up when not given). Assembled by
    :func:`iorac_mj.kernels.tawe_model.human_columns` and ``load_columns``."""
    ids = ids or InputIds.of(model)
    nv = model.nv
    B = np.zeros((nv, 2))
    B[ids.tawe_dofs, (0, 1)] = 1.0
    jacr = np.zeros((3, nv))
    mujoco.mj_jacBody(model, data, None, jacr, ids.hand)
    Bh = np.empty((nv, 2))
    km.human_columns(jacr, data.xmat[ids.wrist_base], data.xmat[ids.hand], Bh)
    site_jacp = np.zeros((len(ids.tetrahedron_sites), 3, nv))
    for k, site in enumerate(ids.tetrahedron_sites):
        mujoco.mj_jacSite(model, data, site_jacp[k], None, site)
    Bmu = np.empty((nv, len(ids.tetrahedron_sites)))
    km.load_columns(site_jacp, float(g), Bmu)
    return {"tawe": B, "human": Bh, "mu": Bmu}


def dynamics_terms(model: mujoco.MjModel, params: TaweParameters) -> tuple[list[BodyTerm], list[PointLoad]]:
    """(known BodyTerms, known PointLoads) of ``params`` on ``model`` (docs/tawe.md T5): the hand
    (inertia about its COM in ArmIMU2AdjustFrame axes; weight scaled by g_hand/g) and the
    six exo bodies (about their COMs, joint-frame axes), weights at the COMs."""
    terms, loads = [], []
    bodies = (params.hand,) + tuple(params.exo)
    for bname, rb in zip(INERTIAL_BODIES, bodies, strict=True):
        bid = model.body(bname).id
        terms.append(BodyTerm(bid, rb.mass, rb.tensor(), np.array(rb.com), name=bname))
        scale = params.g_hand / params.g if (bname == "hand_adjust" and params.g > 0) else 1.0
        loads.append(PointLoad(bid, np.array(rb.com), rb.mass * scale, name=f"{bname}_weight"))
    return terms, loads


def reduced_model(
    params: TaweParameters = DEFAULT_PARAMETERS,
    model: mujoco.MjModel | None = None,
    *,
    jdot: str = "exact",
    factorization: str = "original",
    regressor_rotation: str = "hand_adjust",
) -> ReducedChainModel:
    """The reduced 2-DOF TAWE model (:class:`~iorac_mj.dynamics.reduced.ReducedChainModel`)
    with ``params``: known bodies and weights, the uncertain body at the
    ArmIMU2AdjustFrame origin with its four tetrahedron vertex loads (θ = the 10
    :data:`UNCERTAIN_PARAMETER_NAMES`, initialised from ``params.uncertain`` and μ = 0),
    damping on the Euler-angle rates, inputs ``tawe``, ``human``, ``mu``.

    ``regressor_rotation``: ``"hand_adjust"`` rotates the uncertain inertia with its own
    frame (consistent with the model); ``"hand"`` with ArmIMU2Frame as the original
    code does (docs/tawe.md T14.5).
    """
    if regressor_rotation not in ("hand_adjust", "hand"):
        raise ConfigError(f"regressor_rotation must be 'hand_adjust' or 'hand', got {regressor_rotation!r}")
    model = model if model is not None else load(params if params.hand.mass > 0 else DEFAULT_PARAMETERS)
    terms, loads = dynamics_terms(model, params)
    adjust = model.body("hand_adjust").id
    spec = UncertainBodySpec(
        body_id=adjust,
        vertices=params.tetrahedron_vertices(),
        inertia_basis=FULL_INERTIA_BASIS,
        names=UNCERTAIN_PARAMETER_NAMES,
        rotation_body_id=model.body(regressor_rotation).id,
    )
    full = AdaptiveChainModel(
        model, terms, loads, [spec], gravity=params.g, jdot=jdot, factorization=factorization
    )
    chain = closed_chain(model)
    pc = chain.preserved
    b_hand, b_exo, g = params.b_hand, params.b_exo, params.g
    ids = InputIds.of(model)
    # no damping (the controller sets): no extra force rather than adding zeros every tick
    damping = (
        None
        if b_hand == 0.0 and b_exo == 0.0
        else (lambda data: wrist_damping_force(model, data, b_hand, b_exo, pc))
    )
    reduced = ReducedChainModel(
        chain,
        full,
        extra_force=damping,
        input_matrices=lambda data: input_matrices(model, data, g, ids),
        factorization=factorization,
    )
    theta = np.zeros(10)
    theta[:7] = params.uncertain
    reduced.set_parameters(theta)
    return reduced


class TaweIORACModel:
    """The controller's reduced TAWE model for IO-RAC (docs/tawe.md T9; what it knows: docs/tawe.md T10).

    Control coordinates are the preserved (q_RUD, q_FE); input matrix B (TAWE torques).
    Parameters θ = [p̂₁ (10): m, Ixx, Ixy, Ixz, Iyy, Iyz, Izz of the uncertain body at the
    ArmIMU2AdjustFrame origin and μ1..μ3 (μ4 = m − Σμ); p̂₂ (9): damping compensator].

    ``compensation(ζ, ζ̇) = M̄ ζ̇ + C̄ ζ − h̄ − B_μ μ̂ + J_cᵀ (p̂₂ ∘ q̇)`` with q̇ the measured
    9 study rates (docs/tawe.md T9, docs/tawe.md T14.9), and the regressor ``[Y₁; Y₂]`` with
    ``Y₂ = diag(q̇) J_c`` (J_c in study coordinates). C̄ uses the original factorisation,
    Y₁ the consistent one, as in the study.

    :meth:`observe` rebuilds the model's joint state from the measurement: the wrist
    hinges from (q_RUD, q_FE) by the exact two-joint split (their rates from
    (q̇_RUD, q̇_FE)), the exo joints and rates as measured.

    Args:
        params: the controller's parameter set (default :data:`CONTROLLER_NO_WKI`).
        model: kinematic model to use (default: :func:`load` of the true kinematics).
        regressor_rotation: ``"hand"`` (ArmIMU2Frame, as the original code, docs/tawe.md T14
            item 5) or ``"hand_adjust"`` (the uncertain body's own frame).
        rigid_chain_rates: the damping compensator and its regressor Y₂ take the 9 study
            rates the rigid chain implies, ``J_c q̇_p`` (J_c in study coordinates), instead
            of the measured ones (``--interaction-robust``, docs/tawe.md T24.2): equal on a
            rigid weld, they differ by the strap's relative motion on a compliant strap.
    """

    def __init__(
        self,
        params: TaweParameters = CONTROLLER_NO_WKI,
        model: mujoco.MjModel | None = None,
        *,
        regressor_rotation: str = "hand",
        rigid_chain_rates: bool = False,
    ):
        self.params = params
        self.rigid_chain_rates = bool(rigid_chain_rates)
        self.model = model if model is not None else load(DEFAULT_PARAMETERS)
        self.reduced = reduced_model(params, self.model, regressor_rotation=regressor_rotation)
        self.parameter_names = UNCERTAIN_PARAMETER_NAMES + DAMPING_PARAMETER_NAMES
        self._pc = WristPreservedCoordinates(self.model)
        m = self.model
        self._ids = InputIds.of(m)
        self._tawe_dofs = np.asarray(self._ids.tawe_dofs, dtype=np.int64)
        self._jacr = np.zeros((3, m.nv))
        # warm start of the wrist split: (a, c, ȧ, ċ, j00, j01, j10, j11) of the previous
        # observation (none yet: the first start uses the rates only)
        self._split = np.zeros(8)
        self._dt = 2 * TIMESTEP  # control period of the study [s], only for the warm start
        self.b_hat = np.zeros(9)
        self.qd = np.zeros(9)
        self.Jc_study = np.zeros((9, 2))
        self.B: np.ndarray | None = None  # reduced TAWE input matrix, set by observe()
        self.qpos = np.zeros(m.nq)
        self.qvel = np.zeros(m.nv)

    def set_parameters(self, theta: np.ndarray) -> None:
        theta = np.asarray(theta, float)
        if theta.shape != (19,):
            raise ConfigError(
                f"TaweIORACModel: expected 19 parameters {self.parameter_names}, got {theta.size}"
            )
        self.reduced.set_parameters(theta[:10])
        self.b_hat = theta[10:].copy()

    def state_from_measurement(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Model (qpos, qvel) from the study's q (9), q̇ (9): the wrist hinges by the exact
        two-joint split of (q_RUD, q_FE), warm-started from the previous call
        (:func:`iorac_mj.kernels.tawe_wrist.split_state`), the exo joints as given."""
        pc = self._pc
        qpos = np.zeros(self.model.nq)
        qvel = np.zeros(self.model.nv)
        q = np.ascontiguousarray(q, dtype=float)
        qd = np.ascontiguousarray(qd, dtype=float)
        status = kw.split_state(
            q, qd, self._split, self._dt, pc.qpos, pc.dofs, pc.exo_qpos, pc.exo_dofs, qpos, qvel
        )
        if status != kw.OK:
            raise UserError(
                f"TaweIORACModel: no two-joint wrist split gives q_RUD = {q[0]:.6g}, q_FE = {q[1]:.6g} rad "
                "(Newton did not converge)"
            )
        return qpos, qvel

    def observe(self, measurement: Measurement) -> tuple[np.ndarray, np.ndarray]:
        q = np.asarray(measurement.q, float)
        qd = np.asarray(measurement.qd, float)
        if q.shape != (9,) or qd.shape != (9,):
            raise ValueError(
                f"TaweIORACModel.observe: expected the study's 9 coordinates, got {q.shape}, {qd.shape}"
            )
        self.qpos, self.qvel = self.state_from_measurement(q, qd)
        # J_c now; M̄, C̄, h̄ and the input matrices only when asked for (control_terms,
        # the hot path, needs none of them)
        Jc, _ = self.reduced.prepare(self.qpos, self.qvel)
        # fresh arrays: a caller may keep the previous tick's
        self.Jc_study = np.empty((9, Jc.shape[1]))
        self.B = np.empty((Jc.shape[1], 2))
        pc = self._pc
        status = km.study_rows(
            self.qpos, pc.qpos, pc.dofs, pc.exo_dofs, self._tawe_dofs, Jc, self.Jc_study, self.B
        )
        if status != kw.OK:
            wrist_angles(self.qpos[pc.qpos])  # raises the singularity message
        # the compensator's rates: measured (the study) or the rigid chain's J_c q̇_p, which
        # leaves the strap's relative motion out of the model and its adaptation
        self.qd = self.Jc_study @ qd[:2] if self.rigid_chain_rates else qd.copy()
        return q[:2].copy(), qd[:2].copy()

    @property
    def terms(self) -> ReducedDynamics:
        """The reduced terms M̄, C̄, h̄ and input matrices at the observed state."""
        return self.reduced.current_terms()

    def human_input_matrix(self) -> np.ndarray:
        """The reduced human-input matrix ``B_h = J_cᵀ B_human`` (2 × 2) at the observed
        state (``terms.inputs["human"]`` without the other reduced terms; compiled:
        :func:`iorac_mj.kernels.tawe_model.reduced_human_inputs`)."""
        if self.B is None:
            raise RuntimeError("TaweIORACModel: call observe() first")
        data = self.reduced.data
        ids = self._ids
        mujoco.mj_jacBody(self.model, data, None, self._jacr, ids.hand)
        Jc, _ = self.reduced.rate
        out = np.empty((Jc.shape[1], 2))
        km.reduced_human_inputs(self._jacr, data.xmat[ids.wrist_base], data.xmat[ids.hand], Jc, out)
        return out

    def compensation(self, zeta: np.ndarray, zeta_dot: np.ndarray) -> np.ndarray:
        return self.reduced.compensation(zeta, zeta_dot) + self.Jc_study.T @ (self.b_hat * self.qd)

    def regressor(self, zeta: np.ndarray, zeta_dot: np.ndarray) -> np.ndarray:
        return np.vstack([self.reduced.regressor(zeta, zeta_dot), self.qd[:, None] * self.Jc_study])

    def control_terms(
        self, zeta: np.ndarray, zeta_dot: np.ndarray, xi: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """``(compensation, regressor, ξᵀ M̄ ξ)`` in one pass (the IO-RAC controller's hot
        path; same values as the separate methods, see
        :meth:`~iorac_mj.dynamics.reduced.ReducedChainModel.control_terms`; the damping
        compensator's share compiled: :func:`iorac_mj.kernels.tawe_model.damping_compensator_terms`)."""
        force, phi, xMx = self.reduced.control_terms(zeta, zeta_dot, xi)
        n_p = force.shape[0]
        force_out = np.empty(n_p)
        phi_out = np.empty((phi.shape[0] + 9, n_p))
        km.damping_compensator_terms(force, phi, self.Jc_study, self.b_hat, self.qd, force_out, phi_out)
        return force_out, phi_out, xMx

    def input_matrix(self) -> np.ndarray:
        if self.B is None:
            raise RuntimeError("TaweIORACModel: call observe() first")
        return self.B

    def mass_matrix(self) -> np.ndarray:
        return self.terms.M

    def disturbance_jacobian(self) -> np.ndarray:
        """The study's assumed disturbance Jacobian ``J_w = 0.5 Bᵀ`` (docs/tawe.md T9)."""
        return 0.5 * self.input_matrix().T
