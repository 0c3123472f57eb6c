"""Kernels of an IO-RAC control tick on a chain model: the rigid-body terms of
:class:`~iorac_mj.dynamics.chain.ChainDynamics` (M, C in both factorisations, ``M ζ̇ + C ζ``,
``vᵀ M v``, the weights' generalized force), the uncertain-body regressor Φ and fused
control terms of :class:`~iorac_mj.dynamics.adaptive.AdaptiveChainModel`, the IO-RAC law of
:mod:`iorac_mj.control.iorac` (tracking errors, feedback, input solve, update) and the
whole tick on a chain model in one call (:func:`chain_tick`), and the consistent-body
model's parameters and regressor (:func:`consistent_set_parameters`,
:func:`consistent_regressor`, for :class:`~iorac_mj.dynamics.consistent.ConsistentChainModel`),
which share the terms' aggregation (:func:`aggregate_terms`).

They share one file because numba's cache is invalidated per file: a cached kernel that
calls a kernel of another module is not recompiled when only that module changes.

Inputs are the chain's arrays (see :class:`~iorac_mj.dynamics.chain.ChainArrays`), all
float64 unless named as indices (int64), world frame, SI units:

* ``jac``, ``jac_dot``: (P, 6, nv) ``[Jv; Jω]`` and its time derivative per Jacobian point
  (from ``mj_jac`` / ``mj_jacDot`` or a forward difference of ``mj_jac``);
* ``xmat``: (nbody, 9) body rotations (``MjData.xmat``, row-major 3×3);
* mass points ``s``: ``mp_point[s]`` (its row of ``jac``), ``mp_body[s]`` (carrying body),
  ``mp_mass[s]`` [kg] and ``mp_inertia[s]`` (3×3 about the point, body axes) [kg·m²];
* loads ``l``: ``load_point[l]`` (reference row of ``jac`` on the load's body),
  ``load_body[l]``, ``load_offset[l]`` (from that point, body axes) [m], ``load_mass[l]`` [kg].

Factorisations of C (``factorization``): :data:`CONSISTENT` (``+ Jωᵀ [ω]× Iʷ Jω``, Ṁ − 2C
skew) or :data:`ORIGINAL` (``− Jωᵀ [Iʷ ω]× Jω``, the IO-RAC code's).

Uncertain bodies ``b`` (the regressor): ``unc_index[b] = (mass point, rotation body, number
of basis tensors k, load l1, l2, l3, l4)`` and ``unc_basis[b, j]`` (3×3, body axes) for
``j < k``; their local parameters are ``(m, θ_1..θ_k, p_1, p_2, p_3)`` and ``layout[i] =
(b, local index)`` maps them into θ.

The law's vectors are in the control coordinates q_c (n), inputs in the plant's input
coordinates (docs/arm4d.md A6, docs/tawe.md T9).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

CONSISTENT = 0
ORIGINAL = 1


@njit(cache=True)
def point_positions(xpos, xmat, point_body, point_offset, out):
    """World position of every Jacobian point: ``out[i] = x_b + R_b offset_i`` [m]."""
    for i in range(point_body.shape[0]):
        b = point_body[i]
        for r in range(3):
            out[i, r] = xpos[b, r] + (
                xmat[b, 3 * r] * point_offset[i, 0]
                + xmat[b, 3 * r + 1] * point_offset[i, 1]
                + xmat[b, 3 * r + 2] * point_offset[i, 2]
            )


#: columns of the ``body_tree`` table of :func:`jacobians`
ROOT, DOF_ADR, DOF_NUM, PARENT = 0, 1, 2, 3


@njit(cache=True)
def jacobians(
    xpos, xmat, cdof, subtree_com, body_tree, dof_parent, point_body, point_offset, point_world, jac
):
    """World position (into ``point_world``) and ``[Jv; Jω]`` (into ``jac``, P × 6 × nv) of
    every point ``x_b + R_b offset`` — ``mj_jac``'s assembly from MuJoCo's own kinematics
    after ``mj_kinematics`` and ``mj_comPos``: the motion subspaces ``cdof`` (nv × 6,
    angular then linear, at the subtree COM of the body's root) and ``subtree_com``. Column
    i of the dofs on the body's chain: ``Jω = cdof_ω``, ``Jv = cdof_v + cdof_ω × (p − c_root)``.

    ``body_tree[b]`` = (root body, first dof, number of dofs, parent body) (MuJoCo's
    ``body_rootid``, ``body_dofadr``, ``body_dofnum``, ``body_parentid``), ``dof_parent``
    = ``dof_parentid``."""
    point_positions(xpos, xmat, point_body, point_offset, point_world)
    nv = jac.shape[2]
    for p in range(point_body.shape[0]):
        for r in range(6):
            for c in range(nv):
                jac[p, r, c] = 0.0
        b = point_body[p]
        root = body_tree[b, ROOT]
        ox = point_world[p, 0] - subtree_com[root, 0]
        oy = point_world[p, 1] - subtree_com[root, 1]
        oz = point_world[p, 2] - subtree_com[root, 2]
        while b > 0 and body_tree[b, DOF_NUM] == 0:  # fixed bodies move with their parent
            b = body_tree[b, PARENT]
        if b == 0:
            continue
        i = body_tree[b, DOF_ADR] + body_tree[b, DOF_NUM] - 1
        while i >= 0:
            w0, w1, w2 = cdof[i, 0], cdof[i, 1], cdof[i, 2]
            jac[p, 3, i] = w0
            jac[p, 4, i] = w1
            jac[p, 5, i] = w2
            jac[p, 0, i] = cdof[i, 3] + (w1 * oz - w2 * oy)
            jac[p, 1, i] = cdof[i, 4] + (w2 * ox - w0 * oz)
            jac[p, 2, i] = cdof[i, 5] + (w0 * oy - w1 * ox)
            i = dof_parent[i]


@njit(cache=True)
def jacobians_forward(
    kinematics,
    kinematics_shifted,
    body_tree,
    dof_parent,
    point_body,
    point_offset,
    point_world,
    point_world_shifted,
    inv_step,
    jac,
    jac_shifted,
    jac_dot,
):
    """:func:`jacobians` at q (``kinematics`` = (xpos, xmat, cdof, subtree_com) of its
    data) and at q + h q̇ (``kinematics_shifted``), then :func:`forward_difference`."""
    xpos, xmat, cdof, com = kinematics
    jacobians(xpos, xmat, cdof, com, body_tree, dof_parent, point_body, point_offset, point_world, jac)
    xpos, xmat, cdof, com = kinematics_shifted
    jacobians(
        xpos,
        xmat,
        cdof,
        com,
        body_tree,
        dof_parent,
        point_body,
        point_offset,
        point_world_shifted,
        jac_shifted,
    )
    forward_difference(jac, jac_shifted, inv_step, jac_dot)


@njit(cache=True)
def forward_difference(jac, jac_shifted, inv_step, out):
    """``out = (J(q + h q̇) − J(q)) / h`` (``inv_step`` = 1/h [1/s])."""
    for i in range(jac.shape[0]):
        for r in range(jac.shape[1]):
            for c in range(jac.shape[2]):
                out[i, r, c] = (jac_shifted[i, r, c] - jac[i, r, c]) * inv_step


@njit(cache=True)
def world_inertia(xmat, body, inertia, out):
    """``out = R I Rᵀ`` (3×3) for the rotation R of ``body``."""
    for r in range(3):
        # row r of R I
        a0 = (
            xmat[body, 3 * r] * inertia[0, 0]
            + xmat[body, 3 * r + 1] * inertia[1, 0]
            + xmat[body, 3 * r + 2] * inertia[2, 0]
        )
        a1 = (
            xmat[body, 3 * r] * inertia[0, 1]
            + xmat[body, 3 * r + 1] * inertia[1, 1]
            + xmat[body, 3 * r + 2] * inertia[2, 1]
        )
        a2 = (
            xmat[body, 3 * r] * inertia[0, 2]
            + xmat[body, 3 * r + 1] * inertia[1, 2]
            + xmat[body, 3 * r + 2] * inertia[2, 2]
        )
        for c in range(3):
            out[r, c] = a0 * xmat[body, 3 * c] + a1 * xmat[body, 3 * c + 1] + a2 * xmat[body, 3 * c + 2]


@njit(cache=True)
def world_inertias(xmat, mp_body, mp_inertia, out):
    """``R I Rᵀ`` of every mass point, (p, 3, 3)."""
    for s in range(mp_body.shape[0]):
        world_inertia(xmat, mp_body[s], mp_inertia[s], out[s])


@njit(cache=True)
def _mat3_vec(A, v, out):
    for r in range(3):
        out[r] = A[r, 0] * v[0] + A[r, 1] * v[1] + A[r, 2] * v[2]


@njit(cache=True)
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def _jac_vec(jac, i, row0, v, out):
    """``out = J[i, row0:row0 + 3] v``."""
    for r in range(3):
        s = 0.0
        for c in range(v.shape[0]):
            s += jac[i, row0 + r, c] * v[c]
        out[r] = s


@njit(cache=True)
def mass_matrix(jac, xmat, mp_point, mp_body, mp_mass, mp_inertia, out):
    """``M = Σ m Jvᵀ Jv + Jωᵀ Iʷ Jω`` (nv × nv)."""
    nv = jac.shape[2]
    Iw = np.empty((3, 3))
    W = np.empty((3, nv))
    out[:, :] = 0.0
    for s in range(mp_point.shape[0]):
        i, m = mp_point[s], mp_mass[s]
        world_inertia(xmat, mp_body[s], mp_inertia[s], Iw)
        for c in range(nv):
            for r in range(3):
                W[r, c] = Iw[r, 0] * jac[i, 3, c] + Iw[r, 1] * jac[i, 4, c] + Iw[r, 2] * jac[i, 5, c]
        for a in range(nv):
            for c in range(nv):
                lin = jac[i, 0, a] * jac[i, 0, c] + jac[i, 1, a] * jac[i, 1, c] + jac[i, 2, a] * jac[i, 2, c]
                ang = jac[i, 3, a] * W[0, c] + jac[i, 4, a] * W[1, c] + jac[i, 5, a] * W[2, c]
                out[a, c] += m * lin + ang


@njit(cache=True)
def coriolis_matrix(jac, jac_dot, xmat, mp_point, mp_body, mp_mass, mp_inertia, qd, factorization, out):
    """C (nv × nv) with ``C q̇`` the velocity-product force (left-hand side):
    ``Σ m Jvᵀ J̇v + Jωᵀ (Iʷ J̇ω + [ω]× Iʷ Jω)`` (consistent) or
    ``Σ m Jvᵀ J̇v + Jωᵀ (Iʷ J̇ω − [Iʷ ω]× Jω)`` (original), ``ω = Jω q̇``."""
    nv = jac.shape[2]
    Iw = np.empty((3, 3))
    A = np.empty((3, nv))
    col = np.empty(3)
    w_col = np.empty(3)
    omega = np.empty(3)
    h = np.empty(3)
    cr = np.empty(3)
    out[:, :] = 0.0
    for s in range(mp_point.shape[0]):
        i, m = mp_point[s], mp_mass[s]
        world_inertia(xmat, mp_body[s], mp_inertia[s], Iw)
        _jac_vec(jac, i, 3, qd, omega)
        _mat3_vec(Iw, omega, h)
        for c in range(nv):
            for r in range(3):
                col[r] = jac_dot[i, 3 + r, c]
            _mat3_vec(Iw, col, A[:, c])
            for r in range(3):
                col[r] = jac[i, 3 + r, c]
            if factorization == CONSISTENT:
                _mat3_vec(Iw, col, w_col)
                _cross(omega, w_col, cr)
                for r in range(3):
                    A[r, c] += cr[r]
            else:
                _cross(h, col, cr)
                for r in range(3):
                    A[r, c] -= cr[r]
        for a in range(nv):
            for c in range(nv):
                lin = (
                    jac[i, 0, a] * jac_dot[i, 0, c]
                    + jac[i, 1, a] * jac_dot[i, 1, c]
                    + jac[i, 2, a] * jac_dot[i, 2, c]
                )
                ang = jac[i, 3, a] * A[0, c] + jac[i, 4, a] * A[1, c] + jac[i, 5, a] * A[2, c]
                out[a, c] += m * lin + ang


# Per mass point, the products of its Jacobians with the tick's vectors, in one row of a
# work array: J ζ̇ + J̇ ζ (6), Jω ζ (3), Jω q̇ (3), J ξ (6).
ACC, BW, OMEGA, XI = 0, 6, 9, 12
WORK = 18


@njit(cache=True)
def _point_products(jac, jac_dot, i, qd, zeta, zeta_dot, xi, out):
    """Row ``out`` of the work array for Jacobian point ``i`` (layout ACC, BW, OMEGA, XI)."""
    nv = jac.shape[2]
    for r in range(6):
        a = 0.0
        b = 0.0
        x = 0.0
        for c in range(nv):
            a += jac[i, r, c] * zeta_dot[c]
            b += jac_dot[i, r, c] * zeta[c]
            x += jac[i, r, c] * xi[c]
        out[ACC + r] = a + b
        out[XI + r] = x
    for r in range(3):
        z = 0.0
        w = 0.0
        for c in range(nv):
            z += jac[i, 3 + r, c] * zeta[c]
            w += jac[i, 3 + r, c] * qd[c]
        out[BW + r] = z
        out[OMEGA + r] = w


@njit(cache=True)
def _inertial_torque(Iw, row, factorization, out):
    """Torque part of ``M ζ̇ + C ζ`` at a point: ``Iʷ (Jω ζ̇ + J̇ω ζ)`` plus ``ω × Iʷ Jω ζ``
    (consistent) or minus ``(Iʷ ω) × Jω ζ`` (original), from a work-array row."""
    for r in range(3):
        out[r] = Iw[r, 0] * row[ACC + 3] + Iw[r, 1] * row[ACC + 4] + Iw[r, 2] * row[ACC + 5]
    if factorization == CONSISTENT:
        a, b = row[OMEGA : OMEGA + 3], row[BW : BW + 3]  # ω, Jω ζ: + ω × (Iʷ b)
    else:
        a, b = row[BW : BW + 3], row[OMEGA : OMEGA + 3]  # Jω ζ, ω: − (Iʷ ω) × a = + a × (Iʷ ω)
    i0 = Iw[0, 0] * b[0] + Iw[0, 1] * b[1] + Iw[0, 2] * b[2]
    i1 = Iw[1, 0] * b[0] + Iw[1, 1] * b[1] + Iw[1, 2] * b[2]
    i2 = Iw[2, 0] * b[0] + Iw[2, 1] * b[1] + Iw[2, 2] * b[2]
    out[0] += a[1] * i2 - a[2] * i1
    out[1] += a[2] * i0 - a[0] * i2
    out[2] += a[0] * i1 - a[1] * i0


@njit(cache=True)
def _inertial_pass(
    jac,
    jac_dot,
    xmat,
    mp_point,
    mp_body,
    mp_mass,
    mp_inertia,
    qd,
    zeta,
    zeta_dot,
    xi,
    factorization,
    work,
    force,
):
    """One pass over the mass points: fills ``work`` (p × WORK), adds ``M ζ̇ + C ζ`` to
    ``force`` and returns ``ξᵀ M ξ``."""
    nv = jac.shape[2]
    Iw = np.empty((3, 3))
    tw = np.empty(3)
    xMx = 0.0
    for s in range(mp_point.shape[0]):
        i, m = mp_point[s], mp_mass[s]
        row = work[s]
        world_inertia(xmat, mp_body[s], mp_inertia[s], Iw)
        _point_products(jac, jac_dot, i, qd, zeta, zeta_dot, xi, row)
        _inertial_torque(Iw, row, factorization, tw)
        for c in range(nv):
            lin = jac[i, 0, c] * row[ACC] + jac[i, 1, c] * row[ACC + 1] + jac[i, 2, c] * row[ACC + 2]
            ang = jac[i, 3, c] * tw[0] + jac[i, 4, c] * tw[1] + jac[i, 5, c] * tw[2]
            force[c] += m * lin + ang
        xv, xw = row[XI : XI + 3], row[XI + 3 : XI + 6]
        quad = 0.0
        for r in range(3):
            quad += xw[r] * (Iw[r, 0] * xw[0] + Iw[r, 1] * xw[1] + Iw[r, 2] * xw[2])
        xMx += m * (xv[0] * xv[0] + xv[1] * xv[1] + xv[2] * xv[2]) + quad
    return xMx


@njit(cache=True)
def inertial_force(
    jac, jac_dot, xmat, mp_point, mp_body, mp_mass, mp_inertia, qd, zeta, zeta_dot, factorization, out
):
    """``M ζ̇ + C ζ`` (nv) without forming M or C, C in ``factorization``."""
    out[:] = 0.0
    work = np.empty((mp_point.shape[0], WORK))
    _inertial_pass(
        jac,
        jac_dot,
        xmat,
        mp_point,
        mp_body,
        mp_mass,
        mp_inertia,
        qd,
        zeta,
        zeta_dot,
        zeta,
        factorization,
        work,
        out,
    )


@njit(cache=True)
def mass_quadratic(jac, xmat, mp_point, mp_body, mp_mass, mp_inertia, v):
    """``vᵀ M v`` without forming M."""
    Iw = np.empty((3, 3))
    jv = np.empty(6)
    total = 0.0
    for s in range(mp_point.shape[0]):
        i = mp_point[s]
        world_inertia(xmat, mp_body[s], mp_inertia[s], Iw)
        for r in range(6):
            x = 0.0
            for c in range(v.shape[0]):
                x += jac[i, r, c] * v[c]
            jv[r] = x
        ang = 0.0
        for r in range(3):
            ang += jv[3 + r] * (Iw[r, 0] * jv[3] + Iw[r, 1] * jv[4] + Iw[r, 2] * jv[5])
        total += mp_mass[s] * (jv[0] * jv[0] + jv[1] * jv[1] + jv[2] * jv[2]) + ang
    return total


@njit(cache=True)
def _load_z_row(jac, xmat, point, body, offset, out):
    """z row of the linear Jacobian at ``point + R offset``: ``Jv_z − (d_x Jω_y − d_y Jω_x)``
    with ``d = R offset`` (world)."""
    dx = xmat[body, 0] * offset[0] + xmat[body, 1] * offset[1] + xmat[body, 2] * offset[2]
    dy = xmat[body, 3] * offset[0] + xmat[body, 4] * offset[1] + xmat[body, 5] * offset[2]
    for c in range(jac.shape[2]):
        out[c] = jac[point, 2, c] - (dx * jac[point, 4, c] - dy * jac[point, 3, c])


@njit(cache=True)
def load_z_jacobians(jac, xmat, load_point, load_body, load_offset, out):
    """(n_loads, nv): the z row of the linear Jacobian of every load point."""
    for l in range(load_point.shape[0]):
        _load_z_row(jac, xmat, load_point[l], load_body[l], load_offset[l], out[l])


@njit(cache=True)
def gravity_force(jac, xmat, load_point, load_body, load_offset, load_mass, gravity, out):
    """``Σ_l Jv(p_l)ᵀ (0, 0, −m_l g)`` (nv) [N·m], the weights' generalized force (right-hand
    side, = −g(q))."""
    z = np.empty(jac.shape[2])
    out[:] = 0.0
    for l in range(load_point.shape[0]):
        _load_z_row(jac, xmat, load_point[l], load_body[l], load_offset[l], z)
        w = -gravity * load_mass[l]
        for c in range(z.shape[0]):
            out[c] += w * z[c]


# ------------------------------------------------------------------ adaptive model
@njit(cache=True)
def aggregate_terms(term_slot, term_mass, term_inertia, mp_mass, mp_inertia):
    """Sum every term's mass and inertia into its mass point (``ChainDynamics``' aggregation)."""
    mp_mass[:] = 0.0
    mp_inertia[:, :, :] = 0.0
    for t in range(term_slot.shape[0]):
        s = term_slot[t]
        mp_mass[s] += term_mass[t]
        for r in range(3):
            for c in range(3):
                mp_inertia[s, r, c] += term_inertia[t, r, c]


@njit(cache=True)
def set_parameters(
    theta,
    layout,
    unc_term,
    unc_index,
    unc_basis,
    term_mass,
    term_inertia,
    term_slot,
    mp_mass,
    mp_inertia,
    load_mass,
):
    """Write θ into the uncertain bodies' terms (mass m, inertia ``Σ θ_j E_j``) and vertex
    loads (``p_1, p_2, p_3, m − p_1 − p_2 − p_3``), then sum the terms per mass point again.

    ``unc_term[b]``: the chain term of body b; the rest as in the module docstring."""
    n_bodies = unc_term.shape[0]
    local = np.zeros((n_bodies, MAX_LOCAL))
    for i in range(layout.shape[0]):
        local[layout[i, 0], layout[i, 1]] = theta[i]
    for b in range(n_bodies):
        k = unc_index[b, 2]
        t = unc_term[b]
        m = local[b, 0]
        term_mass[t] = m
        for r in range(3):
            for c in range(3):
                s = 0.0
                for j in range(k):
                    s += local[b, 1 + j] * unc_basis[b, j, r, c]
                term_inertia[t, r, c] = s
        p1, p2, p3 = local[b, 1 + k], local[b, 2 + k], local[b, 3 + k]
        load_mass[unc_index[b, 3]] = p1
        load_mass[unc_index[b, 4]] = p2
        load_mass[unc_index[b, 5]] = p3
        load_mass[unc_index[b, 6]] = m - ((p1 + p2) + p3)
    aggregate_terms(term_slot, term_mass, term_inertia, mp_mass, mp_inertia)


#: most local parameters (m, k inertia coefficients, p_1..p_3) of one uncertain body
MAX_LOCAL = 16


@njit(cache=True)
def _regressor_rows(jac, xmat, mp_point, load_z, gravity, work, unc_index, unc_basis, layout, out):
    """Φ (n_θ × nv) of the uncertain bodies from the work rows of their mass points and
    the loads' z rows, consistent factorisation of the inertial part:

    * ``Y_m = Jvᵀ (Jv ζ̇ + J̇v ζ) + g Jv_z(v_4)``
    * ``Y_E = Jωᵀ (Eʷ (Jω ζ̇ + J̇ω ζ) + ω × Eʷ Jω ζ)``, ``Eʷ = R E Rᵀ`` (R of the rotation body)
    * ``Y_pi = g (Jv_z(v_i) − Jv_z(v_4))``, i = 1..3.
    """
    nv = jac.shape[2]
    n_bodies = unc_index.shape[0]
    local = np.empty((n_bodies, MAX_LOCAL, nv))
    Ew = np.empty((3, 3))
    e = np.empty(3)
    for b in range(n_bodies):
        slot, rot, k = unc_index[b, 0], unc_index[b, 1], unc_index[b, 2]
        i = mp_point[slot]
        row = work[slot]
        acc, bw, omega = row[ACC : ACC + 6], row[BW : BW + 3], row[OMEGA : OMEGA + 3]
        for c in range(nv):
            local[b, 0, c] = acc[0] * jac[i, 0, c] + acc[1] * jac[i, 1, c] + acc[2] * jac[i, 2, c]
        for j in range(k):
            world_inertia(xmat, rot, unc_basis[b, j], Ew)
            eb0 = Ew[0, 0] * bw[0] + Ew[0, 1] * bw[1] + Ew[0, 2] * bw[2]
            eb1 = Ew[1, 0] * bw[0] + Ew[1, 1] * bw[1] + Ew[1, 2] * bw[2]
            eb2 = Ew[2, 0] * bw[0] + Ew[2, 1] * bw[1] + Ew[2, 2] * bw[2]
            for r in range(3):
                e[r] = Ew[r, 0] * acc[3] + Ew[r, 1] * acc[4] + Ew[r, 2] * acc[5]
            e[0] += omega[1] * eb2 - omega[2] * eb1
            e[1] += omega[2] * eb0 - omega[0] * eb2
            e[2] += omega[0] * eb1 - omega[1] * eb0
            for c in range(nv):
                local[b, 1 + j, c] = e[0] * jac[i, 3, c] + e[1] * jac[i, 4, c] + e[2] * jac[i, 5, c]
        l4 = unc_index[b, 6]
        for c in range(nv):
            last = gravity * load_z[l4, c]
            local[b, 0, c] += last
            for v in range(3):
                local[b, 1 + k + v, c] = gravity * load_z[unc_index[b, 3 + v], c] - last
    for r in range(layout.shape[0]):
        for c in range(nv):
            out[r, c] = local[layout[r, 0], layout[r, 1], c]


@njit(cache=True)
def regressor(
    jac,
    jac_dot,
    xmat,
    mp_point,
    load_point,
    load_body,
    load_offset,
    gravity,
    qd,
    zeta,
    zeta_dot,
    unc_index,
    unc_basis,
    layout,
    out,
):
    """Φ (n_θ × nv) in ``layout`` order (see :func:`_regressor_rows`)."""
    work = np.empty((mp_point.shape[0], WORK))
    for b in range(unc_index.shape[0]):
        slot = unc_index[b, 0]
        _point_products(jac, jac_dot, mp_point[slot], qd, zeta, zeta_dot, zeta, work[slot])
    load_z = np.empty((load_point.shape[0], jac.shape[2]))
    load_z_jacobians(jac, xmat, load_point, load_body, load_offset, load_z)
    _regressor_rows(jac, xmat, mp_point, load_z, gravity, work, unc_index, unc_basis, layout, out)


@njit(cache=True)
def control_terms(
    jac,
    jac_dot,
    xmat,
    mp_point,
    mp_body,
    mp_mass,
    mp_inertia,
    load_point,
    load_body,
    load_offset,
    load_mass,
    gravity,
    damping,
    qd,
    zeta,
    zeta_dot,
    xi,
    factorization,
    unc_index,
    unc_basis,
    layout,
    compensation,
    phi,
):
    """One control tick of the adaptive model in one pass: ``compensation = M ζ̇ + C ζ −
    Q_g − Q_d`` (Q_g the weights' force, ``Q_d = −c q̇`` the damping), Φ into ``phi``;
    returns ``ξᵀ M ξ``."""
    nv = jac.shape[2]
    for c in range(nv):
        compensation[c] = damping[c] * qd[c]
    work = np.empty((mp_point.shape[0], WORK))
    xMx = _inertial_pass(
        jac,
        jac_dot,
        xmat,
        mp_point,
        mp_body,
        mp_mass,
        mp_inertia,
        qd,
        zeta,
        zeta_dot,
        xi,
        factorization,
        work,
        compensation,
    )
    load_z = np.empty((load_point.shape[0], nv))
    load_z_jacobians(jac, xmat, load_point, load_body, load_offset, load_z)
    for l in range(load_point.shape[0]):
        w = gravity * load_mass[l]
        for c in range(nv):
            compensation[c] += w * load_z[l, c]
    _regressor_rows(jac, xmat, mp_point, load_z, gravity, work, unc_index, unc_basis, layout, phi)
    return xMx


# ------------------------------------------------------------------------ IO-RAC law
@njit(cache=True)
def tracking_errors(q, qd, r, rd, rdd, K1, eps, zeta, zeta_dot, xi):
    """``ε = q − r``, ``ζ = ṙ − K1 ε``, ``ζ̇ = r̈ − K1 (q̇ − ṙ)``, ``ξ = q̇ − ζ`` (into the
    last four arguments)."""
    n = q.shape[0]
    for i in range(n):
        eps[i] = q[i] - r[i]
    for i in range(n):
        s = 0.0
        t = 0.0
        for j in range(n):
            s += K1[i, j] * eps[j]
            t += K1[i, j] * (qd[j] - rd[j])
        zeta[i] = rd[i] - s
        zeta_dot[i] = rdd[i] - t
    for i in range(n):
        xi[i] = qd[i] - zeta[i]


@njit(cache=True)
def feedback_gain(Jw, K2, c1, out):
    """IO-RAC's feedback gain ``G = c1 (J_wᵀ J_w + K2)`` (n × n) from J_w (n_w × n)."""
    n = K2.shape[0]
    for a in range(n):
        for b in range(n):
            s = 0.0
            for k in range(Jw.shape[0]):
                s += Jw[k, a] * Jw[k, b]
            out[a, b] = c1 * (s + K2[a, b])


@njit(cache=True)
def control_law(
    tau_model,
    phi,
    kinetic,
    eps,
    xi,
    G,
    smc_gain,
    smc_slope,
    B,
    K3,
    theta,
    gamma_dt,
    adapt,
    u,
    u_feedback,
    theta_next,
):
    """One tick of the law after the model terms.

    ``τ_fb = −G ξ`` (minus ``K_s tanh(κ ξ)`` when ``smc_gain`` is not empty); the input
    ``u = τ_model + τ_fb`` and its feedback part ``u_feedback = τ_fb``, or with an input
    matrix B (``B`` not empty) the solutions of ``B u = τ_model + τ_fb``, ``B u_fb = τ_fb``;
    ``θ_next = θ − Δt Γ⁻¹ Φ ξ`` (``gamma_dt`` = Δt Γ⁻¹'s diagonal; θ unchanged without
    ``adapt``). Returns the Lyapunov value ``½ ξᵀ M̂ ξ + ½ εᵀ K3 ε`` (``kinetic`` = ξᵀ M̂ ξ).
    """
    n = xi.shape[0]
    tau_fb = np.empty(n)
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += G[i, j] * xi[j]
        tau_fb[i] = -s
    if smc_gain.shape[0] > 0:
        for i in range(n):
            tau_fb[i] -= smc_gain[i] * math.tanh(smc_slope * xi[i])
    if B.shape[0] == 0:
        for i in range(n):
            u[i] = tau_model[i] + tau_fb[i]
            u_feedback[i] = tau_fb[i]
    else:
        rhs = np.empty((n, 2))
        for i in range(n):
            rhs[i, 0] = tau_model[i] + tau_fb[i]
            rhs[i, 1] = tau_fb[i]
        both = np.linalg.solve(B, rhs)
        for i in range(u.shape[0]):
            u[i] = both[i, 0]
            u_feedback[i] = both[i, 1]
    quad = 0.0
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += K3[i, j] * eps[j]
        quad += eps[i] * s
    for k in range(theta.shape[0]):
        if adapt:
            s = 0.0
            for j in range(n):
                s += phi[k, j] * xi[j]
            theta_next[k] = theta[k] - gamma_dt[k] * s
        else:
            theta_next[k] = theta[k]
    return 0.5 * kinetic + 0.5 * quad


@njit(cache=True)
def chain_tick(
    jac,
    jac_dot,
    xmat,
    mp_point,
    mp_body,
    mp_mass,
    mp_inertia,
    load_point,
    load_body,
    load_offset,
    load_mass,
    term_mass,
    term_inertia,
    term_slot,
    gravity,
    damping,
    factorization,
    unc_term,
    unc_index,
    unc_basis,
    layout,
    model_theta,
    q,
    qd,
    r,
    rd,
    rdd,
    gains,
    smc_gain,
    smc_slope,
    theta,
    gamma_dt,
    adapt,
    vectors,
    theta_next,
):
    """One IO-RAC tick on an adaptive chain model with joint torques as inputs (B = I):
    :func:`tracking_errors`, :func:`control_terms`, :func:`control_law` and, when
    adapting, :func:`set_parameters` of ``θ_next`` into the model (its ``model_theta`` and
    the chain's term and load arrays) in one call.

    ``gains`` stacks (K1, G, K3) (3 × n × n); ``vectors`` receives the rows ε, ζ, ζ̇, ξ, u,
    u_feedback (6 × n); returns the Lyapunov value."""
    n = q.shape[0]
    eps, zeta, zeta_dot, xi, u, u_feedback = (
        vectors[0],
        vectors[1],
        vectors[2],
        vectors[3],
        vectors[4],
        vectors[5],
    )
    tracking_errors(q, qd, r, rd, rdd, gains[0], eps, zeta, zeta_dot, xi)
    compensation = np.empty(n)
    phi = np.empty((layout.shape[0], n))
    kinetic = control_terms(
        jac,
        jac_dot,
        xmat,
        mp_point,
        mp_body,
        mp_mass,
        mp_inertia,
        load_point,
        load_body,
        load_offset,
        load_mass,
        gravity,
        damping,
        qd,
        zeta,
        zeta_dot,
        xi,
        factorization,
        unc_index,
        unc_basis,
        layout,
        compensation,
        phi,
    )
    no_input_matrix = np.zeros((0, 0))
    lyapunov = control_law(
        compensation,
        phi,
        kinetic,
        eps,
        xi,
        gains[1],
        smc_gain,
        smc_slope,
        no_input_matrix,
        gains[2],
        theta,
        gamma_dt,
        adapt,
        u,
        u_feedback,
        theta_next,
    )
    if adapt:
        model_theta[:] = theta_next
        set_parameters(
            model_theta,
            layout,
            unc_term,
            unc_index,
            unc_basis,
            term_mass,
            term_inertia,
            term_slot,
            mp_mass,
            mp_inertia,
            load_mass,
        )
    return lyapunov


# --------------------------------------------------------------------------------------
# consistent uncertain bodies (iorac_mj.dynamics.consistent, docs/arm4d.md A13.2): the
# standard parameters written into the chain's terms and the regressor. ``rep`` (B, 10, 10)
# the representation matrices T ((p_1..p_4, ΔI) = T θ_b), ``point_rows`` (B, 4) the rows of
# ``jac`` of the four point masses, ``origin_rows`` (B,) each carrying frame's origin,
# ``body_ids`` (B,) the carrying bodies; tensor entries in the order (xx, yy, zz, xy, xz, yz).
# --------------------------------------------------------------------------------------
# (row, column) of the six tensor entries
_TENSOR_ROW = np.array([0, 1, 2, 0, 0, 1], dtype=np.int64)
_TENSOR_COL = np.array([0, 1, 2, 1, 2, 2], dtype=np.int64)


@njit(cache=True)
def consistent_set_parameters(
    theta,
    rep,
    point_terms,
    tensor_terms,
    point_loads,
    term_mass,
    term_inertia,
    load_mass,
    term_slot,
    mass_point_mass,
    mass_point_inertia,
):
    """Write θ (B·10) as the representation's point masses (terms and loads) and tensors,
    then sum every term into its mass point again (ChainDynamics' aggregation)."""
    n_bodies = rep.shape[0]
    rows = _TENSOR_ROW
    cols = _TENSOR_COL
    for b in range(n_bodies):
        for i in range(10):
            v = 0.0
            for j in range(10):
                v += rep[b, i, j] * theta[10 * b + j]
            if i < 4:
                term_mass[point_terms[b, i]] = v
                load_mass[point_loads[b, i]] = v
            else:
                k = i - 4
                t = tensor_terms[b]
                term_inertia[t, rows[k], cols[k]] = v
                term_inertia[t, cols[k], rows[k]] = v
    aggregate_terms(term_slot, term_mass, term_inertia, mass_point_mass, mass_point_inertia)


@njit(cache=True)
def consistent_regressor(
    jac, jac_dot, xmat, point_rows, origin_rows, body_ids, rep, gravity, qd, zeta, zeta_dot, out
):
    """Φ (B·10 × nv) = Tᵀ Φ_rep per body: rows of the point masses
    ``Jv_iᵀ (Jv_i ζ̇ + J̇v_i ζ) + g Jv_i,z`` and of the tensor basis at the origin
    ``Jωᵀ R (E_j a' + ω' × E_j b')`` (docs/arm4d.md A13.2)."""
    nv = jac.shape[2]
    n_bodies = rep.shape[0]
    phi_rep = np.empty((10, nv))
    acc = np.empty(3)
    a_w = np.empty(3)
    b_w = np.empty(3)
    w_w = np.empty(3)
    a_b = np.empty(3)
    b_b = np.empty(3)
    w_b = np.empty(3)
    inner = np.empty(3)
    Eb = np.empty(3)
    Ea = np.empty(3)
    G = np.empty((nv, 3))
    for b in range(n_bodies):
        # point masses
        for i in range(4):
            p = point_rows[b, i]
            for r in range(3):
                v = 0.0
                for c in range(nv):
                    v += jac[p, r, c] * zeta_dot[c] + jac_dot[p, r, c] * zeta[c]
                acc[r] = v
            for c in range(nv):
                phi_rep[i, c] = (
                    jac[p, 0, c] * acc[0] + jac[p, 1, c] * acc[1] + jac[p, 2, c] * acc[2]
                ) + gravity * jac[p, 2, c]
        # tensor basis at the origin, in carrying-frame axes
        o = origin_rows[b]
        body = body_ids[b]
        for r in range(3):
            va = 0.0
            vb = 0.0
            vw = 0.0
            for c in range(nv):
                va += jac[o, 3 + r, c] * zeta_dot[c] + jac_dot[o, 3 + r, c] * zeta[c]
                vb += jac[o, 3 + r, c] * zeta[c]
                vw += jac[o, 3 + r, c] * qd[c]
            a_w[r] = va
            b_w[r] = vb
            w_w[r] = vw
        for r in range(3):  # Rᵀ x: column r of R (xmat row-major)
            a_b[r] = xmat[body, r] * a_w[0] + xmat[body, 3 + r] * a_w[1] + xmat[body, 6 + r] * a_w[2]
            b_b[r] = xmat[body, r] * b_w[0] + xmat[body, 3 + r] * b_w[1] + xmat[body, 6 + r] * b_w[2]
            w_b[r] = xmat[body, r] * w_w[0] + xmat[body, 3 + r] * w_w[1] + xmat[body, 6 + r] * w_w[2]
        for c in range(nv):  # G = Jωᵀ R
            for k in range(3):
                G[c, k] = (
                    jac[o, 3, c] * xmat[body, k]
                    + jac[o, 4, c] * xmat[body, 3 + k]
                    + jac[o, 5, c] * xmat[body, 6 + k]
                )
        for j in range(6):
            rr = _TENSOR_ROW[j]
            cc = _TENSOR_COL[j]
            # E_j x for the symmetric basis element with ones at (rr, cc) and (cc, rr)
            for k in range(3):
                Ea[k] = 0.0
                Eb[k] = 0.0
            Ea[rr] += a_b[cc]
            Eb[rr] += b_b[cc]
            if rr != cc:
                Ea[cc] += a_b[rr]
                Eb[cc] += b_b[rr]
            inner[0] = Ea[0] + (w_b[1] * Eb[2] - w_b[2] * Eb[1])
            inner[1] = Ea[1] + (w_b[2] * Eb[0] - w_b[0] * Eb[2])
            inner[2] = Ea[2] + (w_b[0] * Eb[1] - w_b[1] * Eb[0])
            for c in range(nv):
                phi_rep[4 + j, c] = G[c, 0] * inner[0] + G[c, 1] * inner[1] + G[c, 2] * inner[2]
        # Φ_b = Tᵀ Φ_rep
        for i in range(10):
            for c in range(nv):
                v = 0.0
                for k in range(10):
                    v += rep[b, k, i] * phi_rep[k, c]
                out[10 * b + i, c] = v
