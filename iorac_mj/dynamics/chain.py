"""Model-side dynamics terms of a kinematic chain, assembled from MuJoCo kinematics.

A controller's model often cannot be a MuJoCo body model: IO-RAC's estimated inertias
can be indefinite (docs/arm4d.md A5.1) and change every tick with the adaptive parameters.
:class:`ChainDynamics` therefore takes the *kinematics* from MuJoCo on its own ``MjData``
(``mj_kinematics``, ``mj_comPos``; the point Jacobians assembled from its ``cdof`` and
``subtree_com`` exactly as ``mj_jac`` does, all points in one kernel call; ``mj_comVel`` +
``mj_jacDot`` for the exact J̇) and assembles the terms, in compiled kernels
(:mod:`iorac_mj.kernels.iorac_chain`), from a list of rigid inertias (:class:`BodyTerm`)
and point weights (:class:`PointLoad`) that can be edited between evaluations:

* ``M  = Σ m Jvᵀ Jv + Jωᵀ (R I Rᵀ) Jω``                       (Jv at the term's mass point)
* ``C`` in two factorisations of the same velocity-product force ``C q̇``:
    - ``"consistent"``: ``Σ m Jvᵀ J̇v + Jωᵀ Iʷ J̇ω + Jωᵀ [ω]× Iʷ Jω``  (Ṁ − 2C skew-symmetric)
    - ``"original"``:   ``Σ m Jvᵀ J̇v + Jωᵀ Iʷ J̇ω − Jωᵀ [Iʷ ω]× Jω``  (the IO-RAC code's)
* ``Q_g = Σ Jv(p)ᵀ (0, 0, −m g)`` over the point loads (right-hand side, = −g(q)).

Frames and units: world frame (z up), SI units; Jacobians are 3×nv (linear, angular) in
world axes; inertia tensors are given in the carrying body's frame axes about the term's
mass point. ``J̇`` is exact (``mj_jacDot``) or, as in the original IO-RAC code, a forward
difference ``(J(q + h q̇) − J(q)) / h`` with ``h = fd_step`` (only q is advanced).

Weights on one body are summed into a total mass and first moment, so gravity needs only
that body's origin Jacobian: for a point ``p`` of body b, ``Jv(p) = Jv(o_b) − [p − o_b]× Jω_b``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import mujoco
import numpy as np

from iorac_mj.kernels import iorac_chain as K


@dataclass
class BodyTerm:
    """A rigid inertia carried by a body frame.

    Attributes:
        body_id: MuJoCo body whose frame carries it.
        mass: [kg], located at ``offset``.
        inertia: (3, 3) [kg·m²] about ``offset`` in the body-frame axes (may be indefinite).
        offset: (3,) point of the body frame [m] where the mass sits.
        name: label for diagnostics.
    """

    body_id: int
    mass: float
    inertia: np.ndarray
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    name: str = ""


@dataclass
class PointLoad:
    """A weight ``(0, 0, −mass·g)`` (world frame) applied at a point of a body.

    ``mass`` may be negative (the IO-RAC tetrahedron decomposition allows it).
    """

    body_id: int
    offset: np.ndarray
    mass: float
    name: str = ""


FACTORIZATIONS = {"consistent": K.CONSISTENT, "original": K.ORIGINAL}


def factorization_code(factorization: str) -> int:
    """The kernels' code of a C factorisation name (``"consistent"`` or ``"original"``)."""
    try:
        return FACTORIZATIONS[factorization]
    except KeyError:
        raise ValueError(f"factorization must be 'consistent' or 'original', got {factorization!r}") from None


class ChainArrays(NamedTuple):
    """The arrays a :class:`ChainDynamics` computes its terms from, as the kernels of
    :mod:`iorac_mj.kernels.iorac_chain` take them. The chain updates them in place and
    never replaces them, so a model may keep this tuple; treat them as read-only.

    Attributes:
        jac, jac_dot: (P, 6, nv) ``[Jv; Jω]`` and its time derivative of every Jacobian
            point at the last :meth:`ChainDynamics.update` (world axes; per unit of q̇).
        rotation: (nbody, 9) body rotations of the chain's ``MjData`` (``xmat``).
        mass_point, mass_point_body: (p,) the mass points' rows of ``jac`` and bodies.
        mass_point_mass: (p,) summed mass [kg] of the terms at each mass point.
        mass_point_inertia: (p, 3, 3) their summed inertia about the point, body axes [kg·m²].
        load_point, load_body: (L,) each load's reference row of ``jac`` and its body.
        load_offset: (L, 3) the load's point from that reference point, body axes [m].
        load_mass: (L,) load masses [kg] (may be negative).
        term_mass, term_inertia, term_slot: (T,), (T, 3, 3), (T,) every term's current mass,
            inertia (body axes) and mass point.
        damping: (nv,) viscous joint damping [N·m·s/rad].
    """

    jac: np.ndarray
    jac_dot: np.ndarray
    rotation: np.ndarray
    mass_point: np.ndarray
    mass_point_body: np.ndarray
    mass_point_mass: np.ndarray
    mass_point_inertia: np.ndarray
    load_point: np.ndarray
    load_body: np.ndarray
    load_offset: np.ndarray
    load_mass: np.ndarray
    term_mass: np.ndarray
    term_inertia: np.ndarray
    term_slot: np.ndarray
    damping: np.ndarray


class ChainDynamics:
    """Rigid-body terms of a chain from MuJoCo kinematics (see the module docstring).

    Args:
        model: a MuJoCo model used for kinematics only (its own masses are ignored).
        terms: rigid inertias; edit them with :meth:`set_term`.
        loads: point weights; edit their masses with :meth:`set_load_mass`.
        gravity: magnitude g [m/s²] along −z_world.
        damping: (nv,) viscous joint damping [N·m·s/rad] for :meth:`damping_force`.
        jdot: ``"exact"`` (mj_jacDot) or ``"forward"`` (forward difference along q̇).
        fd_step: forward-difference step h [s].

    ``terms`` and ``loads`` keep the description given at construction; the current masses
    and inertias (after :meth:`set_term` / :meth:`set_load_mass`) live in :attr:`arrays`,
    which the terms are computed from (compiled kernels, :mod:`iorac_mj.kernels.iorac_chain`).

    Points. Every distinct (body, offset) of a term, and the origin of every load body
    without one, is a Jacobian point; :attr:`jac` / :attr:`jac_dot` hold all of them. The
    *mass points* are the points that carry at least one term: terms sharing a point enter
    M and C through the same Jacobians, so they are summed per mass point. The mass-point
    accessors (:attr:`mass_point_jacobians`, :attr:`mass_point_jacobian_dots`,
    :attr:`mass_point_masses`, :meth:`mass_point_world_inertias`, :meth:`term_mass_point`)
    expose that aggregated form for models that build further terms on it.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        terms: Sequence[BodyTerm],
        loads: Sequence[PointLoad] = (),
        *,
        gravity: float = 9.81,
        damping: np.ndarray | None = None,
        jdot: str = "exact",
        fd_step: float = 0.002,
    ):
        if jdot not in ("exact", "forward"):
            raise ValueError(f"jdot must be 'exact' or 'forward', got {jdot!r}")
        self.model = model
        self.data = mujoco.MjData(model)
        self.nv = model.nv
        self.gravity = float(gravity)
        self.damping = np.zeros(self.nv) if damping is None else np.asarray(damping, float).copy()
        self.jdot_mode = jdot
        self.fd_step = float(fd_step)
        self._data_fd = mujoco.MjData(model) if jdot == "forward" else None

        self.terms = [
            BodyTerm(t.body_id, float(t.mass), np.array(t.inertia, float), np.array(t.offset, float), t.name)
            for t in terms
        ]
        self.loads = [PointLoad(p.body_id, np.array(p.offset, float), float(p.mass), p.name) for p in loads]

        # Jacobian points: one per distinct (body, offset); body origins for load bodies.
        self._points: list[tuple[int, np.ndarray]] = []
        self._point_index: dict[tuple, int] = {}
        term_point = [self._add_point(t.body_id, t.offset) for t in self.terms]
        self._term_point = np.array(term_point, dtype=np.int64)
        # A load's Jacobian comes from a reference point on its body: a term's point when
        # the body has one (no extra MuJoCo call), else the body origin.
        load_body_point = {}
        for b in sorted({p.body_id for p in self.loads}):
            existing = [i for i, (body, _) in enumerate(self._points) if body == b]
            load_body_point[b] = existing[0] if existing else self._add_point(b, np.zeros(3))

        n_points = len(self._points)
        self._point_body = np.array([b for b, _ in self._points], dtype=np.int64)
        self._point_offset = np.array([off for _, off in self._points], dtype=float).reshape(-1, 3)
        self._point_world = np.zeros((n_points, 3))
        # Stacked [Jv; Jω] per point; jacp/jacr (and their derivatives) are views of it,
        # and each point's (3, nv) block is C-contiguous as mj_jacDot requires.
        self.jac = np.zeros((n_points, 6, self.nv))
        self.jac_dot = np.zeros((n_points, 6, self.nv))
        self._fd_jac = np.zeros((n_points, 6, self.nv))
        self.jacp, self.jacr = self.jac[:, :3], self.jac[:, 3:]
        self.jacp_dot, self.jacr_dot = self.jac_dot[:, :3], self.jac_dot[:, 3:]
        self.rotation = self.data.xmat.reshape(-1, 3, 3)
        # MuJoCo's tree for the Jacobians' assembly (iorac_chain.jacobians, = mj_jac)
        body_tree = np.column_stack(
            [model.body_rootid, model.body_dofadr, model.body_dofnum, model.body_parentid]
        ).astype(np.int64)
        dof_parent = np.asarray(model.dof_parentid, dtype=np.int64)
        self._tree = (body_tree, dof_parent, self._point_body, self._point_offset)
        # MjData's arrays, bound once (their buffers stay put): what the kernels read
        self._kinematics = (self.data.xpos, self.data.xmat, self.data.cdof, self.data.subtree_com)
        # mj_jacDot's arguments, bound once: (jacp, jacr, world point, body) per point
        self._jac_dot_calls = [
            (self.jac_dot[i, :3], self.jac_dot[i, 3:], self._point_world[i], body)
            for i, (body, _) in enumerate(self._points)
        ]
        if self._data_fd is not None:
            self._fd_point_world = np.zeros((n_points, 3))
            self._fd_qpos = self._data_fd.qpos
            fd = self._data_fd
            self._fd_kinematics = (fd.xpos, fd.xmat, fd.cdof, fd.subtree_com)
        self._qpos, self._qvel = self.data.qpos, self.data.qvel
        self._inv_fd_step = 1.0 / self.fd_step
        # hinge and slide joints only: q + h q̇ is the forward step of every coordinate
        hinge_or_slide = (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
        self._hinges_only = all(int(t) in hinge_or_slide for t in model.jnt_type) and model.nq == model.nv

        # Terms sharing a Jacobian point enter M and C linearly with the same Jacobians,
        # so they are summed per point (the mass points).
        mass_point = np.unique(self._term_point) if len(self.terms) else np.zeros(0, np.int64)
        self._term_slot = np.searchsorted(mass_point, self._term_point).astype(np.int64)
        self.arrays = ChainArrays(
            jac=self.jac,
            jac_dot=self.jac_dot,
            rotation=self.data.xmat,
            mass_point=mass_point.astype(np.int64),
            mass_point_body=self._point_body[mass_point],
            mass_point_mass=np.zeros(len(mass_point)),
            mass_point_inertia=np.zeros((len(mass_point), 3, 3)),
            load_point=np.array([load_body_point[p.body_id] for p in self.loads], dtype=np.int64),
            load_body=np.array([p.body_id for p in self.loads], dtype=np.int64),
            load_offset=np.array(
                [p.offset - self._points[load_body_point[p.body_id]][1] for p in self.loads], dtype=float
            ).reshape(-1, 3),
            load_mass=np.array([p.mass for p in self.loads], dtype=float),
            term_mass=np.array([t.mass for t in self.terms], dtype=float),
            term_inertia=np.array([t.inertia for t in self.terms], dtype=float).reshape(-1, 3, 3),
            term_slot=self._term_slot,
            damping=self.damping,
        )
        self._all_points = np.array_equal(mass_point, np.arange(n_points))
        self._aggregate()
        self.q = np.zeros(model.nq)
        self.qd = np.zeros(self.nv)

    # ------------------------------------------------------------------ set-up helpers
    def _add_point(self, body_id: int, offset: np.ndarray) -> int:
        key = (int(body_id),) + tuple(np.round(np.asarray(offset, float), 15))
        if key not in self._point_index:
            self._point_index[key] = len(self._points)
            self._points.append((int(body_id), np.asarray(offset, float).copy()))
        return self._point_index[key]

    def _aggregate(self) -> None:
        a = self.arrays
        a.mass_point_mass[:] = 0.0
        a.mass_point_inertia[:] = 0.0
        np.add.at(a.mass_point_mass, self._term_slot, a.term_mass)
        np.add.at(a.mass_point_inertia, self._term_slot, a.term_inertia)

    def set_term(self, index: int, mass: float | None = None, inertia: np.ndarray | None = None) -> None:
        """Change the mass [kg] and/or inertia (3×3, body axes) of term ``index``."""
        if mass is not None:
            self.arrays.term_mass[index] = float(mass)
        if inertia is not None:
            self.arrays.term_inertia[index] = np.asarray(inertia, float)
        self._aggregate()

    def set_load_mass(self, index: int | Sequence[int], mass: float | np.ndarray) -> None:
        """Change the mass [kg] of one or several point loads."""
        self.arrays.load_mass[index] = mass

    def term_index(self, name: str) -> int:
        for i, t in enumerate(self.terms):
            if t.name == name:
                return i
        raise KeyError(name)

    # ---------------------------------------------------------------------- evaluation
    def update(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Evaluate the kinematics, all Jacobians and their time derivatives at (q, q̇)."""
        m, d = self.model, self.data
        self.q = q = np.asarray(q, float)
        self.qd = qd = np.asarray(qd, float)
        self._qpos[:] = q
        self._qvel[:] = qd
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        if self._data_fd is None:
            K.jacobians(*self._kinematics, *self._tree, self._point_world, self.jac)
            mujoco.mj_comVel(m, d)
            for jp, jr, point, body in self._jac_dot_calls:
                mujoco.mj_jacDot(m, d, jp, jr, point, body)
            return
        # J at q and at q + h q̇ (its own points), J̇ = (J(q + h q̇) − J(q)) / h
        fd, fd_qpos = self._data_fd, self._fd_qpos
        if self._hinges_only:  # what mj_integratePos does for hinge and slide joints
            np.multiply(qd, self.fd_step, out=fd_qpos)
            np.add(q, fd_qpos, out=fd_qpos)
        else:
            fd_qpos[:] = q
            mujoco.mj_integratePos(m, fd_qpos, qd, self.fd_step)
        mujoco.mj_kinematics(m, fd)
        mujoco.mj_comPos(m, fd)
        K.jacobians_forward(
            self._kinematics,
            self._fd_kinematics,
            *self._tree,
            self._point_world,
            self._fd_point_world,
            self._inv_fd_step,
            self.jac,
            self._fd_jac,
            self.jac_dot,
        )

    # --------------------------------------------------------------------------- terms
    def _mass_point_args(self) -> tuple:
        a = self.arrays
        return a.rotation, a.mass_point, a.mass_point_body, a.mass_point_mass, a.mass_point_inertia

    def mass_matrix(self) -> np.ndarray:
        """M(q) (nv×nv) [kg·m² for hinges] of the terms."""
        out = np.empty((self.nv, self.nv))
        K.mass_matrix(self.jac, *self._mass_point_args(), out)
        return out

    def coriolis_matrix(self, factorization: str = "consistent") -> np.ndarray:
        """C(q, q̇) (nv×nv) with ``C q̇`` the velocity-product force (left-hand side).

        ``factorization``: ``"consistent"`` (Ṁ − 2C skew) or ``"original"`` (IO-RAC code).
        """
        code = factorization_code(factorization)
        out = np.empty((self.nv, self.nv))
        K.coriolis_matrix(self.jac, self.jac_dot, *self._mass_point_args(), self.qd, code, out)
        return out

    def inertial_force(
        self, zeta: np.ndarray, zeta_dot: np.ndarray, factorization: str = "consistent"
    ) -> np.ndarray:
        """``M ζ̇ + C ζ`` without forming the matrices (same factorisations as
        :meth:`coriolis_matrix`; equal to ``mass_matrix() @ ζ̇ + coriolis_matrix() @ ζ``)."""
        code = factorization_code(factorization)
        out = np.empty(self.nv)
        zeta, zeta_dot = np.asarray(zeta, float), np.asarray(zeta_dot, float)
        K.inertial_force(self.jac, self.jac_dot, *self._mass_point_args(), self.qd, zeta, zeta_dot, code, out)
        return out

    def mass_quadratic(self, v: np.ndarray) -> float:
        """``vᵀ M v`` (e.g. twice a kinetic energy) without forming M."""
        return float(K.mass_quadratic(self.jac, *self._mass_point_args(), np.asarray(v, float)))

    def velocity_force(self) -> np.ndarray:
        """Velocity-product generalized force on the right-hand side, ``−C(q, q̇) q̇``."""
        return -self.coriolis_matrix("consistent") @ self.qd

    def load_z_jacobians(self) -> np.ndarray:
        """(n_loads, nv): the z row of the linear Jacobian of every load point."""
        a = self.arrays
        out = np.empty((len(self.loads), self.nv))
        K.load_z_jacobians(self.jac, a.rotation, a.load_point, a.load_body, a.load_offset, out)
        return out

    def gravity_force(self) -> np.ndarray:
        """Generalized force of all point weights [N·m] (right-hand side, = −g(q))."""
        a = self.arrays
        out = np.empty(self.nv)
        K.gravity_force(
            self.jac, a.rotation, a.load_point, a.load_body, a.load_offset, a.load_mass, self.gravity, out
        )
        return out

    def damping_force(self) -> np.ndarray:
        """Viscous joint damping force ``−c q̇`` (right-hand side)."""
        return -self.damping * self.qd

    # ---------------------------------------------------------------- point accessors
    @property
    def mass_point_jacobians(self) -> np.ndarray:
        """(p, 6, nv) ``[Jv; Jω]`` of the p mass points at the last :meth:`update`: rows
        0–2 map q̇ to the point's linear velocity [m/s] in world axes, rows 3–5 to the
        carrying body's angular velocity [rad/s] in world axes (per unit of q̇: m/rad and
        1 for hinges). Read-only by contract."""
        return self.jac if self._all_points else self.jac[self.arrays.mass_point]

    @property
    def mass_point_jacobian_dots(self) -> np.ndarray:
        """(p, 6, nv) ``[J̇v; J̇ω]`` of the mass points at the last :meth:`update` (exact or
        forward difference, see ``jdot``), same frames as :attr:`mass_point_jacobians`."""
        return self.jac_dot if self._all_points else self.jac_dot[self.arrays.mass_point]

    @property
    def mass_point_masses(self) -> np.ndarray:
        """(p,) summed mass [kg] of the terms at each mass point (current values)."""
        return self.arrays.mass_point_mass

    def mass_point_world_inertias(self) -> np.ndarray:
        """(p, 3, 3) summed inertia of the terms at each mass point, about that point in
        world axes, ``R I Rᵀ`` [kg·m²] with R the carrying body's rotation at the last
        :meth:`update`."""
        a = self.arrays
        out = np.empty((len(a.mass_point), 3, 3))
        K.world_inertias(a.rotation, a.mass_point_body, a.mass_point_inertia, out)
        return out

    def term_mass_point(self, index: int) -> int:
        """Position of term ``index``'s mass point in the mass-point arrays."""
        return int(self._term_slot[index])

    def term_point(self, index: int) -> int:
        """Position of term ``index``'s Jacobian point in :attr:`jac` / :attr:`jac_dot`."""
        return int(self._term_point[index])

    def point_jacobian(
        self, body_id: int, offset: Iterable[float] = (0.0, 0.0, 0.0)
    ) -> tuple[np.ndarray, np.ndarray]:
        """``([Jv; Jω], [J̇v; J̇ω])`` (6×nv each) of a registered point (a term's mass
        point or a load body's origin), world frame."""
        key = (int(body_id),) + tuple(np.round(np.asarray(offset, float), 15))
        i = self._point_index[key]
        return self.jac[i].copy(), self.jac_dot[i].copy()

    def term_jacobians(self, index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(Jv, Jω, J̇v, J̇ω) of term ``index``."""
        i = self._term_point[index]
        return self.jacp[i], self.jacr[i], self.jacp_dot[i], self.jacr_dot[i]


#: basis of a diagonal inertia tensor (Ixx, Iyy, Izz)
DIAGONAL_INERTIA_BASIS = tuple(np.diag(np.eye(3)[i]) for i in range(3))


def _sym(i: int, j: int) -> np.ndarray:
    E = np.zeros((3, 3))
    E[i, j] = E[j, i] = 1.0
    return E


#: basis of a full symmetric tensor in the order (Ixx, Ixy, Ixz, Iyy, Iyz, Izz)
FULL_INERTIA_BASIS = (_sym(0, 0), _sym(0, 1), _sym(0, 2), _sym(1, 1), _sym(1, 2), _sym(2, 2))


class ChainModel:
    """The model-protocol methods shared by controller models built on one
    :class:`ChainDynamics` (``self.chain``) with a Ĉ factorisation (``self.factorization``):
    evaluation at a state and the rigid-body terms with the current parameters. Subclasses
    (:mod:`iorac_mj.dynamics.adaptive`, :mod:`iorac_mj.dynamics.consistent`) add their
    parameters and regressor."""

    chain: ChainDynamics
    factorization: str

    @property
    def nv(self) -> int:
        return self.chain.nv

    def update(self, q: np.ndarray, qd: np.ndarray) -> None:
        self.chain.update(q, qd)

    def observe(self, measurement) -> tuple[np.ndarray, np.ndarray]:
        """IO-RAC model protocol: evaluate at the measured joint state (control
        coordinates = joint coordinates)."""
        self.chain.update(measurement.q, measurement.qd)
        return self.chain.q, self.chain.qd

    def mass_matrix(self) -> np.ndarray:
        return self.chain.mass_matrix()

    def coriolis_matrix(self, factorization: str | None = None) -> np.ndarray:
        return self.chain.coriolis_matrix(factorization or self.factorization)

    def generalized_force(self) -> np.ndarray:
        """Weights (links and uncertain bodies) and damping, right-hand side [N·m]."""
        return self.chain.gravity_force() + self.chain.damping_force()

    def compensation(self, zeta: np.ndarray, zeta_dot: np.ndarray) -> np.ndarray:
        """``M̂ ζ̇ + Ĉ ζ − Q̂`` with the current parameters (generalized force) [N·m]."""
        return self.chain.inertial_force(zeta, zeta_dot, self.factorization) - self.generalized_force()

    def mass_quadratic(self, v: np.ndarray) -> float:
        """``vᵀ M̂ v``."""
        return self.chain.mass_quadratic(v)
