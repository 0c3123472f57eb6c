"""Compiled kernels of the robust update's projection (docs/arm4d.md A12.2, A13.4): the exact
polyhedral projection of :class:`~iorac_mj.control.adaptation.PolyhedralProjection` and the
cutting-plane pseudo-inertia projection of
:class:`~iorac_mj.control.adaptation.PseudoInertiaProjection`, the same algorithms as those
classes' NumPy/SciPy path (which stays their oracle, ``compiled=False``).

Both solve, for an estimate ``x`` (n,) and the metric's inverse ``P`` (n, n, symmetric
positive definite), min (θ − x)ᵀ P⁻¹ (θ − x) over a set Θ, in the units of θ:

* :func:`polyhedral_project`: Θ = {θ : A θ ≥ b}. With P = R Rᵀ and z = R⁻¹(θ − x) it is the
  least-distance problem min |z| s.t. (A R) z ≥ b − A x, solved through its non-negative
  least-squares dual (Lawson and Hanson's LDP; the NNLS by their active-set algorithm,
  :func:`nnls`, in place of ``scipy.optimize.nnls``), then polished as the KKT system on the
  rows the dual found active.
* :func:`pseudo_inertia_project`: Θ = {θ : J(θ_b) ⪰ ε 1 per body, A θ ≥ b} by cutting planes
  uᵀ J(θ_b) u ≥ ε over the eigenvectors u of J whose eigenvalue is below ε − tol.

The feasibility test of a body is a Cholesky factorisation of J − (ε − tol + δ) 1 (δ =
:data:`CHOLESKY_GUARD` (1 + ‖J‖_F)): it succeeds only when every eigenvalue of J is at least
ε − tol, so such a body has no cut, the decision of the eigenvalue test; when it fails the
eigenvalues are computed (``np.linalg.eigh``, LAPACK) and decide, as in the NumPy path.

Bodies are given as ``bodies`` (B, 10) int64: the positions in θ of (m, hx, hy, hz, Ixx,
Iyy, Izz, Ixy, Ixz, Iyz) (standard parameters about the carrying frame's origin, kg, kg·m,
kg·m²). Return codes (int): :data:`UNTOUCHED` (x feasible, returned as is), :data:`PROJECTED`,
:data:`NOT_FINITE` (x or P not finite: x returned), :data:`EMPTY_SET` (the LDP's infeasibility
certificate), :data:`MAX_ITERATIONS` (the NNLS did not converge).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

UNTOUCHED = 0
PROJECTED = 1
NOT_FINITE = 2
EMPTY_SET = -1
MAX_ITERATIONS = -2

#: relative guard of the Cholesky feasibility test [1] (times 1 + ‖J‖_F in kg·m²): larger
#: than the backward error of a 4×4 Cholesky and of a symmetric eigensolver (~1e-15 ‖J‖),
#: so a body the Cholesky passes has every eigenvalue ≥ ε − tol in any of them
CHOLESKY_GUARD = 1e-13

_EPS = 2.220446049250313e-16


@njit(cache=True)
def pseudo_inertia_matrix(theta, ix, J):
    """J(θ_b) = [[½ tr(I_O) 1 − I_O, h], [hᵀ, m]] (4, 4) of the body at positions ``ix``."""
    m, hx, hy, hz = theta[ix[0]], theta[ix[1]], theta[ix[2]], theta[ix[3]]
    ixx, iyy, izz = theta[ix[4]], theta[ix[5]], theta[ix[6]]
    ixy, ixz, iyz = theta[ix[7]], theta[ix[8]], theta[ix[9]]
    half_trace = 0.5 * (ixx + iyy + izz)
    J[0, 0] = half_trace - ixx
    J[1, 1] = half_trace - iyy
    J[2, 2] = half_trace - izz
    J[0, 1] = J[1, 0] = -ixy
    J[0, 2] = J[2, 0] = -ixz
    J[1, 2] = J[2, 1] = -iyz
    J[0, 3] = J[3, 0] = hx
    J[1, 3] = J[3, 1] = hy
    J[2, 3] = J[3, 2] = hz
    J[3, 3] = m


@njit(cache=True)
def shifted_cholesky_succeeds(J, shift):
    """Whether J − shift·1 (symmetric, k × k) has a Cholesky factor with positive pivots
    (i.e. is positive definite up to rounding); J is not modified."""
    k = J.shape[0]
    L = np.zeros((k, k))
    for j in range(k):
        d = J[j, j] - shift
        for p in range(j):
            d -= L[j, p] * L[j, p]
        if not d > 0.0:  # also catches NaN
            return False
        L[j, j] = math.sqrt(d)
        for i in range(j + 1, k):
            s = J[i, j]
            for p in range(j):
                s -= L[i, p] * L[j, p]
            L[i, j] = s / L[j, j]
    return True


@njit(cache=True)
def body_has_no_cut(J, threshold):
    """Whether every eigenvalue of J is ≥ ``threshold`` by the guarded Cholesky test (True
    only when sure; False: undecided, ask the eigenvalues)."""
    norm = 0.0
    for i in range(4):
        for j in range(4):
            norm += J[i, j] * J[i, j]
    return shifted_cholesky_succeeds(J, threshold + CHOLESKY_GUARD * (1.0 + math.sqrt(norm)))


@njit(cache=True)
def linear_rows_hold(A, b, m, theta, rel_tol):
    """A[:m] θ − b[:m] ≥ −rel_tol (1 + |b|) on every row."""
    for i in range(m):
        s = 0.0
        for j in range(A.shape[1]):
            s += A[i, j] * theta[j]
        if not s - b[i] >= -rel_tol * (1.0 + abs(b[i])):
            return False
    return True


@njit(cache=True)
def passive_least_squares(E, f, cols, k, work, rdiag, sol):
    """min |E[:, cols[:k]] s − f| into ``sol[:k]`` by Householder QR (``work``: (M, ≥ k + 1)
    and ``rdiag``: (≥ k,) workspaces). Returns False, leaving ``sol`` undefined, when a
    column is numerically dependent on those before it (its part orthogonal to them is
    below 1e-12 of its norm) or k > M."""
    M = E.shape[0]
    if k > M:
        return False
    for c in range(k):
        for i in range(M):
            work[i, c] = E[i, cols[c]]
    for i in range(M):
        work[i, k] = f[i]
    for c in range(k):
        col_norm = 0.0
        for i in range(M):
            col_norm += E[i, cols[c]] * E[i, cols[c]]
        norm = 0.0
        for i in range(c, M):
            norm += work[i, c] * work[i, c]
        norm = math.sqrt(norm)
        if not norm > 1e-12 * math.sqrt(col_norm):
            return False
        alpha = -norm if work[c, c] >= 0.0 else norm
        work[c, c] -= alpha  # v = x − α e_c in work[c:, c], vᵀv = 2 norm (norm + |x_c|)
        vtv = 0.0
        for i in range(c, M):
            vtv += work[i, c] * work[i, c]
        for j in range(c + 1, k + 1):  # H = 1 − 2 v vᵀ / vᵀv on the later columns and f
            d = 0.0
            for i in range(c, M):
                d += work[i, c] * work[i, j]
            d *= 2.0 / vtv
            for i in range(c, M):
                work[i, j] -= d * work[i, c]
        rdiag[c] = alpha
    for c in range(k - 1, -1, -1):  # R s = (Qᵀ f)[:k]
        acc = work[c, k]
        for j in range(c + 1, k):
            acc -= work[c, j] * sol[j]
        sol[c] = acc / rdiag[c]
    return True


@njit(cache=True)
def nnls(E, f, maxiter, u):
    """Non-negative least squares min |E u − f| s.t. u ≥ 0 (Lawson and Hanson's active-set
    algorithm, ch. 23; the passive set's least squares by :func:`passive_least_squares`)
    into ``u``. Returns 0, or :data:`MAX_ITERATIONS` after ``maxiter`` inner iterations."""
    M, N = E.shape
    for j in range(N):
        u[j] = 0.0
    passive = np.zeros(N, np.bool_)
    norm1 = 0.0  # ‖E‖₁, for the dual's tolerance
    for j in range(N):
        c = 0.0
        for i in range(M):
            c += abs(E[i, j])
        norm1 = max(norm1, c)
    tol = 10.0 * _EPS * norm1 * max(M, N)
    resid = f.copy()
    w = np.empty(N)
    s = np.zeros(N)
    cols = np.empty(N, np.int64)
    # a candidate whose least squares does not take it positive (numerically dependent on
    # the passive columns) is skipped until u changes (Lawson and Hanson's safeguard)
    rejected = np.zeros(N, np.bool_)
    work = np.empty((M, min(M, N) + 1))
    rdiag = np.empty(min(M, N))
    sol = np.empty(min(M, N))
    iterations = 0
    while True:
        for j in range(N):  # the dual w = Eᵀ (f − E u)
            acc = 0.0
            for i in range(M):
                acc += E[i, j] * resid[i]
            w[j] = acc
        t, w_max = -1, tol
        for j in range(N):
            if not passive[j] and not rejected[j] and w[j] > w_max:
                t, w_max = j, w[j]
        if t < 0:
            break
        passive[t] = True
        first = True
        while True:
            iterations += 1
            if iterations > maxiter:
                return MAX_ITERATIONS
            k = 0
            for j in range(N):
                if passive[j]:
                    cols[k] = j
                    k += 1
            independent = passive_least_squares(E, f, cols, k, work, rdiag, sol)
            if not independent and not first:
                # not reached in exact arithmetic (a subset of independent columns):
                # LAPACK's minimum-norm least squares
                Ep = np.empty((M, k))
                for c in range(k):
                    for i in range(M):
                        Ep[i, c] = E[i, cols[c]]
                sol_min_norm = np.linalg.lstsq(Ep, f, -1.0)[0]
                for c in range(k):
                    sol[c] = sol_min_norm[c]
                independent = True
            for j in range(N):
                s[j] = 0.0
            all_positive = True
            if independent:
                for c in range(k):
                    s[cols[c]] = sol[c]
                    if not sol[c] > tol:
                        all_positive = False
            if first and not (independent and s[t] > tol):
                passive[t] = False
                rejected[t] = True
                break
            first = False
            if all_positive:
                break
            alpha = 2.0  # step back to the first passive entry that reaches zero
            for c in range(k):
                j = cols[c]
                if s[j] <= tol:
                    gap = u[j] - s[j]
                    a = u[j] / gap if gap > 0.0 else 0.0
                    if a < alpha:
                        alpha = a
            for j in range(N):
                u[j] += alpha * (s[j] - u[j])
            for c in range(k):
                j = cols[c]
                if u[j] <= tol:
                    u[j] = 0.0
                    passive[j] = False
        if rejected[t]:
            continue
        for j in range(N):
            rejected[j] = False
            u[j] = s[j]
        for i in range(M):
            acc = f[i]
            for j in range(N):
                acc -= E[i, j] * u[j]
            resid[i] = acc
    return 0


@njit(cache=True)
def _metric_root(P, R):
    """R with R Rᵀ = P: the Cholesky factor, or P's PSD square root V √λ when rounding left
    P semidefinite (the NumPy path's fallback)."""
    n = P.shape[0]
    for i in range(n):
        for j in range(n):
            R[i, j] = 0.0
    ok = True
    for j in range(n):
        d = P[j, j]
        for p in range(j):
            d -= R[j, p] * R[j, p]
        if not d > 0.0:
            ok = False
            break
        R[j, j] = math.sqrt(d)
        for i in range(j + 1, n):
            s = P[i, j]
            for p in range(j):
                s -= R[i, p] * R[j, p]
            R[i, j] = s / R[j, j]
    if not ok:
        lam, V = np.linalg.eigh(P)
        for i in range(n):
            for j in range(n):
                R[i, j] = V[i, j] * math.sqrt(max(lam[j], 0.0))


@njit(cache=True)
def polyhedral_project(A, b, m, x, P, rel_tol, out):
    """The projection of ``x`` onto {θ : A[:m] θ ≥ b[:m]} in the metric P⁻¹ into ``out``
    (the NumPy path of ``PolyhedralProjection.__call__``: fast path with the feasibility
    tolerance ``rel_tol`` (1 + |b|), LDP dual by :func:`nnls`, KKT polish). Returns a code
    of the module docstring."""
    n = x.shape[0]
    for j in range(n):
        out[j] = x[j]
    if linear_rows_hold(A, b, m, x, rel_tol):
        return UNTOUCHED
    Ps = np.empty((n, n))
    finite = True
    for j in range(n):
        if not math.isfinite(x[j]):
            finite = False
        for i in range(n):
            Ps[i, j] = 0.5 * (P[i, j] + P[j, i])
            if not math.isfinite(Ps[i, j]):
                finite = False
    if not finite:
        return NOT_FINITE  # a diverged loop: the runner reports it at this sample
    R = np.empty((n, n))
    _metric_root(Ps, R)
    # E = [(A R)ᵀ; (b − A x)ᵀ] (n + 1, m), f = e_n
    E = np.zeros((n + 1, m))
    for i in range(m):
        ax = 0.0
        for k in range(n):
            ax += A[i, k] * x[k]
        E[n, i] = b[i] - ax
        for j in range(n):
            g = 0.0
            for k in range(n):
                g += A[i, k] * R[k, j]
            E[j, i] = g
    f = np.zeros(n + 1)
    f[n] = 1.0
    u = np.empty(m)
    if nnls(E, f, 50 * m, u) != 0:
        return MAX_ITERATIONS
    r = np.empty(n + 1)
    for i in range(n + 1):
        acc = -f[i]
        for j in range(m):
            acc += E[i, j] * u[j]
        r[i] = acc
    # the LDP's infeasibility certificate r[n] = 0, to rounding (the NumPy path tests
    # |r[n]| < 1e-300: scipy's Householder NNLS makes a zero residual exactly zero, the
    # least squares here leave ~1e-15; a set this test passes has |z| = |r[:n]|/|r[n]|
    # beyond ~1e13)
    dual_size = 1.0
    for i in range(m):
        dual_size += abs(E[n, i]) * u[i]
    if abs(r[n]) <= 64.0 * _EPS * dual_size:
        return EMPTY_SET
    for i in range(n):  # θ = x + R z, z = −r[:n] / r[n]
        acc = 0.0
        for j in range(n):
            acc += R[i, j] * (-r[j] / r[n])
        out[i] = x[i] + acc
    # polish: the exact KKT solution on the rows the dual found active
    na = 0
    for i in range(m):
        if u[i] > 0.0:
            na += 1
    if na == 0:
        return PROJECTED
    active = np.empty(na, np.int64)
    k = 0
    for i in range(m):
        if u[i] > 0.0:
            active[k] = i
            k += 1
    PAt = np.zeros((n, na))  # P A_aᵀ
    for c in range(na):
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += Ps[i, j] * A[active[c], j]
            PAt[i, c] = acc
    S = np.zeros((na, na))  # A_a P A_aᵀ
    rhs = np.empty(na)
    for r_ in range(na):
        acc_b = b[active[r_]]
        for j in range(n):
            acc_b -= A[active[r_], j] * x[j]
        rhs[r_] = acc_b
        for c in range(na):
            acc = 0.0
            for j in range(n):
                acc += A[active[r_], j] * PAt[j, c]
            S[r_, c] = acc
    mu = np.linalg.lstsq(S, rhs, _EPS * na)[0]  # NumPy's default rcond = eps · max(M, N)
    mu_max = 0.0
    for c in range(na):
        mu_max = max(mu_max, abs(mu[c]))
    for c in range(na):
        if not mu[c] >= -1e-12 * (1.0 + mu_max):
            return PROJECTED
    polished = x.copy()
    for i in range(n):
        acc = 0.0
        for c in range(na):
            acc += PAt[i, c] * mu[c]
        polished[i] += acc
    if linear_rows_hold(A, b, m, polished, rel_tol):
        for i in range(n):
            out[i] = polished[i]
    return PROJECTED


@njit(cache=True)
def _add_cuts(theta, bodies, A, b, m, threshold, margin):
    """Append to A[m:], b[m:] the cut uᵀ J(θ_b) u ≥ ``margin`` of every eigenvector u of a
    body's J whose eigenvalue is below ``threshold``; returns the new row count."""
    J = np.empty((4, 4))
    for k in range(bodies.shape[0]):
        ix = bodies[k]
        pseudo_inertia_matrix(theta, ix, J)
        if body_has_no_cut(J, threshold):
            continue
        lam, U = np.linalg.eigh(J)
        for e in range(4):
            if not lam[e] < threshold:
                continue
            u0, u1, u2, u3 = U[0, e], U[1, e], U[2, e], U[3, e]
            sq = u0 * u0 + u1 * u1 + u2 * u2
            for j in range(A.shape[1]):
                A[m, j] = 0.0
            # uᵀ J_j u for (m, h, Ixx, Iyy, Izz, Ixy, Ixz, Iyz)
            A[m, ix[0]] = u3 * u3
            A[m, ix[1]] = 2.0 * u0 * u3
            A[m, ix[2]] = 2.0 * u1 * u3
            A[m, ix[3]] = 2.0 * u2 * u3
            A[m, ix[4]] = 0.5 * sq - u0 * u0
            A[m, ix[5]] = 0.5 * sq - u1 * u1
            A[m, ix[6]] = 0.5 * sq - u2 * u2
            A[m, ix[7]] = -2.0 * u0 * u1
            A[m, ix[8]] = -2.0 * u0 * u2
            A[m, ix[9]] = -2.0 * u1 * u2
            b[m] = margin
            m += 1
    return m


@njit(cache=True)
def min_body_eigenvalue(theta, bodies):
    """Smallest eigenvalue of any body's J(θ_b) [kg·m²]."""
    J = np.empty((4, 4))
    low = np.inf
    for k in range(bodies.shape[0]):
        pseudo_inertia_matrix(theta, bodies[k], J)
        low = min(low, np.linalg.eigvalsh(J)[0])
    return low


@njit(cache=True)
def _consistent(theta, A, b, bodies, tol):
    """The NumPy path's ``feasible(θ, tol)``: linear rows to tol (1 + |b|), J ⪰ −tol."""
    if not linear_rows_hold(A, b, A.shape[0], theta, tol):
        return False
    return min_body_eigenvalue(theta, bodies) >= -tol


@njit(cache=True)
def pseudo_inertia_project(x, P, A, b, bodies, interior, margin, tol, max_cuts, out):
    """The projection of ``x`` onto {J(θ_b) ⪰ ε 1, A θ ≥ b} in the metric P⁻¹ into ``out``
    (the NumPy path of ``PseudoInertiaProjection.__call__``: ε = ``margin``, cuts below
    ε − ``tol``, at most ``max_cuts`` rounds, then the segment to ``interior``). Returns
    :data:`UNTOUCHED`, :data:`PROJECTED` or a failure code of :func:`polyhedral_project`."""
    n = x.shape[0]
    for j in range(n):
        out[j] = x[j]
    for j in range(n):
        if not math.isfinite(x[j]):
            return UNTOUCHED  # a diverged loop: the runner reports it at this sample
    m_lin = A.shape[0]
    threshold = margin - tol
    rows = np.zeros((m_lin + 4 * bodies.shape[0] * (max_cuts + 1), n))
    rhs = np.zeros(rows.shape[0])
    for i in range(m_lin):
        rhs[i] = b[i]
        for j in range(n):
            rows[i, j] = A[i, j]
    linear_ok = linear_rows_hold(A, b, m_lin, x, 1e-12)
    m = _add_cuts(x, bodies, rows, rhs, m_lin, threshold, margin)
    if linear_ok and m == m_lin:
        return UNTOUCHED
    theta = x.copy()
    for _ in range(max_cuts):
        code = polyhedral_project(rows, rhs, m, x, P, 1e-12, theta)
        if code < 0:
            return code
        m_before = m
        m = _add_cuts(theta, bodies, rows, rhs, m, threshold, margin)
        if m == m_before:
            break
    if _consistent(theta, A, b, bodies, tol):
        for j in range(n):
            out[j] = theta[j]
        return PROJECTED
    # a small violation left: the feasible point nearest theta on the segment to the interior
    lo, hi = 0.0, 1.0
    trial = np.empty(n)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        for j in range(n):
            trial[j] = theta[j] + mid * (interior[j] - theta[j])
        if _consistent(trial, A, b, bodies, 0.0):
            hi = mid
        else:
            lo = mid
    for j in range(n):
        out[j] = theta[j] + hi * (interior[j] - theta[j])
    return PROJECTED
