"""The robust parameter update of IO-RAC (``--adaptation robust``; derivation and stability
argument: docs/arm4d.md A12, TAWE specifics docs/tawe.md T19).

The control torque stays the study's (:mod:`iorac_mj.control.iorac`); only the update of θ̂
changes. Per control tick k (period Δt, torque held until tick k + 1), with θ̂_k the estimate
the tick's torque used, q̇_k the observed control-coordinate rates and f_k = B u_k the
generalized force of the tick:

    tracking term       s_k = Φ(ζ_k, ζ̇_k) ξ_k                      (the study's Φξ)
    regression data     a_k = (q̇_k − q̇_{k−1}) / Δt                 (mean acceleration of the last hold)
                        Y_k = Φ_M(q_k) a_k + ½[Φ(q̇_k, 0)_k + Φ(q̇_{k−1}, 0)_{k−1}]
                        z_k = f_{k−1} − c₀ (built the same way; c₀ the θ-free part)
    filtered data       W_k = H[Y]_k,  y_k = H[z]_k,  H(s) = (λ/(s + λ))⁴ (zero initial state)
    prediction error    e_k = W_kᵀ θ̂_k − y_k                         (= W_kᵀ θ̃_k − H[d]_k)
    tracking step       θ' = θ̂_k − α Δt P_k s_k
    least squares       S = I/κ + W_kᵀ P_k W_k,  K = P_k W_k S⁻¹
                        θ'' = θ' − K e_k,  P_{k+1} = P_k − K W_kᵀ P_k   (P_0 = p0 Γ⁻¹)
    projection          θ̂_{k+1} = argmin_{θ ∈ Θ} (θ − θ'')ᵀ P_{k+1}⁻¹ (θ − θ'')

Entries outside ``identified`` (e.g. the BMFLC amplitudes) keep a gradient law,
θ_r ← (1 − σΔt) θ_r − Δt Γ_r s_r, with an optional per-tick gain (the normalised BMFLC gain of
:mod:`iorac_mj.control.bmflc_robust`) and leakage σ.

The interaction-robust update (``--interaction-robust``, docs/tawe.md T24) is a projected
gradient law on low-pass filtered signals, :class:`FilteredGradientAdaptation`:

    Φ_f = F[Φ],  ξ_f = F[ξ],  F(s) = λ_f/(s + λ_f)         (both factors filtered, zero state)
    θ_I ← Proj_Θ(θ_I − Δt Γ_I Φ_f,I ξ_f)                     (Γ⁻¹ metric, Θ convex)
    θ_r ← (1 − σΔt) θ_r − Δt Γ_r Φ_r ξ                        (other entries: unfiltered)

Pieces: :class:`CascadeLowPass` (H), :class:`PolyhedralProjection` (exact projection onto
{θ : Aθ ≥ b} in the P⁻¹ metric), :class:`PseudoInertiaProjection` (onto rigid bodies in
standard parameters: pseudo-inertia J ⪰ 0, docs/arm4d.md A13.4),
:func:`tetrahedron_constraints` (Arm4D's uncertain bodies),
:func:`pivot_inertia_constraints` (TAWE's hand about the wrist centre),
:class:`RobustAdaptation` (the law, used by :class:`~iorac_mj.control.iorac.IORACController`
through its ``adaptation`` argument).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from iorac_mj.dynamics.consistent import N_STANDARD, pseudo_inertia_basis
from iorac_mj.errors import ConfigError
from iorac_mj.kernels import projection as projection_kernels

__all__ = [
    "ADAPTATIONS",
    "AdaptationLaw",
    "CascadeLowPass",
    "ControlTermsIdentification",
    "FilteredGradientAdaptation",
    "FilteredGradientConfig",
    "IdentificationModel",
    "PolyhedralProjection",
    "PseudoInertiaProjection",
    "RobustAdaptation",
    "RobustAdaptationConfig",
    "TetrahedronBody",
    "first_moment_constraints",
    "pivot_inertia_constraints",
    "tetrahedron_constraints",
]

#: values of the studies' ``--adaptation`` option
ADAPTATIONS = ("study", "robust")


# ---------------------------------------------------------------------------------------
# interfaces
# ---------------------------------------------------------------------------------------
class AdaptationLaw(Protocol):
    """A parameter update replacing IO-RAC's gradient step (``IORACController(adaptation=...)``)."""

    def reset(self, theta0: np.ndarray) -> np.ndarray:
        """Start a run from ``theta0``; return the estimate to start with (e.g. projected)."""

    def update(
        self, theta: np.ndarray, Phi: np.ndarray, xi: np.ndarray, qd: np.ndarray, force: np.ndarray
    ) -> np.ndarray:
        """The new estimate after a tick.

        Args:
            theta: θ̂_k, the estimate the tick's torque used (the model holds it).
            Phi: Φ(ζ_k, ζ̇_k) (n_θ × n_c) of the tick.
            xi: ξ_k (n_c) [rad/s].
            qd: observed control-coordinate rates q̇_k (n_c) [rad/s].
            force: the tick's generalized force B u_k (n_c) [N·m], held until the next tick.
        """


class IdentificationModel(Protocol):
    """The plant part of a controller model as a linear regression, for the robust law."""

    def identification_terms(
        self, theta: np.ndarray, qd: np.ndarray, acc: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """At the observed state, the model's generalized force M(q) a + C(q, q̇) q̇ − Q(q, q̇)
        with q̇ = ``qd``, a = ``acc`` [rad/s²], split as ``c₀ + Yᵀ θ_I``: returns (c₀ (n_c),
        Y (n_I × n_c)) over the identified entries θ_I. ``theta`` is the full estimate the
        model currently holds."""


class ControlTermsIdentification:
    """:class:`IdentificationModel` of an :class:`~iorac_mj.interfaces.AdaptiveModel` whose
    compensation at ζ = q̇ is affine in θ with Φ as its slope (comp(θ) = c₀ + Φᵀθ): then
    c₀ = comp(θ̂) − Φᵀθ̂ exactly. True for the Arm4D chain model with either Ĉ factorisation
    (C(q, q̇) q̇ is unique) and for TAWE with the consistent regressor rotation; *not* when
    the compensation carries non-plant terms (TAWE's BMFLC) or the regressor is rotated
    inconsistently (TAWE's ``regressor_rotation="hand"``, docs/tawe.md T14.5).

    Args:
        model: the controller model (its ``control_terms``).
        identified: indices of θ covered by the regression (default: all).
    """

    def __init__(self, model, identified: np.ndarray | None = None):
        self.model = model
        self.identified = None if identified is None else np.asarray(identified, int)

    def identification_terms(
        self, theta: np.ndarray, qd: np.ndarray, acc: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        force, Y, _ = self.model.control_terms(qd, acc, qd)
        c0 = force - Y.T @ theta
        # copies: a model may hand out the same buffers on every call
        return c0, (Y.copy() if self.identified is None else Y[self.identified])


# ---------------------------------------------------------------------------------------
# regression filter
# ---------------------------------------------------------------------------------------
class CascadeLowPass:
    """``order`` cascaded first-order sections λ/(s + λ), λ = 2π ``cutoff_hz``, each
    discretised exactly for an input held over Δt: x ← a x + (1 − a) v, a = exp(−λΔt).
    The state starts at zero (starting it at the first input would pass that sample's
    disturbance, unfiltered, into every later regression). Applied entry-wise to arrays
    of any shape (the shape of the first input)."""

    def __init__(self, cutoff_hz: float, dt: float, order: int = 4):
        if not (cutoff_hz > 0 and dt > 0 and int(order) >= 1):
            raise ConfigError(
                f"low-pass: need cutoff > 0, dt > 0, order >= 1; got {cutoff_hz}, {dt}, {order}"
            )
        self.a = float(np.exp(-2.0 * np.pi * cutoff_hz * dt))
        self.order = int(order)
        self.x: list[np.ndarray] | None = None

    def reset(self) -> None:
        self.x = None

    def __call__(self, u: np.ndarray) -> np.ndarray:
        """Filter one sample ``u``; returns the last section's output (a fresh array)."""
        u = np.asarray(u, float)
        if self.x is None:
            self.x = [np.zeros_like(u) for _ in range(self.order)]
        a, v = self.a, u
        for xi in self.x:
            xi *= a
            xi += (1.0 - a) * v
            v = xi
        return v.copy()


# ---------------------------------------------------------------------------------------
# projection
# ---------------------------------------------------------------------------------------
def _metric_matrix(metric_inv: np.ndarray) -> np.ndarray:
    """P as a C-contiguous (n, n) float64 array (the compiled kernels' input)."""
    P = np.asarray(metric_inv, float)
    return np.ascontiguousarray(np.diag(P) if P.ndim == 1 else P)


def _raise_for_failure(code: int, x: np.ndarray) -> None:
    """The NumPy/SciPy path's exceptions for a compiled kernel's failure code."""
    if code == projection_kernels.EMPTY_SET:
        raise FloatingPointError(
            f"projection: no point of the constraint set found (|estimate| = {np.abs(x).max():.3g}: "
            "an empty set or a diverged loop)"
        )
    if code == projection_kernels.MAX_ITERATIONS:
        raise RuntimeError("Maximum number of iterations reached.")  # scipy.optimize.nnls's


class PolyhedralProjection:
    """Projection onto Θ = {θ : A θ ≥ b} in the metric (θ − x)ᵀ P⁻¹ (θ − x).

    Returns x itself when it is feasible (the usual tick). Otherwise the exact solution of
    the small QP: written in z = R⁻¹(θ − x) (P = R Rᵀ) it is the least-distance problem
    min |z| s.t. (A R) z ≥ b − A x, solved through its non-negative least-squares dual
    (Lawson and Hanson's LDP algorithm); the active rows it finds are then solved as the
    KKT system θ = x + P A_aᵀ μ, A_a θ = b_a (so active rows hold to rounding), kept when
    feasible with μ ≥ 0. Two implementations of the same steps: a compiled kernel
    (:func:`iorac_mj.kernels.projection.polyhedral_project`, the default) and NumPy with
    ``scipy.optimize.nnls`` (``compiled=False``, the oracle; tests/test_projection_kernels.py
    holds them to the same active sets and results).

    Args:
        A: (m, n) constraint rows; b: (m,) right-hand sides.
        tol: feasibility tolerance of the fast path and of the polished solution.
        compiled: use the compiled kernel (False: the NumPy/SciPy path).
    """

    def __init__(self, A: np.ndarray, b: np.ndarray, tol: float = 1e-12, *, compiled: bool = True):
        self.A = np.ascontiguousarray(np.atleast_2d(np.asarray(A, float)))
        self.b = np.ascontiguousarray(np.asarray(b, float).ravel())
        if self.A.shape[0] != self.b.size:
            raise ConfigError(f"projection: A has {self.A.shape[0]} rows, b {self.b.size} entries")
        self.tol = float(tol)
        self.compiled = bool(compiled)
        self.active_calls = 0  # diagnostics: calls on which a constraint was active

    @property
    def n(self) -> int:
        return self.A.shape[1]

    def slack(self, theta: np.ndarray) -> np.ndarray:
        """A θ − b (non-negative inside Θ)."""
        return self.A @ np.asarray(theta, float) - self.b

    def feasible(self, theta: np.ndarray, tol: float = 1e-9) -> bool:
        return bool(np.all(self.slack(theta) >= -tol))

    def __call__(self, x: np.ndarray, metric_inv: np.ndarray) -> np.ndarray:
        """The projection of ``x``; ``metric_inv`` = P (n × n, symmetric positive definite)
        or its diagonal (n,)."""
        if not self.compiled:
            return self._project_scipy(x, metric_inv)
        x = np.ascontiguousarray(x, dtype=float)
        out = np.empty_like(x)
        code = projection_kernels.polyhedral_project(
            self.A, self.b, self.A.shape[0], x, _metric_matrix(metric_inv), self.tol, out
        )
        if code == projection_kernels.UNTOUCHED:
            return x
        self.active_calls += 1
        if code == projection_kernels.NOT_FINITE:
            return x  # a diverged loop: the runner reports it at this sample
        _raise_for_failure(code, x)
        return out

    def _project_scipy(self, x: np.ndarray, metric_inv: np.ndarray) -> np.ndarray:
        """The NumPy/SciPy path of :meth:`__call__` (the compiled kernel's oracle)."""
        from scipy.optimize import nnls

        x = np.asarray(x, float)
        A, b = self.A, self.b
        scale = self.tol * (1.0 + np.abs(b))
        if np.all(A @ x - b >= -scale):
            return x
        self.active_calls += 1
        P = np.diag(metric_inv) if np.ndim(metric_inv) == 1 else np.asarray(metric_inv, float)
        P = 0.5 * (P + P.T)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(P))):
            return x  # a diverged loop: the runner reports it at this sample
        try:
            R = np.linalg.cholesky(P)
        except np.linalg.LinAlgError:  # rounding left P semidefinite: its PSD square root
            lam, V = np.linalg.eigh(P)
            R = V * np.sqrt(np.clip(lam, 0.0, None))
        G = A @ R
        h = b - A @ x
        n = G.shape[1]
        E = np.vstack((G.T, h[None, :]))
        f = np.zeros(n + 1)
        f[n] = 1.0
        u, _ = nnls(E, f, maxiter=50 * E.shape[1])
        r = E @ u - f
        if abs(r[n]) < 1e-300:  # the LDP's infeasibility certificate
            raise FloatingPointError(
                f"projection: no point of the constraint set found (|estimate| = {np.abs(x).max():.3g}: "
                "an empty set or a diverged loop)"
            )
        z = -r[:n] / r[n]
        theta = x + R @ z
        # polish: the exact KKT solution on the rows the dual found active
        active = np.flatnonzero(u > 0)
        if active.size:
            Aa = A[active]
            PAt = P @ Aa.T
            mu = np.linalg.lstsq(Aa @ PAt, b[active] - Aa @ x, rcond=None)[0]
            polished = x + PAt @ mu
            if np.all(mu >= -1e-12 * (1.0 + np.abs(mu).max())) and np.all(A @ polished - b >= -scale):
                return polished
        return theta


class PseudoInertiaProjection:
    """Projection onto Θ = {θ : J(θ_b) ⪰ ε 1 for every body b, A θ ≥ b} in the metric
    (θ − x)ᵀ P⁻¹ (θ − x), for bodies in standard parameters θ_b = (m, h, I_O)
    (:mod:`iorac_mj.dynamics.consistent`): J(θ_b) = [[½ tr(I_O) 1 − I_O, h], [hᵀ, m]] ⪰ 0
    is the condition that θ_b is the inertia of a mass distribution (docs/arm4d.md A13.4).

    Returns x itself when it is feasible (the usual tick). Otherwise a cutting-plane
    solution: Θ is the intersection of the half-spaces uᵀ J(θ_b) u ≥ ε over unit vectors u
    (each linear in θ), so x is projected (:class:`PolyhedralProjection`) onto the linear
    rows plus the cuts of the eigenvectors u whose eigenvalue of J is below ε at the
    current point, cuts accumulating until no eigenvalue is below ε − ``tol``. Every
    iterate is the exact projection onto an outer approximation of Θ, so the distance only
    grows towards the true projection's. The cuts aim at J ⪰ ε1; the guarantee is J ⪰ 0 up
    to ``tol``: if ``max_cuts`` rounds leave an eigenvalue below −``tol``, the point is moved
    along the segment to ``interior`` (a strictly feasible θ) until J ⪰ 0, so the returned
    estimate is always physically consistent (and within ``tol`` of a fixed point).

    Compiled by default (:func:`iorac_mj.kernels.projection.pseudo_inertia_project`: the
    feasibility test of a body a Cholesky factorisation of J − (ε − tol + δ)1, the
    eigenvalues only where it fails, the QPs by the compiled polyhedral kernel);
    ``compiled=False`` runs the NumPy/SciPy path (the oracle: eigenvalues every call,
    :class:`PolyhedralProjection` with ``compiled=False``).

    Args:
        bodies: per body the 10 positions of (m, hx, hy, hz, Ixx, Iyy, Izz, Ixy, Ixz, Iyz) in θ.
        n: size of θ.
        A, b: extra linear rows A θ ≥ b (e.g. a mass bound and a bounding sphere).
        interior: a strictly feasible θ (the fallback's end point).
        margin: ε [kg·m²] of the eigenvalue condition.
        tol: accepted eigenvalue shortfall below ε [kg·m²].
        max_cuts: rounds of cuts per call.
        compiled: use the compiled kernel (False: the NumPy/SciPy path).
    """

    def __init__(
        self,
        bodies: Sequence[Sequence[int]],
        n: int,
        A: np.ndarray,
        b: np.ndarray,
        interior: np.ndarray,
        *,
        margin: float = 1e-6,
        tol: float = 1e-9,
        max_cuts: int = 30,
        compiled: bool = True,
    ):
        self.bodies = [np.asarray(ix, int) for ix in bodies]
        if any(ix.size != N_STANDARD for ix in self.bodies):
            raise ConfigError("pseudo-inertia projection: each body needs 10 parameter positions")
        self._n = int(n)
        self.A = np.ascontiguousarray(np.atleast_2d(np.asarray(A, float)).reshape(-1, self._n))
        self.b = np.ascontiguousarray(np.asarray(b, float).ravel())
        self.interior = np.ascontiguousarray(np.asarray(interior, float).ravel())
        self.margin, self.tol, self.max_cuts = float(margin), float(tol), int(max_cuts)
        self.compiled = bool(compiled)
        self._body_index = np.array(self.bodies, np.int64).reshape(-1, N_STANDARD)
        self._basis = pseudo_inertia_basis()  # (10, 4, 4)
        if self.min_eigenvalue(self.interior) <= self.margin or not np.all(
            self.A @ self.interior - self.b > 0
        ):
            raise ConfigError("pseudo-inertia projection: the interior point is not strictly feasible")
        self.active_calls = 0  # diagnostics: calls on which a constraint was active

    @property
    def n(self) -> int:
        return self._n

    def pseudo_inertias(self, theta: np.ndarray) -> np.ndarray:
        """(B, 4, 4) J(θ_b) of every body."""
        theta = np.asarray(theta, float)
        return np.array([np.tensordot(theta[ix], self._basis, axes=1) for ix in self.bodies])

    def min_eigenvalue(self, theta: np.ndarray) -> float:
        """Smallest eigenvalue of any body's pseudo-inertia [kg·m²]."""
        return float(min(np.linalg.eigvalsh(J)[0] for J in self.pseudo_inertias(theta)))

    def feasible(self, theta: np.ndarray, tol: float = 1e-9) -> bool:
        theta = np.asarray(theta, float)
        linear_ok = bool(np.all(self.A @ theta - self.b >= -tol * (1.0 + np.abs(self.b))))
        return linear_ok and self.min_eigenvalue(theta) >= -tol

    def _cuts(self, theta: np.ndarray) -> list[np.ndarray]:
        rows = []
        for ix, J in zip(self.bodies, self.pseudo_inertias(theta), strict=True):
            lam, U = np.linalg.eigh(J)
            for k in np.flatnonzero(lam < self.margin - self.tol):
                u = U[:, k]
                row = np.zeros(self._n)
                row[ix] = np.einsum("i,jik,k->j", u, self._basis, u)  # uᵀ J_j u
                rows.append(row)
        return rows

    def __call__(self, x: np.ndarray, metric_inv: np.ndarray) -> np.ndarray:
        """The projection of ``x``; ``metric_inv`` = P (n × n, SPD) or its diagonal (n,)."""
        if not self.compiled:
            return self._project_scipy(x, metric_inv)
        x = np.ascontiguousarray(x, dtype=float)
        out = np.empty_like(x)
        code = projection_kernels.pseudo_inertia_project(
            x,
            _metric_matrix(metric_inv),
            self.A,
            self.b,
            self._body_index,
            self.interior,
            self.margin,
            self.tol,
            self.max_cuts,
            out,
        )
        if code == projection_kernels.UNTOUCHED:
            return x
        self.active_calls += 1
        _raise_for_failure(code, x)
        return out

    def _project_scipy(self, x: np.ndarray, metric_inv: np.ndarray) -> np.ndarray:
        """The NumPy/SciPy path of :meth:`__call__` (the compiled kernel's oracle)."""
        x = np.asarray(x, float)
        if not np.all(np.isfinite(x)):
            return x  # a diverged loop: the runner reports it at this sample
        linear_ok = np.all(self.A @ x - self.b >= -1e-12 * (1.0 + np.abs(self.b)))
        cuts = self._cuts(x)
        if linear_ok and not cuts:
            return x
        self.active_calls += 1
        rows, rhs = [self.A], [self.b]
        theta = x
        for _ in range(self.max_cuts):
            if cuts:
                rows.append(np.array(cuts))
                rhs.append(np.full(len(cuts), self.margin))
            theta = PolyhedralProjection(np.vstack(rows), np.concatenate(rhs), compiled=False)(x, metric_inv)
            cuts = self._cuts(theta)
            if not cuts:
                break
        if self.feasible(theta, self.tol):
            return theta
        # a small violation left: the feasible point nearest theta on the segment to the interior
        lo, hi = 0.0, 1.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if self.feasible(theta + mid * (self.interior - theta), 0.0):
                hi = mid
            else:
                lo = mid
        return theta + hi * (self.interior - theta)


@dataclass(frozen=True)
class TetrahedronBody:
    """An Arm4D-style uncertain body (docs/arm4d.md A5.2) for :func:`tetrahedron_constraints`.

    Attributes:
        idx: positions in θ of (m, Ixx, Iyy, Izz, p1, p2, p3) (p4 = m − p1 − p2 − p3).
        vertices: (4, 3) tetrahedron vertices in the link frame [m].
        m_min, m_max: mass bounds [kg].
        r_com: bound on each component of the weight's first moment per unit mass [m].
        r_gyr: radius of a ball containing the body, bounding tr I ≤ 2 m r_gyr² [m].
    """

    idx: tuple[int, ...]
    vertices: np.ndarray
    m_min: float = 0.0
    m_max: float = 20.0
    r_com: float = 0.5
    r_gyr: float = 0.6


def _row(n: int, entries: Sequence[tuple[int, float]]) -> np.ndarray:
    r = np.zeros(n)
    for k, v in entries:
        r[k] += v
    return r


def tetrahedron_constraints(n_theta: int, bodies: Sequence[TetrahedronBody]) -> tuple[np.ndarray, np.ndarray]:
    """Physical-consistency rows A θ ≥ b of tetrahedron uncertain bodies with a diagonal
    inertia at the frame origin (docs/arm4d.md A12.4), 12 per body:

    * m_min ≤ m ≤ m_max;
    * Iyy + Izz ≥ Ixx and cyclic (the body's kinetic energy is that of a mass m at the
      frame origin plus the tensor I: a body with its centre of mass at the origin, whose
      pseudo-inertia diag(½ tr I − I_ii, m) is PSD iff these hold; they imply I_ii ≥ 0);
    * |h_i| ≤ m r_com for the weight's first moment h = Σ p_j v_j (vertex masses may be
      negative: the true link-3 body has p4 < 0);
    * Ixx + Iyy + Izz ≤ 2 m r_gyr² (tr I = 2 ∫|x|² dm for a body inside radius r_gyr).
    """
    rows, rhs = [], []
    for body in bodies:
        i_m, i_x, i_y, i_z, i1, i2, i3 = body.idx
        V = np.asarray(body.vertices, float)
        rows += [_row(n_theta, [(i_m, 1.0)]), _row(n_theta, [(i_m, -1.0)])]
        rhs += [body.m_min, -body.m_max]
        for a, b_, c in ((i_x, i_y, i_z), (i_y, i_z, i_x), (i_z, i_x, i_y)):
            rows.append(_row(n_theta, [(b_, 1.0), (c, 1.0), (a, -1.0)]))
            rhs.append(0.0)
        for ax in range(3):
            h = [
                (i_m, V[3, ax]),
                (i1, V[0, ax] - V[3, ax]),
                (i2, V[1, ax] - V[3, ax]),
                (i3, V[2, ax] - V[3, ax]),
            ]
            rows.append(_row(n_theta, [(k, -v) for k, v in h] + [(i_m, body.r_com)]))  # m r − h_i ≥ 0
            rows.append(_row(n_theta, h + [(i_m, body.r_com)]))  # m r + h_i ≥ 0
            rhs += [0.0, 0.0]
        rows.append(_row(n_theta, [(i_m, 2.0 * body.r_gyr**2), (i_x, -1.0), (i_y, -1.0), (i_z, -1.0)]))
        rhs.append(0.0)
    return np.array(rows), np.array(rhs)


def pivot_inertia_constraints(
    n_theta: int,
    offset: np.ndarray,
    *,
    mass_index: int = 0,
    inertia_index: Sequence[int] = (1, 2, 3, 4, 5, 6),
    damping_index: Sequence[int] = (),
    m_max: float = 2.0,
    r_gyr: float = 0.15,
    b_max: float = 1.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Rows A θ ≥ b for a body that only rotates about a fixed point O (TAWE's hand about
    the wrist centre, docs/tawe.md T19.2), parameterised as a mass m at a frame origin
    p = ``offset`` from O with the tensor I_f about that origin (entries (Ixx, Ixy, Ixz, Iyy,
    Iyz, Izz) at ``inertia_index``). The dynamics see only I_O = I_f + m(|p|²1 − ppᵀ) (and
    the first moment about O), so consistency is imposed on I_O, which every member of the
    family θ(m) reproducing the plant shares:

    * 0 ≤ m ≤ m_max;
    * uᵀ Σ_O u ≥ 0 for u ∈ {e_i, e_i ± e_j}, Σ_O = ½ tr(I_O) 1 − I_O = Σ(I_f) + m ppᵀ (a
      polyhedral outer approximation of Σ_O ⪰ 0, i.e. I_O realisable; with m free every first
      moment is then realisable);
    * tr I_O ≤ 2 m_max r_gyr²;
    * 0 ≤ b_i ≤ b_max at ``damping_index``.
    """
    p = np.asarray(offset, float)
    ii = list(inertia_index)
    pos = {(0, 0): ii[0], (0, 1): ii[1], (0, 2): ii[2], (1, 1): ii[3], (1, 2): ii[4], (2, 2): ii[5]}

    def at(i: int, j: int) -> int:
        return pos[(min(i, j), max(i, j))]

    rows = [_row(n_theta, [(mass_index, 1.0)]), _row(n_theta, [(mass_index, -1.0)])]
    rhs = [0.0, -m_max]
    eye = np.eye(3)
    us = [eye[i] for i in range(3)]
    us += [eye[i] + s * eye[j] for i in range(3) for j in range(i + 1, 3) for s in (1.0, -1.0)]
    for u in us:
        r = np.zeros(n_theta)
        for k in range(3):  # uᵀ Σ(I_f) u = ½ tr(I_f)|u|² − uᵀ I_f u
            r[at(k, k)] += 0.5 * (u @ u)
        for i in range(3):
            for j in range(3):
                r[at(i, j)] -= u[i] * u[j]
        r[mass_index] += (u @ p) ** 2  # + m (uᵀp)²
        rows.append(r)
        rhs.append(0.0)
    r = np.zeros(n_theta)  # tr I_O = tr I_f + 2 m |p|² ≤ 2 m_max r_gyr²
    r[[at(0, 0), at(1, 1), at(2, 2)]] = -1.0
    r[mass_index] = -2.0 * (p @ p)
    rows.append(r)
    rhs.append(-2.0 * m_max * r_gyr**2)
    for k in damping_index:
        rows += [_row(n_theta, [(k, 1.0)]), _row(n_theta, [(k, -1.0)])]
        rhs += [0.0, -b_max]
    return np.array(rows), np.array(rhs)


def first_moment_constraints(
    n_theta: int,
    vertices: np.ndarray,
    r_com: float,
    *,
    mass_index: int = 0,
    vertex_index: Sequence[int] = (7, 8, 9),
) -> tuple[np.ndarray, np.ndarray]:
    """Rows A θ ≥ b bounding the weight's first moment about the frame origin,
    |h_i| ≤ m r_com per axis, for a body whose weight sits on four tetrahedron vertices
    with masses μ1..μ3 at ``vertex_index`` and μ4 = m − Σμ: h = m v₄ + Σ_j μ_j (v_j − v₄)
    (``vertices`` (4, 3) in the frame [m]); the centre of mass within a box of half-width
    ``r_com`` [m] about the frame origin (6 rows, linear in θ)."""
    V = np.asarray(vertices, float)
    rows, rhs = [], []
    for ax in range(3):
        h = np.zeros(n_theta)
        h[mass_index] = V[3, ax]
        h[list(vertex_index)] = V[:3, ax] - V[3, ax]
        upper = -h.copy()
        upper[mass_index] += r_com  # m r − h_i ≥ 0
        lower = h.copy()
        lower[mass_index] += r_com  # m r + h_i ≥ 0
        rows += [upper, lower]
        rhs += [0.0, 0.0]
    return np.array(rows), np.array(rhs)


# ---------------------------------------------------------------------------------------
# the law
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RobustAdaptationConfig:
    """Constants of the robust update (docs/arm4d.md A12.5). Defaults: the chosen design.

    Attributes:
        cutoff_hz: λ/2π of the regression filter H [Hz].
        order: number of first-order sections of H.
        kappa: weight κ of the prediction error [(N·m)⁻²].
        alpha: weight α of the tracking term (1: composite, 0: prediction error only).
        p0: P_0 = p0 Γ⁻¹ (the study's adaptation gains as the initial covariance).
    """

    cutoff_hz: float = 1.0
    order: int = 4
    kappa: float = 1.0
    alpha: float = 1.0
    p0: float = 1.0

    def as_dict(self) -> dict[str, float]:
        return {
            "cutoff_hz": self.cutoff_hz,
            "order": self.order,
            "kappa": self.kappa,
            "alpha": self.alpha,
            "p0": self.p0,
        }


class RobustAdaptation:
    """The robust update (module docstring), an :class:`AdaptationLaw`.

    Args:
        gamma_inv: diagonal of the study's Γ⁻¹ (n_θ,): P_0 on the identified entries, the
            gradient gains of the others.
        dt: control period Δt [s].
        identification: the model's plant part as a regression (:class:`IdentificationModel`).
        config: constants (:class:`RobustAdaptationConfig`).
        identified: indices of θ under the least squares and the projection (default all).
        projection: Θ on the identified entries (None: no projection).
        rest_gain: per-tick diagonal Γ_r of the other entries (callable with no arguments,
            e.g. the normalised BMFLC gain); default their Γ⁻¹.
        rest_leakage: σ [1/s] of the other entries.
    """

    def __init__(
        self,
        gamma_inv: np.ndarray,
        dt: float,
        identification: IdentificationModel,
        config: RobustAdaptationConfig = RobustAdaptationConfig(),
        *,
        identified: np.ndarray | None = None,
        projection: PolyhedralProjection | None = None,
        rest_gain: Callable[[], np.ndarray] | None = None,
        rest_leakage: float = 0.0,
    ):
        self.gamma_inv = np.asarray(gamma_inv, float).ravel()
        self.dt = float(dt)
        self.identification = identification
        self.config = config
        k = self.gamma_inv.size
        self.idx = np.arange(k) if identified is None else np.asarray(identified, int)
        self.rest = np.setdiff1d(np.arange(k), self.idx)
        if projection is not None and projection.n != self.idx.size:
            raise ConfigError(
                f"projection has {projection.n} columns, {self.idx.size} parameters are identified"
            )
        if not (config.kappa >= 0 and config.alpha >= 0 and config.p0 > 0):
            raise ConfigError(f"robust adaptation: need kappa >= 0, alpha >= 0, p0 > 0, got {config}")
        self.projection = projection
        self.rest_gain = rest_gain
        self.rest_leakage = float(rest_leakage)
        self.updates = 0  # diagnostics: ticks updated
        self._start()

    def _start(self) -> None:
        c = self.config
        self.filter_W = CascadeLowPass(c.cutoff_hz, self.dt, c.order)
        self.filter_y = CascadeLowPass(c.cutoff_hz, self.dt, c.order)
        self.P = c.p0 * np.diag(self.gamma_inv[self.idx])
        self._qd_prev: np.ndarray | None = None
        self._force_prev: np.ndarray | None = None
        self._Y0_prev: np.ndarray | None = None
        self._c0_prev: np.ndarray | None = None
        #: the last prediction error e_k [N·m] and filtered regressor W_k (None before the
        #: first regression; diagnostics)
        self.last_prediction_error: np.ndarray | None = None
        self.last_regressor: np.ndarray | None = None

    def diagnostics(self) -> dict[str, int]:
        """Counts since construction: ``updates`` (ticks) and ``projection_active`` (calls,
        reset included, on which the projection moved the estimate; 0 without one)."""
        active = 0 if self.projection is None else int(self.projection.active_calls)
        return {"updates": self.updates, "projection_active": active}

    def reset(self, theta0: np.ndarray) -> np.ndarray:
        self._start()
        theta = np.asarray(theta0, float).copy()
        if self.projection is not None:
            theta[self.idx] = self.projection(theta[self.idx], self.P)
        return theta

    def update(
        self, theta: np.ndarray, Phi: np.ndarray, xi: np.ndarray, qd: np.ndarray, force: np.ndarray
    ) -> np.ndarray:
        c, dt, idx = self.config, self.dt, self.idx
        self.updates += 1
        th = np.asarray(theta, float).copy()
        s = Phi @ xi
        W = e = None
        if c.kappa:
            c00, Y0 = self.identification.identification_terms(th, qd, np.zeros_like(qd))
            if self._qd_prev is not None:
                acc = (qd - self._qd_prev) / dt
                c0, Y = self.identification.identification_terms(th, qd, acc)
                # M(q_k) a + ½ [n(q_k, q̇_k) + n(q_{k−1}, q̇_{k−1})]: the hold's two ends
                Y = Y - 0.5 * Y0 + 0.5 * self._Y0_prev
                c0 = c0 - 0.5 * c00 + 0.5 * self._c0_prev
                W = self.filter_W(Y)
                y = self.filter_y(self._force_prev - c0)
                e = W.T @ th[idx] - y
                self.last_prediction_error, self.last_regressor = e, W
            self._Y0_prev, self._c0_prev = Y0, c00
        if self.rest.size:
            r = self.rest
            gain = self.gamma_inv[r] if self.rest_gain is None else self.rest_gain()
            th[r] = (1.0 - self.rest_leakage * dt) * th[r] - dt * gain * s[r]
        ti = th[idx]
        P = self.P
        if c.alpha:
            ti = ti - c.alpha * dt * (P @ s[idx])
        if W is not None:
            PW = P @ W
            S = np.eye(W.shape[1]) / c.kappa + W.T @ PW
            K = np.linalg.solve(S, PW.T).T
            ti = ti - K @ e
            P = P - K @ PW.T
            self.P = P = 0.5 * (P + P.T)
        if self.projection is not None:
            ti = self.projection(ti, P)
        th[idx] = ti
        self._qd_prev = np.array(qd, float)
        self._force_prev = np.array(force, float)
        return th


# ---------------------------------------------------------------------------------------
# the interaction-robust law (docs/tawe.md T24)
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FilteredGradientConfig:
    """Constants of :class:`FilteredGradientAdaptation` (docs/tawe.md T24.3). Defaults: the
    chosen design.

    Attributes:
        cutoff_hz: λ_f/2π of the filter F on the regressor and on ξ [Hz]: above the
            reference band (0.2–0.4 Hz), below the strap's closed-loop ringing (≈ 25 Hz);
            2 Hz lagged the weld's tracking and 5 Hz cost its FE axis 1.25× (docs/tawe.md
            T24.3), 10 Hz let a soft strap diverge.
        order: first-order sections of F (1: the design; 2 adds phase lag inside the
            adaptation loop and diverged, docs/tawe.md T24.4).
    """

    cutoff_hz: float = 7.0
    order: int = 1

    def as_dict(self) -> dict[str, float]:
        return {"cutoff_hz": self.cutoff_hz, "order": self.order}


class FilteredGradientAdaptation:
    """The projected gradient law on filtered signals (module docstring), an
    :class:`AdaptationLaw`.

    Per control tick k: Φ_f,k = F[Φ]_k and ξ_f,k = F[ξ]_k (:class:`CascadeLowPass`, state 0
    at the start), θ_I ← Proj_Θ(θ_I − Δt Γ_I Φ_f,I ξ_f) on the ``identified`` entries with
    the projection in the metric (θ − x)ᵀ Γ_I⁻¹ (θ − x); the other entries (e.g. the BMFLC
    amplitudes, whose tremor band lies above F's cutoff) keep an unfiltered step
    θ_r ← (1 − σΔt) θ_r − Δt Γ_r Φ_r ξ (Γ_r their Γ⁻¹ or a per-tick gain, σ a leakage).

    Args:
        gamma_inv: the study's Γ⁻¹ diagonal (n_θ,).
        dt: control period Δt [s].
        config: :class:`FilteredGradientConfig`.
        identified: indices of θ under the filtered, projected law (default all).
        projection: Θ on the identified entries (:class:`PolyhedralProjection` or
            :class:`PseudoInertiaProjection`; None: no projection).
        rest_gain: per-tick diagonal Γ_r of the other entries (callable with no arguments,
            e.g. the normalised BMFLC gain); default their Γ⁻¹.
        rest_leakage: σ [1/s] of the other entries.
    """

    def __init__(
        self,
        gamma_inv: np.ndarray,
        dt: float,
        config: FilteredGradientConfig = FilteredGradientConfig(),
        *,
        identified: np.ndarray | None = None,
        projection: PolyhedralProjection | PseudoInertiaProjection | None = None,
        rest_gain: Callable[[], np.ndarray] | None = None,
        rest_leakage: float = 0.0,
    ):
        self.gamma_inv = np.asarray(gamma_inv, float).ravel()
        self.rest_gain = rest_gain
        self.rest_leakage = float(rest_leakage)
        if not (np.all(np.isfinite(self.gamma_inv)) and np.all(self.gamma_inv > 0)):
            raise ConfigError("filtered gradient: every adaptation gain must be positive")
        self.dt = float(dt)
        self.config = config
        k = self.gamma_inv.size
        self.idx = np.arange(k) if identified is None else np.asarray(identified, int)
        self.rest = np.setdiff1d(np.arange(k), self.idx)
        if projection is not None and projection.n != self.idx.size:
            raise ConfigError(
                f"projection has {projection.n} columns, {self.idx.size} parameters are filtered"
            )
        self.projection = projection
        self.updates = 0
        self._start()

    def _start(self) -> None:
        c = self.config
        self.filter_Phi = CascadeLowPass(c.cutoff_hz, self.dt, c.order)
        self.filter_xi = CascadeLowPass(c.cutoff_hz, self.dt, c.order)

    def diagnostics(self) -> dict[str, int]:
        """``updates`` (ticks) and ``projection_active`` (calls, reset included, on which
        the projection moved the estimate; 0 without one)."""
        active = 0 if self.projection is None else int(self.projection.active_calls)
        return {"updates": self.updates, "projection_active": active}

    def reset(self, theta0: np.ndarray) -> np.ndarray:
        self._start()
        theta = np.asarray(theta0, float).copy()
        if self.projection is not None:
            theta[self.idx] = self.projection(theta[self.idx], self.gamma_inv[self.idx])
        return theta

    def update(
        self, theta: np.ndarray, Phi: np.ndarray, xi: np.ndarray, qd: np.ndarray, force: np.ndarray
    ) -> np.ndarray:
        dt, idx = self.dt, self.idx
        self.updates += 1
        th = np.asarray(theta, float).copy()
        Phi = np.asarray(Phi, float)
        xi = np.asarray(xi, float)
        if self.rest.size:
            r = self.rest
            gain = self.gamma_inv[r] if self.rest_gain is None else self.rest_gain()
            th[r] = (1.0 - self.rest_leakage * dt) * th[r] - dt * gain * (Phi[r] @ xi)
        if not idx.size:
            return th
        Phi_f = self.filter_Phi(Phi[idx])
        xi_f = self.filter_xi(xi)
        g = self.gamma_inv[idx]
        ti = th[idx] - dt * g * (Phi_f @ xi_f)
        if self.projection is not None:
            ti = self.projection(ti, g)
        th[idx] = ti
        return th
