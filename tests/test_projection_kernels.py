"""The compiled projection of the robust update (iorac_mj/kernels/projection.py) against the
NumPy/SciPy path it replaces (``compiled=False``, docs/arm4d.md A12.2, A13.4): the Cholesky
feasibility test against the eigenvalues, the compiled NNLS against ``scipy.optimize.nnls``,
and both projections on random estimates and on the estimates of a closed-loop run — the
same decisions (which calls move the estimate), the same active rows and the same results
to the tolerances stated per test."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import nnls as scipy_nnls

from iorac_mj.control.adaptation import PolyhedralProjection, PseudoInertiaProjection
from iorac_mj.dynamics.consistent import pseudo_inertia
from iorac_mj.kernels import projection as K
from iorac_mj.robots import arm4d
from iorac_mj.scenarios import arm4d as S
from iorac_mj.scenarios import tawe as T
from iorac_mj.sim import sample_count


def _min_eigenvalues(theta: np.ndarray) -> np.ndarray:
    """Smallest eigenvalue of each body's pseudo-inertia (10 parameters per body) [kg·m²]."""
    return np.array([np.linalg.eigvalsh(pseudo_inertia(b))[0] for b in np.reshape(theta, (-1, 10))])


def _oracle(proj: PseudoInertiaProjection | PolyhedralProjection):
    """The same set through the NumPy/SciPy path."""
    if isinstance(proj, PseudoInertiaProjection):
        return PseudoInertiaProjection(
            proj.bodies, proj.n, proj.A, proj.b, proj.interior, margin=proj.margin, tol=proj.tol,
            max_cuts=proj.max_cuts, compiled=False,
        )  # fmt: skip
    return PolyhedralProjection(proj.A, proj.b, proj.tol, compiled=False)


def _random_metric(rng: np.random.Generator, n: int, k: int) -> np.ndarray:
    """P (the metric's inverse): a diagonal every third draw, else a full SPD matrix."""
    if k % 3 == 0:
        return rng.uniform(0.05, 2.0, n)
    L = rng.normal(size=(n, n))
    return L @ L.T / n + 0.05 * np.eye(n)


# ---------------------------------------------------------------------------------------
# the pieces
# ---------------------------------------------------------------------------------------
def test_cholesky_test_passes_only_bodies_whose_eigenvalues_clear_the_threshold():
    """J = V diag(λ) Vᵀ with λ_min placed at ε − tol + offset, offsets from −1e-9 to +1e-3
    (down to the rounding level): whenever the guarded Cholesky says "no cut", NumPy's
    smallest eigenvalue is ≥ the threshold (so it never skips a cut the eigenvalue test
    makes), and it says so by itself whenever the eigenvalue clears the threshold by more
    than 1e-11 (1 + ‖J‖) — the feasible ticks, where the bodies' eigenvalues are ≥ 1e-3."""
    rng = np.random.default_rng(0)
    threshold = 1e-6 - 1e-9
    offsets = np.array([-1e-9, -1e-12, -1e-14, -1e-16, 0.0, 1e-16, 1e-14, 1e-12, 1e-11, 1e-9, 1e-3])
    decided = 0
    for k in range(3000):
        V = np.linalg.qr(rng.normal(size=(4, 4)))[0]
        lam = rng.uniform(1e-3, 1.0, 4) * 10.0 ** rng.uniform(-2, 1.3)
        lam[0] = threshold + offsets[k % offsets.size]
        J = (V * lam) @ V.T
        J = 0.5 * (J + J.T)
        low = np.linalg.eigvalsh(J)[0]
        passed = K.body_has_no_cut(J, threshold)
        if passed:
            assert low >= threshold, (k, low - threshold)
        if low - threshold > 1e-11 * (1.0 + np.linalg.norm(J)):
            assert passed, (k, low - threshold)
            decided += 1
    assert decided > 450  # the offsets 1e-3 and (for the smaller J) 1e-9
    # a body's J the kernel builds equals the NumPy pseudo-inertia
    theta = rng.normal(size=10)
    J = np.empty((4, 4))
    K.pseudo_inertia_matrix(theta, np.arange(10), J)
    np.testing.assert_allclose(J, pseudo_inertia(theta), rtol=0, atol=1e-15)


@pytest.mark.parametrize("shape", [(21, 6), (21, 21), (8, 20), (5, 3)])
def test_compiled_nnls_solves_what_scipy_nnls_solves(shape):
    """Random problems (full column rank where M ≥ N, where the solution is unique): the same
    support and solution to 1e-10 relative; where M < N only the residual E u − f is unique
    and agrees to 1e-12."""
    rng = np.random.default_rng(sum(shape))
    M, N = shape
    for _ in range(40):
        E = rng.normal(size=(M, N))
        f = rng.normal(size=M)
        want, _ = scipy_nnls(E, f, maxiter=50 * N)
        got = np.empty(N)
        assert K.nnls(E, f, 50 * N, got) == 0
        assert np.all(got >= 0.0)
        scale = 1.0 + np.abs(want).max()
        np.testing.assert_allclose(E @ got - f, E @ want - f, rtol=0, atol=1e-12 * scale)
        if M >= N:
            np.testing.assert_array_equal(got > 0, want > 0)
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-10 * scale)


# ---------------------------------------------------------------------------------------
# the projections against the SciPy path
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["arm4d_link34", "arm4d_link4", "tawe"])
def test_polyhedral_projection_equals_the_scipy_path(name):
    """The study-body (tetrahedron) sets and TAWE's pivot set, 200 random estimates at
    several scales and metrics: the same decisions, the same active rows (slack ≤ 1e-9
    (1 + |b|)) and results equal to 1e-13 relative."""
    if name == "tawe":
        proj, centre = T.robust_projection(), np.zeros(19)
    else:
        case = name.split("_")[1]
        proj, centre = S.robust_projection(case), arm4d.theta_star(case)
    oracle = _oracle(proj)
    rng = np.random.default_rng(7)
    for k in range(200):
        x = centre + rng.normal(size=proj.n) * rng.choice([0.01, 0.1, 1.0, 3.0])
        P = _random_metric(rng, proj.n, k)
        got, want = proj(x, P), oracle(x, P)
        assert (got is x) == (want is x), k
        tight = lambda th: proj.A @ th - proj.b <= 1e-9 * (1.0 + np.abs(proj.b))  # noqa: E731
        np.testing.assert_array_equal(tight(got), tight(want), err_msg=str(k))
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-13 * (1.0 + np.abs(x).max()))
    assert proj.active_calls == oracle.active_calls > 50


def _assert_same_pseudo_inertia_projection(proj, got, want, x, P, label):
    """The agreement of two answers of the cutting-plane projection: both consistent, the
    same bodies and linear rows at the boundary, the costs (θ − x)ᵀP⁻¹(θ − x) within 1e-9
    relative and the points within 1e-6. The points' tolerance is the cutting planes' own:
    an answer is defined only to an eigenvalue shortfall of 1e-9 kg·m², successive cuts are
    nearly parallel, and where the 30 rounds run out the SciPy path itself moves by 2e-10
    for a 1e-15 relative change of x; a point δ from the optimum along the boundary costs
    only O(δ²) more (seen: δ = 2.7e-7, costs equal to 5e-13)."""
    assert (got is x) == (want is x), label
    if got is x:
        return
    for th in (got, want):
        assert _min_eigenvalues(th).min() >= -proj.tol, label
        assert np.all(proj.A @ th - proj.b >= -1e-9), label
    at_boundary = lambda th: np.concatenate(  # noqa: E731
        [_min_eigenvalues(th) < proj.margin + 1e-6, proj.A @ th - proj.b < 1e-7]
    )
    np.testing.assert_array_equal(at_boundary(got), at_boundary(want), err_msg=label)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-6, err_msg=label)
    Pm = np.diag(P) if np.ndim(P) == 1 else P
    cost = lambda th: (th - x) @ np.linalg.solve(Pm, th - x)  # noqa: E731
    assert cost(got) == pytest.approx(cost(want), rel=1e-9, abs=1e-15), label


@pytest.mark.parametrize("case", ["link34", "link4"])
def test_pseudo_inertia_projection_equals_the_scipy_path_on_random_estimates(case):
    """θ* plus noise at two scales, 120 estimates with random metrics: the same decisions and
    counts, feasible estimates returned untouched, the answers equal in the sense of
    :func:`_assert_same_pseudo_inertia_projection`; most (single-round) answers agree to
    1e-12."""
    proj = S.robust_projection(case, "consistent")
    oracle = _oracle(proj)
    theta_star = arm4d.theta_star(case, "consistent")
    rng = np.random.default_rng(11)
    close = 0
    for k in range(120):
        x = theta_star + rng.normal(size=proj.n) * (0.5 * np.abs(theta_star) + 0.05) * (0.02, 0.3, 1.0)[k % 3]
        P = _random_metric(rng, proj.n, k)
        got, want = proj(x, P), oracle(x, P)
        _assert_same_pseudo_inertia_projection(proj, got, want, x, P, str(k))
        close += bool(np.abs(got - want).max() <= 1e-12 * (1.0 + np.abs(x).max()))
    assert proj.active_calls == oracle.active_calls and 40 < proj.active_calls < 120
    assert close > 0.6 * 120


def test_pseudo_inertia_projection_equals_the_scipy_path_on_a_closed_loop_run(monkeypatch):
    """The 2 s link34 run with consistent bodies and the robust update (compiled projection;
    the projection acts on most early ticks): every recorded (x, P) replayed through the
    SciPy path gives the same decision, and the same answer (as above); the compiled replay
    reproduces the run's answers bit for bit."""
    calls = []
    project = PseudoInertiaProjection.__call__

    def recording(self, x, metric_inv):
        before = self.active_calls
        out = project(self, x, metric_inv)
        calls.append(
            (np.array(x, float), np.array(metric_inv, float), out.copy(), self.active_calls > before)
        )
        return out

    monkeypatch.setattr(PseudoInertiaProjection, "__call__", recording)
    config = S.Arm4DConfig(
        scenario="link34", plant="rigid", uncertain_body="consistent", adaptation="robust", duration=2.0
    )
    reference = S.reference_for(config, sample_count(config.duration, arm4d.TIMESTEP))
    res = S.run_one(config, "iorac", reference, progress=False)
    monkeypatch.undo()
    moved = sum(c[3] for c in calls)
    assert len(calls) > res.metrics["robust_adaptation"]["updates"]  # one per tick, and the resets
    assert moved == res.metrics["robust_adaptation"]["projection_active"] > 50
    proj = S.robust_projection("link34", "consistent")
    oracle = _oracle(proj)
    for k, (x, P, out, was_moved) in enumerate(calls):
        got, want = proj(x, P), oracle(x, P)
        np.testing.assert_array_equal(got, out)
        assert (got is not x) == was_moved, k
        _assert_same_pseudo_inertia_projection(proj, got, want, x, P, str(k))
    assert oracle.active_calls == proj.active_calls == moved


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "scipy"])
def test_failures_are_the_same_on_both_paths(compiled):
    """An empty set raises the LDP's FloatingPointError; a non-finite estimate comes back
    as it is (the runner reports the divergence), counted by the polyhedral projection and
    not by the pseudo-inertia one, as before."""
    empty = PolyhedralProjection(np.array([[1.0], [-1.0]]), np.array([1.0, 0.0]), compiled=compiled)
    with pytest.raises(FloatingPointError, match="no point of the constraint set"):
        empty(np.array([3.0]), np.ones(1))
    box = PolyhedralProjection(np.eye(2), np.zeros(2), compiled=compiled)
    x = np.array([np.nan, -1.0])
    assert box(x, np.ones(2)) is x and box.active_calls == 1
    proj = S.robust_projection("link4", "consistent")
    proj.compiled = compiled
    x = np.full(proj.n, np.inf)
    assert proj(x, np.ones(proj.n)) is x and proj.active_calls == 0
