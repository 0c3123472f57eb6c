"""Kernels of :class:`~iorac_mj.dynamics.consistent.ConsistentChainModel`: writing the
standard parameters into the chain's terms (:func:`set_parameters`) and the regressor
(:func:`regressor`), docs/arm4d.md A13.2.

Inputs are the chain's arrays (:class:`~iorac_mj.dynamics.chain.ChainArrays`: ``jac``,
``jac_dot`` (P, 6, nv), ``xmat`` (nbody, 9)) and the model's description of its B bodies,
constant after construction: ``rep`` (B, 10, 10) the representation matrices T
((p_1..p_4, ΔI) = T θ_b), ``point_rows`` (B, 4) the rows of ``jac`` of the four point
masses, ``origin_rows`` (B,) the row of each carrying frame's origin, ``body_ids`` (B,) the
carrying bodies. Tensor entries are in the order (xx, yy, zz, xy, xz, yz).
"""

from __future__ import annotations

import numpy as np
from numba import njit

# (row, column) of the six tensor entries
_R = np.array([0, 1, 2, 0, 0, 1], dtype=np.int64)
_C = np.array([0, 1, 2, 1, 2, 2], dtype=np.int64)


@njit(cache=True)
def set_parameters(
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
    rows = _R
    cols = _C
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
    for s in range(mass_point_mass.shape[0]):
        mass_point_mass[s] = 0.0
        for r in range(3):
            for c in range(3):
                mass_point_inertia[s, r, c] = 0.0
    for t in range(term_mass.shape[0]):
        s = term_slot[t]
        mass_point_mass[s] += term_mass[t]
        for r in range(3):
            for c in range(3):
                mass_point_inertia[s, r, c] += term_inertia[t, r, c]


@njit(cache=True)
def regressor(jac, jac_dot, xmat, point_rows, origin_rows, body_ids, rep, gravity, qd, zeta, zeta_dot, out):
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
            rr = _R[j]
            cc = _C[j]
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
