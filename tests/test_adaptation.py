"""The robust parameter update (iorac_mj/control/adaptation.py, docs/arm4d.md A12): the
regression filter against its transfer function, the projection against a brute-force QP
solution and the KKT conditions, feasibility at every tick, the exact Lyapunov decrease of
the least-squares step, the bias mechanism on a 1-DOF plant (the study's law drifts under a
band-limited disturbance, the robust law does not), and the Arm4D wiring (identification
residual at θ*, determinism, the default path untouched)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from iorac_mj.control.adaptation import (
    CascadeLowPass,
    ControlTermsIdentification,
    PolyhedralProjection,
    RobustAdaptation,
    RobustAdaptationConfig,
    pivot_inertia_constraints,
)
from iorac_mj.control.iorac import IORACController, IORACGains
from iorac_mj.interfaces import Measurement, ReferenceSample


# ---------------------------------------------------------------------------------------
# filter
# ---------------------------------------------------------------------------------------
def test_low_pass_matches_its_transfer_function():
    dt, fc = 0.004, 1.0
    lp = CascadeLowPass(fc, dt, order=4)
    a = np.exp(-2 * np.pi * fc * dt)
    assert lp.a == pytest.approx(0.975180, abs=5e-7)  # the constant of docs/arm4d.md A12.5
    f = 4.0
    k = np.arange(int(round(20.0 / dt)))
    out = np.array([lp(np.array([np.cos(2 * np.pi * f * kk * dt)]))[0] for kk in k])
    z = np.exp(1j * 2 * np.pi * f * dt)
    H = ((1 - a) / (1 - a / z)) ** 4  # each section x_k = a x_{k-1} + (1 - a) v_k
    tail = k * dt > 10.0
    expected = np.real(H * z ** k[tail])
    np.testing.assert_allclose(out[tail], expected, rtol=0, atol=1e-9 * abs(H))
    # the continuous design |λ/(jω + λ)|⁴ at 4 Hz: the band the disturbance lives in
    assert abs(H) == pytest.approx((1 + (f / fc) ** 2) ** -2, rel=0.01)
    # zero state: the first output is (1 − a)⁴ of the first input, not the input
    lp.reset()
    assert lp(np.array([1.0]))[0] == pytest.approx((1 - a) ** 4, rel=1e-12)


# ---------------------------------------------------------------------------------------
# projection
# ---------------------------------------------------------------------------------------
def brute_force_projection(A, b, x, P):
    """Every active set: the KKT point with all rows satisfied and μ ≥ 0 of least cost."""
    Pinv = np.linalg.inv(P)
    best, best_cost = None, np.inf
    n = A.shape[1]
    for size in range(0, n + 1):
        for rows in itertools.combinations(range(len(b)), size):
            rows = list(rows)
            if rows:
                Aa = A[rows]
                M = Aa @ P @ Aa.T
                if np.linalg.matrix_rank(M) < size:
                    continue
                mu = np.linalg.solve(M, b[rows] - Aa @ x)
                if np.any(mu < -1e-12):
                    continue
                theta = x + P @ Aa.T @ mu
            else:
                theta = x
            if np.any(A @ theta - b < -1e-10):
                continue
            cost = (theta - x) @ Pinv @ (theta - x)
            if cost < best_cost:
                best, best_cost = theta, cost
    return best


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "scipy"])
@pytest.mark.parametrize("seed", range(6))
def test_projection_is_the_exact_qp_solution(seed, compiled):
    rng = np.random.default_rng(seed)
    n, m = 4, 7
    A = rng.normal(size=(m, n))
    b = A @ rng.normal(size=n) - rng.uniform(0.1, 1.0, m)  # a feasible interior point exists
    L = rng.normal(size=(n, n))
    P = L @ L.T + 0.05 * np.eye(n)
    proj = PolyhedralProjection(A, b, compiled=compiled)
    for _ in range(20):
        x = 3.0 * rng.normal(size=n)
        got = proj(x, P)
        want = brute_force_projection(A, b, x, P)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
        assert proj.feasible(got, tol=1e-10)


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "scipy"])
def test_projection_returns_a_feasible_point_untouched_and_takes_a_diagonal_metric(compiled):
    A = np.array([[1.0, 0.0], [0.0, 1.0]])
    b = np.zeros(2)
    proj = PolyhedralProjection(A, b, compiled=compiled)
    x = np.array([0.3, 2.0])
    assert proj(x, np.eye(2)) is x
    # diagonal metric: a box projection moves only the violated coordinate
    np.testing.assert_allclose(proj(np.array([-1.0, 2.0]), np.array([1.0, 5.0])), [0.0, 2.0], atol=1e-14)
    assert proj.active_calls == 1


def test_pivot_set_holds_the_whole_exact_family():
    """The TAWE set constrains the inertia about the pivot: every θ(m) = [m, I_O − m(|p|²1 −
    ppᵀ)] with the same realisable I_O is inside for every m in [0, m_max] (a set on (m, I_f)
    separately would cut this family, docs/tawe.md T19.2)."""
    p = np.array([0.01, 0.08, -0.02])
    A, b = pivot_inertia_constraints(7, p, m_max=2.0, r_gyr=0.15)
    I_O = np.diag([2.0e-3, 0.6e-3, 2.2e-3])  # a realisable inertia about the pivot
    skew = (p @ p) * np.eye(3) - np.outer(p, p)
    for m in np.linspace(0.0, 2.0, 9):
        I_f = I_O - m * skew
        th = np.r_[m, I_f[0, 0], I_f[0, 1], I_f[0, 2], I_f[1, 1], I_f[1, 2], I_f[2, 2]]
        assert np.all(A @ th - b >= -1e-15), m
    # a non-realisable I_O (violates the triangle inequality) is outside for every m
    bad = np.diag([0.1e-3, 0.2e-3, 2.2e-3])
    for m in np.linspace(0.0, 2.0, 9):
        I_f = bad - m * skew
        th = np.r_[m, I_f[0, 0], I_f[0, 1], I_f[0, 2], I_f[1, 1], I_f[1, 2], I_f[2, 2]]
        assert np.any(A @ th - b < 0), m


# ---------------------------------------------------------------------------------------
# a 1-DOF plant: m q̈ + b q̇ + k sin q = u + d, θ = (m, b, k)
# ---------------------------------------------------------------------------------------
TRUE_1DOF = np.array([0.5, 0.3, 2.0])


class OneDofModel:
    """Controller model of the 1-DOF plant: comp = θᵀ [ζ̇, q̇, sin q]."""

    parameter_names = ("m", "b", "k")

    def __init__(self):
        self.theta = np.zeros(3)
        self.q = self.qd = 0.0

    def observe(self, measurement):
        self.q, self.qd = float(measurement.q[0]), float(measurement.qd[0])
        return measurement.q.copy(), measurement.qd.copy()

    def set_parameters(self, theta):
        self.theta = np.asarray(theta, float).copy()

    def control_terms(self, zeta, zeta_dot, xi):
        Phi = np.array([[zeta_dot[0]], [self.qd], [np.sin(self.q)]])
        return Phi.T @ self.theta, Phi, float(self.theta[0] * xi[0] ** 2)

    def input_matrix(self):
        return None


def run_one_dof(adaptation: str, amplitude: float, duration: float = 10.0, seed: int = 0):
    """IO-RAC on the 1-DOF plant (RK4 at 2 ms, control at 4 ms, ZOH), a 0.2–0.4 Hz
    reference and a 4–9 Hz disturbance of the given amplitude [N·m]; returns θ̂ per tick."""
    rng = np.random.default_rng(seed)
    h, dt = 0.002, 0.004
    wr = 2 * np.pi * np.linspace(0.2, 0.4, 5)
    ar = 0.4 * rng.uniform(-1, 1, (2, 5))
    wd = 2 * np.pi * np.linspace(4.0, 9.0, 10)
    ad = amplitude * rng.uniform(-1, 1, (2, 10))
    m, b, k = TRUE_1DOF

    def f(x, u):
        return np.array([x[1], (u - b * x[1] - k * np.sin(x[0])) / m])

    model = OneDofModel()
    gains = IORACGains(K1=4 * np.eye(1), K3=2 * np.eye(1), c1=2.0, gamma_inv=np.full(3, 5.0), dt=dt)
    law = None
    if adaptation == "robust":
        proj = PolyhedralProjection(
            np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0]]), np.array([0.0, -10.0, 0.0])
        )
        law = RobustAdaptation(gains.gamma_inv, dt, ControlTermsIdentification(model), projection=proj)
    ctrl = IORACController(model, gains, adaptation=law)
    x = np.array([ar[1].sum(), ar[0] @ wr])
    n = int(round(duration / dt))
    theta = np.empty((n, 3))
    for i in range(n):
        t = i * dt
        s, c = np.sin(wr * t), np.cos(wr * t)
        ref = ReferenceSample(
            t,
            np.array([ar[0] @ s + ar[1] @ c]),
            np.array([ar[0] @ (wr * c) - ar[1] @ (wr * s)]),
            np.array([-(ar[0] @ (wr**2 * s) + ar[1] @ (wr**2 * c))]),
        )
        u = ctrl.compute(Measurement(t, x[:1].copy(), x[1:].copy()), ref).u[0]
        for j in range(2):
            ts = t + j * h
            ue = u + ad[0] @ np.sin(wd * ts) + ad[1] @ np.cos(wd * ts)
            k1 = f(x, ue)
            k2 = f(x + h / 2 * k1, ue)
            k3 = f(x + h / 2 * k2, ue)
            k4 = f(x + h * k3, ue)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        theta[i] = ctrl.theta
    return theta


def test_study_law_drifts_under_disturbance_and_robust_law_does_not():
    """The mechanism of docs/arm4d.md A12.1 on one joint: ξ and ζ̇ share the fast ε̇, so the
    average of the mass row ζ̇ξ is −K1 E[ε̇²] < 0 and m̂ is pushed *up* (b̂, whose row is q̇ξ ≈
    +E[ε̇²], down). Without the disturbance the study's m̂ stays below m (slow convergence
    from 0), so the overshoot is the disturbance's."""
    study_clean = run_one_dof("study", 0.0)[-1]
    study = run_one_dof("study", 2.0)[-1]
    robust = run_one_dof("robust", 2.0)
    assert study_clean[0] < TRUE_1DOF[0]
    assert study[0] > 2.0 * TRUE_1DOF[0]  # measured 1.40 kg·m² for 0.5
    assert study[1] < 0.7 * TRUE_1DOF[1]
    np.testing.assert_allclose(robust[-1], TRUE_1DOF, rtol=0.02)
    assert np.all(robust[:, :2] >= -1e-12)  # the projection's m ≥ 0, b ≥ 0 at every tick


def test_projection_keeps_every_tick_feasible_when_it_binds():
    """Θ excludes the true parameters (b ≤ 0.2 < 0.3, m + b ≤ 0.6 < 0.8): the projection is
    active on most ticks and every estimate satisfies every row."""
    rng = np.random.default_rng(3)
    A = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0], [-1.0, -1.0, 0.0]])
    b = np.array([0.0, -10.0, 0.0, -0.2, -0.6])
    proj = PolyhedralProjection(A, b)

    class Data:
        def identification_terms(self, theta, qd, acc):
            Y = np.array([[acc[0]], [qd[0]], [np.sin(qd[0])]])
            return np.zeros(1), Y

    law = RobustAdaptation(np.full(3, 5.0), 0.004, Data(), projection=proj)
    theta = law.reset(np.zeros(3))
    qd = np.sin(0.05 * np.arange(2001)) + 0.3 * rng.normal(size=2001)
    for k in range(2000):
        # the exact force over the hold [t_k, t_k+1], trapezoid on the velocity part
        a = (qd[k + 1] - qd[k]) / 0.004
        rest = 0.5 * (TRUE_1DOF[1:] @ [qd[k], np.sin(qd[k])] + TRUE_1DOF[1:] @ [qd[k + 1], np.sin(qd[k + 1])])
        force = np.array([TRUE_1DOF[0] * a + rest])
        theta = law.update(theta, np.zeros((3, 1)), np.zeros(1), qd[k : k + 1], force)
        assert proj.feasible(theta, tol=1e-12), k
    assert proj.active_calls > 500


# ---------------------------------------------------------------------------------------
# Lyapunov decrease of the least-squares step with the exact model (Arm4D)
# ---------------------------------------------------------------------------------------
def test_least_squares_step_decreases_the_parameter_lyapunov_function_exactly(arm4d_model):
    """Data from the Arm4D controller model itself at θ* (no disturbance), α = 0, no
    projection: the prediction error is e_k = W_kᵀ θ̃_k and V_k = θ̃_kᵀ P_k⁻¹ θ̃_k obeys
    V_{k+1} − V_k = −eᵀ S⁻¹ e, S = I/κ + W_kᵀ P_k W_k (docs/arm4d.md A12.3)."""
    from iorac_mj.robots import arm4d

    model = arm4d.build_controller_model(arm4d_model, "link34", "corrected")
    ident = ControlTermsIdentification(model)
    theta_star = arm4d.theta_star("link34")
    gamma_inv = 2.0 * np.array([1, 0.1, 0.1, 0.1, 1, 0.1, 0.1, 0.1, 1, 1, 1, 1, 1, 1])
    dt, n = 0.004, 60
    rng = np.random.default_rng(0)
    t = np.arange(n)[:, None] * dt
    w, phase = rng.uniform(2.0, 8.0, 4), rng.uniform(0, 6, 4)
    q = arm4d.Q_INIT + 0.5 * np.sin(w * t + phase)
    qd = 0.5 * w * np.cos(w * t + phase)

    def terms(k, acc):
        model.observe(Measurement(float(t[k, 0]), q[k], qd[k]))
        model.set_parameters(theta_star)
        c0, Y = ident.identification_terms(theta_star, qd[k], acc)
        return c0 + Y.T @ theta_star

    # the force over the hold ending at tick k by the exact model: M(q_k) a_k + ½(n_k + n_{k−1})
    n_zero = [terms(k, np.zeros(4)) for k in range(n)]
    force = [
        terms(k + 1, (qd[k + 1] - qd[k]) / dt) - 0.5 * n_zero[k + 1] + 0.5 * n_zero[k] for k in range(n - 1)
    ]
    law = RobustAdaptation(gamma_inv, dt, ident, RobustAdaptationConfig(alpha=0.0))
    theta = law.reset(np.zeros(14))
    checked = 0
    for k in range(n - 1):
        model.observe(Measurement(float(t[k, 0]), q[k], qd[k]))
        model.set_parameters(theta)
        P = law.P.copy()
        err = theta - theta_star
        V = err @ np.linalg.solve(P, err)
        new = law.update(theta, np.zeros((14, 4)), np.zeros(4), qd[k], force[k])
        err_new = new - theta_star
        V_new = err_new @ np.linalg.solve(law.P, err_new)
        if k >= 1:
            W, e = law.last_regressor, law.last_prediction_error
            np.testing.assert_allclose(e, W.T @ err, rtol=0, atol=1e-9 * np.abs(W.T @ err).max())
            S = np.eye(4) + W.T @ P @ W
            drop = e @ np.linalg.solve(S, e)
            assert V_new - V == pytest.approx(-drop, rel=1e-6, abs=1e-12 * V)
            assert drop > 0
            checked += 1
        else:
            assert V_new == pytest.approx(V, rel=1e-12)  # no regression on the first tick
        theta = new
    assert checked == n - 2


# ---------------------------------------------------------------------------------------
# the Arm4D studies' wiring
# ---------------------------------------------------------------------------------------
class PredictionErrors:
    """Recorder keeping the robust law's prediction error at every control tick."""

    def __init__(self, law):
        self.law, self.errors = law, []

    def start(self, info):
        self.errors = []

    def record(self, sample):
        if sample.control_tick and self.law.last_prediction_error is not None:
            self.errors.append(self.law.last_prediction_error.copy())

    def finish(self, ok, reason):
        pass


def smooth_reference(duration: float):
    """r = q0 + A (1 − cos ωt): starts at the plant's rest pose with zero rate."""
    from iorac_mj.robots import arm4d
    from iorac_mj.sim import Reference, sample_count
    from iorac_mj.trajectories import sample_times

    t = sample_times(sample_count(duration, arm4d.TIMESTEP), arm4d.TIMESTEP)
    w = 2 * np.pi * np.array([0.5, 0.4, 0.6, 0.45])
    A = np.array([0.3, -0.3, 0.15, 0.3])
    return Reference(
        t,
        arm4d.Q_INIT + A * (1 - np.cos(np.outer(t, w))),
        A * w * np.sin(np.outer(t, w)),
        A * w**2 * np.cos(np.outer(t, w)),
    )


def arm4d_run(config, recorders_for=lambda law: (), reference=None):
    from iorac_mj.robots import arm4d
    from iorac_mj.scenarios import arm4d as S
    from iorac_mj.sim import ArrayRecorder, sample_count, simulate

    ref = reference or S.reference_for(config, sample_count(config.duration, arm4d.TIMESTEP))
    ctrl = S.build_controller(config, config.controllers[0], arm4d.load())
    rec = ArrayRecorder()
    extra = list(recorders_for(ctrl.adaptation))
    simulate(
        arm4d.Arm4DPlant(plant=config.plant),
        ctrl,
        ref,
        control_every=2,
        first_tick=1,
        recorders=[rec, *extra],
        progress=False,
    )
    return rec.result(), ctrl, extra


def test_arm4d_regression_at_theta_star_is_the_equation_residual():
    """No disturbance, θ̂(0) = θ*, a reference starting at rest: the prediction error is the
    discretised equation's residual only and θ̂
    stays at θ* (a wrong force index or sign would pull it away at once)."""
    from iorac_mj.robots import arm4d
    from iorac_mj.scenarios import arm4d as S

    config = S.Arm4DConfig(scenario="link34", duration=3.0, theta0="true", adaptation="robust")
    a, ctrl, (errors,) = arm4d_run(config, lambda law: [PredictionErrors(law)], smooth_reference(3.0))
    e = np.array(errors.errors)
    assert len(e) > 600
    # measured: at most 2.6e-4 of each joint's largest torque (gravity holds j1 at ~120 N·m)
    assert np.all(np.abs(e).max(axis=0) < 1e-3 * np.abs(a["u"]).max(axis=0))
    # measured 0.037 (the masses, 1 % of 3.8 and 4.5 kg; the study's law: 0.07)
    assert np.abs(a["p_hat"] - arm4d.theta_star("link34")).max() < 0.05


def test_arm4d_robust_disturbance_run_is_feasible_at_every_tick_and_deterministic():
    from iorac_mj.scenarios import arm4d as S

    config = S.Arm4DConfig(scenario="disturbance", duration=2.0, controllers=("iorac",), adaptation="robust")
    a, ctrl, _ = arm4d_run(config)
    proj = S.robust_projection("link34")
    slack = a["p_hat"] @ proj.A.T - proj.b
    assert slack.min() >= -1e-10
    again, _, _ = arm4d_run(config)
    for key in ("q", "qd", "u", "p_hat"):
        assert a[key].tobytes() == again[key].tobytes(), key


def test_arm4d_adaptation_option_is_recorded_and_default_logs_are_unchanged():
    from iorac_mj.scenarios import arm4d as S

    study = S.Arm4DConfig(scenario="link4")
    robust = S.Arm4DConfig(scenario="link4", adaptation="robust")
    assert "adaptation" not in S.log_options(study)  # the default run's MCAP keeps its bytes
    assert S.log_options(robust)["adaptation"] == "robust"
    assert S.adaptation_record(study) == {"adaptation": "study"}
    rec = S.adaptation_record(robust)["robust_adaptation"]
    assert rec["cutoff_hz"] == 1.0 and rec["order"] == 4 and rec["kappa"] == 1.0 and rec["alpha"] == 1.0
    assert S.build_controller(study, "iorac", _kin()).adaptation is None
    with pytest.raises(ValueError, match="unknown adaptation"):
        S.Arm4DConfig(scenario="link4", adaptation="fast")
    # the projection ablation: robust only, recorded, no projection in the law
    assert "projection" not in S.log_options(robust) and "uncertain_body" not in S.log_options(robust)
    ablation = S.Arm4DConfig(scenario="link4", adaptation="robust", projection=False)
    assert S.log_options(ablation)["projection"] is False
    assert S.adaptation_record(ablation)["robust_adaptation"]["projection"] == {
        "set": "none (--no-projection)"
    }
    assert S.build_controller(ablation, "iorac", _kin()).adaptation.projection is None
    assert S.build_controller(robust, "iorac", _kin()).adaptation.projection is not None
    with pytest.raises(ValueError, match="--adaptation robust"):
        S.Arm4DConfig(scenario="link4", projection=False)


def test_theta_star_and_theta0_are_inside_the_arm4d_sets():
    from iorac_mj.robots import arm4d
    from iorac_mj.scenarios import arm4d as S

    for case in ("link4", "link34"):
        proj = S.robust_projection(case)
        slack = proj.slack(arm4d.theta_star(case))
        assert slack.min() > 0.015  # docs/arm4d.md A12.4: smallest slack 0.020 kg·m²
        assert proj.feasible(np.zeros(len(slack) and proj.n))


def _kin():
    from iorac_mj.robots import arm4d

    return arm4d.load()
