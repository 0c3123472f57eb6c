"""The interaction-robust update (``--interaction-robust``, docs/tawe.md T24): the filtered,
projected gradient law against independent computations, its projection invariants, the
rigid-chain compensator rates, a short compliant-strap closed loop that diverges with the
study's law and not with the option, the option's one-line errors, and that the default
stays the study's path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from iorac_mj.control.adaptation import FilteredGradientAdaptation, FilteredGradientConfig
from iorac_mj.errors import ConfigError, SimulationError
from iorac_mj.robots import tawe
from iorac_mj.scenarios import tawe as S
from iorac_mj.sim import ArrayRecorder, sample_count, simulate

DT = 0.004


# ------------------------------------------------------------------------------ the law
def test_constant_signals_match_the_closed_form_and_the_continuous_update():
    """Φ, ξ constant from t = 0: each filter output is (1 − aᵏ) times its input, so
    θ_n = θ_0 − Δt Γ Φξ Σ_{k=1..n} (1 − aᵏ)² exactly, and to O(Δt) the continuous-time
    law θ̇ = −Γ F[Φ] F[ξ] gives θ(t) = θ_0 − Γ Φξ (t − 2(1 − e^{−λt})/λ + (1 − e^{−2λt})/(2λ))."""
    gamma = np.array([1.0, 0.5, 2.0])
    law = FilteredGradientAdaptation(gamma, DT, FilteredGradientConfig(cutoff_hz=2.0))
    Phi = np.array([[0.3, -0.1], [0.2, 0.4], [-0.5, 0.1]])
    xi = np.array([0.7, -0.2])
    theta0 = np.array([0.1, -0.2, 0.3])
    theta = law.reset(theta0)
    n = 500
    for _ in range(n):
        theta = law.update(theta, Phi, xi, np.zeros(2), np.zeros(2))
    a = math.exp(-2 * math.pi * 2.0 * DT)
    k = np.arange(1, n + 1)
    exact = theta0 - DT * gamma * (Phi @ xi) * np.sum((1 - a**k) ** 2)
    np.testing.assert_allclose(theta, exact, rtol=1e-12, atol=1e-15)
    lam, t = 2 * math.pi * 2.0, n * DT
    integral = t - 2 * (1 - math.exp(-lam * t)) / lam + (1 - math.exp(-2 * lam * t)) / (2 * lam)
    continuous = theta0 - gamma * (Phi @ xi) * integral
    assert np.max(np.abs(theta - continuous)) < 2 * DT * np.max(np.abs(gamma * (Phi @ xi)))
    assert law.updates == n


def test_random_signals_match_an_independent_filter():
    """Random Φ_k, ξ_k: the update equals the sum of products of the factors filtered by
    scipy's lfilter with the same exact-hold discretisation; entries outside
    ``identified`` take the unfiltered, leaky step with their own gain."""
    from scipy.signal import lfilter

    rng = np.random.default_rng(3)
    n, n_theta = 300, 5
    Phis = rng.normal(size=(n, n_theta, 2))
    xis = rng.normal(size=(n, 2))
    gamma = rng.uniform(0.5, 2.0, n_theta)
    rest_gain = np.array([3.0, 4.0])
    law = FilteredGradientAdaptation(
        gamma,
        DT,
        FilteredGradientConfig(cutoff_hz=5.0),
        identified=np.arange(3),
        rest_gain=lambda: rest_gain,
        rest_leakage=0.6,
    )
    theta = law.reset(np.zeros(n_theta))
    for Phi, xi in zip(Phis, xis, strict=True):
        theta = law.update(theta, Phi, xi, np.zeros(2), np.zeros(2))
    a = math.exp(-2 * math.pi * 5.0 * DT)
    Phi_f = lfilter([1 - a], [1, -a], Phis[:, :3], axis=0)
    xi_f = lfilter([1 - a], [1, -a], xis, axis=0)
    expected = -DT * gamma[:3] * np.einsum("kij,kj->i", Phi_f, xi_f)
    np.testing.assert_allclose(theta[:3], expected, rtol=1e-10)
    rest = np.zeros(2)
    for Phi, xi in zip(Phis, xis, strict=True):
        rest = (1 - 0.6 * DT) * rest - DT * rest_gain * (Phi[3:] @ xi)
    np.testing.assert_allclose(theta[3:], rest, rtol=1e-12)


def test_projection_keeps_every_estimate_in_the_set_and_never_moves_away_from_it():
    """With TAWE's Θ (:func:`~iorac_mj.studies.tawe.robust_projection`): under large random
    signals every estimate stays in Θ; the projection in the Γ⁻¹ metric never increases the
    Γ⁻¹-distance to a point of Θ (the exact plant parameters, the property that keeps the
    nominal Lyapunov function non-increasing); a step that stays inside is not changed."""
    rng = np.random.default_rng(0)
    gamma = S.GAMMA
    law = S.interaction_robust_law(gamma, DT)
    proj = law.projection
    inside = tawe.exact_parameters()
    assert proj.feasible(inside)
    theta = law.reset(np.zeros(19))
    for _ in range(200):
        Phi, xi = 5.0 * rng.normal(size=(19, 2)), 5.0 * rng.normal(size=2)
        step = theta - DT * gamma * (law.filter_Phi(Phi) @ law.filter_xi(xi))  # as update() does
        law.filter_Phi.reset()
        law.filter_xi.reset()
        projected = proj(step, gamma)
        d_before = (step - inside) @ ((step - inside) / gamma)
        d_after = (projected - inside) @ ((projected - inside) / gamma)
        assert d_after <= d_before * (1 + 1e-9)
        theta = law.update(theta, Phi, xi, np.zeros(2), np.zeros(2))
        assert proj.feasible(theta, tol=1e-9)
    assert law.diagnostics()["projection_active"] > 0
    np.testing.assert_array_equal(proj(inside, gamma), inside)


def test_first_moment_rows_bound_the_centre_of_mass():
    """The rows of :func:`first_moment_constraints` against the first moment summed over the
    four vertex masses (μ4 = m − Σμ): feasible exactly when |h_i| ≤ m r on every axis; the
    plant's hand (its COM ≈ 3 cm from the frame origin) is inside the option's set."""
    from iorac_mj.control.adaptation import first_moment_constraints

    rng = np.random.default_rng(1)
    V = tawe.DEFAULT_PARAMETERS.tetrahedron_vertices()
    A, b = first_moment_constraints(19, V, 0.05)
    for _ in range(200):
        theta = np.zeros(19)
        theta[0] = rng.uniform(0.1, 2.0)
        theta[7:10] = rng.normal(scale=0.5, size=3)
        masses = np.r_[theta[7:10], theta[0] - theta[7:10].sum()]
        h = masses @ V
        assert np.all(A @ theta - b >= 0) == bool(np.all(np.abs(h) <= 0.05 * theta[0]))
    with_com = S.interaction_robust_projection(first_moment=True)
    assert with_com.A.shape[0] == S.interaction_robust_projection().A.shape[0] + 6
    assert with_com.feasible(tawe.exact_parameters()) and with_com.feasible(S.true_parameters())


def test_rigid_chain_rates_are_the_chain_map_of_the_wrist_rates():
    """``rigid_chain_rates``: the compensator's 9 rates are J_c q̇_p; on the study's rigid
    plant in motion they equal the measured rates (the chain closes), so the option
    changes nothing there."""
    plant = tawe.TawePlant()
    plant.reset()
    plant.apply(np.array([0.0, 0.0, 0.3, -0.4]))
    for _ in range(100):
        plant.step()
    measurement = plant.measure(0.2)
    study = tawe.TaweIORACModel(tawe.CONTROLLER_NO_WKI)
    rigid = tawe.TaweIORACModel(tawe.CONTROLLER_NO_WKI, rigid_chain_rates=True)
    study.observe(measurement)
    rigid.observe(measurement)
    np.testing.assert_array_equal(study.qd, measurement.qd)
    np.testing.assert_allclose(rigid.qd, rigid.Jc_study @ measurement.qd[:2], rtol=1e-14)
    assert np.abs(measurement.qd).max() > 0.1
    np.testing.assert_allclose(rigid.qd, measurement.qd, atol=1e-4 * np.abs(measurement.qd).max())


# ----------------------------------------------------------------------- closed loop
def _run(config: S.TaweConfig) -> tuple[float | None, dict[str, np.ndarray]]:
    reference = S.reference_for(config, sample_count(config.duration, tawe.TIMESTEP))
    plant = tawe.TawePlant(attachment=config.attachment)
    controller = S.build_controller(config, tawe.load())
    rec = ArrayRecorder()
    try:
        simulate(plant, controller, reference, control_every=2, recorders=[rec], name="t", progress=False)
    except SimulationError as exc:
        return exc.time, rec.result()
    return None, rec.result()


def test_compliant_strap_diverges_with_the_study_law_and_not_with_the_option():
    """The soft strap of the README's sweep (1000 N/m, about critically damped) misaligned
    by 2 mm and 3°: the study's update diverges within 0.1 s (it did at 0.038 s); the
    interaction-robust update tracks 1 s with the estimates in Θ."""
    att = tawe.Attachment(
        strap="compliant",
        stiffness=(1000.0, 3.3),
        damping=(29.0, 0.016),
        misalignment=(0.002, 0.0, 0.0, 0.0, math.radians(3.0), 0.0),
    )
    diverged, _ = _run(S.TaweConfig(duration=1.0, attachment=att))
    assert diverged is not None and diverged < 0.1
    diverged, arrays = _run(S.TaweConfig(duration=1.0, attachment=att, interaction_robust=True))
    assert diverged is None
    err = arrays["q"][:, :2] - arrays["ref"]
    assert np.all(np.isfinite(err)) and np.abs(err[arrays["t"] > 0.5]).max() < 0.1
    proj = S.interaction_robust_projection()
    assert all(proj.feasible(th, tol=1e-9) for th in arrays["p_hat"][::25])


def test_option_off_is_the_study_path():
    """Off (the default): the study's controller — no update object, measured compensator
    rates — and the logs carry no new key; on: the filtered law and the rigid-chain rates."""
    default = S.TaweConfig(duration=0.1)
    controller = S.build_controller(default, tawe.load())
    assert controller.inner.adaptation is None and not controller.inner.model.rigid_chain_rates
    assert "interaction_robust" not in S.log_options(default)
    assert S.interaction_robust_record(False) == {}
    on = S.TaweConfig(duration=0.1, interaction_robust=True)
    controller = S.build_controller(on, tawe.load())
    assert isinstance(controller.inner.adaptation, FilteredGradientAdaptation)
    assert controller.inner.model.rigid_chain_rates
    assert S.log_options(on)["interaction_robust"] is True
    record = S.interaction_robust_record(True)["interaction_robust_adaptation"]
    assert record["cutoff_hz"] == S.INTERACTION_ROBUST.cutoff_hz
    assert record["projection"] == S.INTERACTION_ROBUST_BOUNDS and record["projection"]["b_max"] == 0.2


# ------------------------------------------------------------------------- surfaces
@pytest.mark.parametrize(
    "argv, message",
    [
        (["--interaction-robust", "--adaptation", "robust"], "drop --adaptation robust"),
        (["--interaction-robust", "--no-adapt"], "--no-adapt"),
    ],
)
def test_no_wki_option_errors_are_one_line(tmp_path, capsys, argv, message):
    from experiments import tawe_no_wki

    out = tmp_path / "never"
    assert tawe_no_wki.main([*argv, "--duration", "0.1", "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and message in err, err
    assert not out.exists()


def test_wki_option_error_and_config(tmp_path, capsys):
    from experiments import tawe_wki
    from iorac_mj.scenarios import tawe_wki as W

    out = tmp_path / "never"
    argv = ["--interaction-robust", "--adaptation", "robust", "--out", str(out), "--no-progress"]
    assert tawe_wki.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "drop --adaptation robust" in err, err
    assert not out.exists()
    assert "interaction_robust" not in W.log_options(W.TaweWkiConfig())
    assert W.log_options(W.TaweWkiConfig(interaction_robust=True))["interaction_robust"] is True


def test_benchmark_and_environment_take_the_option():
    from iorac_mj.bench.tasks import TASKS
    from iorac_mj.envs.tawe import TaweTrack

    task = TASKS["tawe_no_wki"].with_interaction_robust()
    assert not TASKS["tawe_no_wki"].interaction_robust  # a copy
    scenario = task.scenario(0, quick=True)
    built = task.baseline("iorac", scenario)
    assert isinstance(built.controller.inner.adaptation, FilteredGradientAdaptation)
    with pytest.raises(ConfigError, match="TAWE tasks only"):
        TASKS["wam_clean"].with_interaction_robust()
    env_task = TaweTrack(iorac_options={"interaction_robust": True})
    assert isinstance(env_task.make_controller().inner.adaptation, FilteredGradientAdaptation)
    assert TaweTrack().make_controller().inner.adaptation is None
    with pytest.raises(ConfigError, match="unknown option.*gamma.*takes adapt"):
        TaweTrack(iorac_options={"gamma": 2})


def test_benchmark_option_without_a_tawe_task_is_a_one_line_error(tmp_path, capsys):
    from iorac_mj import bench

    out = tmp_path / "bench"
    assert bench.main(["--tasks", "wam_clean", "--interaction-robust", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--interaction-robust" in err and "none selected" in err
    assert not out.exists()
