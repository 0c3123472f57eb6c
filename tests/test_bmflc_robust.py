"""The robust BMFLC and the tremor models (docs/tawe.md T19, T20): the resonator-bank
identity (the literal update law's frequency response is K(z)), the sampled-loop margin
against a time-stepped simulation, the normalised gain, the TAWE constraint set on the
inertia about the wrist centre, the tremor generators, ``--tremor`` CSV errors and the
determinism of a robust run."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from iorac_mj.control.adaptation import PolyhedralProjection, RobustAdaptation
from iorac_mj.control.bmflc import BmflcRegressor, bmflc_update, tremor_estimate
from iorac_mj.control.bmflc_robust import (
    ROBUST_FREQUENCIES_HZ,
    ROBUST_LEAKAGE,
    ROBUST_MU,
    AxisLoop,
    NormalisedBankGain,
    bank_response,
    gain_margin,
    spectral_radius,
)
from iorac_mj.errors import UserError
from iorac_mj.scenarios import tawe_wki as tawe_wki_scenario
from iorac_mj.studies import tawe_wki
from iorac_mj.studies.base import run_study, study_main
from iorac_mj.trajectories import random_harmonic
from iorac_mj.tremor import read_tremor_csv, tremor_rms, tremor_torque

DT = 0.004
#: one TAWE axis at q = 0 (docs/tawe.md T20.2): true reduced inertia [kg·m²], IO-RAC feedback gain
M_RUD, G_RUD, K1 = 0.00716, 0.663, 4.0


# ---------------------------------------------------------------------------------------
# the bank
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("f_hz", [2.5, 4.1, 4.5 + 1 / 12, 9.0])
def test_literal_update_law_is_the_resonator_bank(f_hz):
    """Run the project's own BMFLC law (BmflcRegressor + bmflc_update with leakage) on one
    axis with ξ = cos ωt: the torque estimate Φᵀp̂ settles to −Re[K(e^{jωΔt}) e^{jωt}], K the
    closed form of the bank (on and between lines, in and above the band)."""
    gamma3, sigma = 1.7, ROBUST_LEAKAGE
    reg = BmflcRegressor("study", ROBUST_FREQUENCIES_HZ)
    n = int(round(30.0 / DT))
    t = np.arange(n) * DT
    p = np.zeros(reg.n_parameters)
    torque = np.empty(n)
    for k in range(n):
        phi = reg(t[k])
        torque[k] = tremor_estimate(phi, p)[0]
        p = bmflc_update(p, phi, np.array([np.cos(2 * np.pi * f_hz * t[k]), 0.0]), DT, gamma3, leakage=sigma)
    tail = t > 20.0  # transients decay as e^{−σt}: 6e-6 after 20 s
    A = np.column_stack((np.cos(2 * np.pi * f_hz * t[tail]), -np.sin(2 * np.pi * f_hz * t[tail])))
    re, im = np.linalg.lstsq(A, -torque[tail], rcond=None)[0]
    K = bank_response(np.exp(1j * 2 * np.pi * f_hz * DT), ROBUST_FREQUENCIES_HZ, gamma3, sigma, DT)[0]
    assert abs(complex(re, im) - K) < 2e-5 * abs(K)


def test_the_robust_law_updates_the_bank_rows_as_bmflc_update():
    """RobustAdaptation's rows outside the identified set: one tick equals bmflc_update with
    the leakage and the normalised per-row gain."""
    reg = BmflcRegressor("study", ROBUST_FREQUENCIES_HZ)
    nb = reg.n_parameters
    M = np.array([[M_RUD, 1e-4], [1e-4, 0.0064]])
    gain = NormalisedBankGain(lambda: M, reg.n_freq, ROBUST_MU, DT)

    class NoData:
        def identification_terms(self, theta, qd, acc):
            return np.zeros(2), np.zeros((2, 2))

    law = RobustAdaptation(
        np.r_[1.0, 1.0, np.full(nb, 10.0)],
        DT,
        NoData(),
        identified=np.arange(2),
        rest_gain=gain,
        rest_leakage=ROBUST_LEAKAGE,
    )
    rng = np.random.default_rng(1)
    theta = np.r_[0.0, 0.0, rng.normal(size=nb)]
    phi = reg(0.731)
    xi = rng.normal(size=2)
    Phi = np.vstack((np.zeros((2, 2)), phi))
    new = law.update(theta, Phi, xi, np.zeros(2), np.zeros(2))
    expected = bmflc_update(theta[2:], phi, xi, DT, gain(), leakage=ROBUST_LEAKAGE)
    np.testing.assert_allclose(new[2:], expected, rtol=1e-14, atol=1e-15)
    # Γ3 = μ M̂_jj / (N Δt²): 1.72 on RUD, 1.54 on FE for the true inertias (docs/tawe.md T20.3)
    g = gain()
    assert g[0] == pytest.approx(ROBUST_MU * M_RUD / (26 * DT**2)) and g[0] == pytest.approx(1.72, abs=0.01)
    assert np.all(g[: 2 * 26] == g[0]) and g[2 * 26] == pytest.approx(1.54, abs=0.01)


def simulate_axis(loop: AxisLoop, seconds: float = 24.0) -> float:
    """The axis ODE M ε̈ = −F x_k − b_k integrated with RK4 (10 substeps per hold) and the
    literal leaky bank update, from a small initial error; returns the growth of |x| from
    the first to the last 2 s."""
    reg = BmflcRegressor("study", loop.freqs_hz)
    p = np.zeros(reg.n_parameters)
    x = np.array([1e-3, 0.0])
    F = np.array([loop.G * loop.K1, loop.G + loop.M_hat * loop.K1])
    n = int(round(seconds / loop.dt))
    size = np.empty(n)
    h = loop.dt / 10
    for k in range(n):
        phi = reg(k * loop.dt)
        b = tremor_estimate(phi, p)[0]
        force = -(F @ x) + b  # the estimate enters the law with a + sign: b here is −K ξ
        p = bmflc_update(
            p, phi, np.array([loop.K1 * x[0] + x[1], 0.0]), loop.dt, loop.gamma3, leakage=loop.sigma
        )

        def f(s, force=force):
            return np.array([s[1], force / loop.M])

        for _ in range(10):
            k1 = f(x)
            k2 = f(x + h / 2 * k1)
            k3 = f(x + h / 2 * k2)
            k4 = f(x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        size[k] = np.hypot(x[0] * loop.K1, x[1])
    m = int(round(2.0 / loop.dt))
    return float(size[-m:].max() / size[:m].max())


def test_gain_margin_matches_a_time_stepped_simulation():
    """The bisected margin of the robust bank (model: ≈ 3.65, docs/tawe.md T20.3) separates a
    decaying from a growing simulation of the same axis written independently (RK4 on the ODE,
    the project's update law), and the study's bank has almost none (≈ 1.02)."""
    loop = AxisLoop.normalised(M_RUD, M_RUD, G_RUD, K1, DT, ROBUST_FREQUENCIES_HZ, ROBUST_MU, ROBUST_LEAKAGE)
    gm = gain_margin(loop)
    assert 3.0 < gm < 4.5
    assert simulate_axis(loop.scaled(0.9 * gm)) < 0.5
    assert simulate_axis(loop.scaled(1.15 * gm)) > 2.0
    study = AxisLoop(M_RUD, M_RUD, G_RUD, K1, DT, np.linspace(2.0, 7.0, 16), 10.0, 0.0)
    assert 1.0 < gain_margin(study) < 1.1
    assert spectral_radius(study.scaled(1.2)) > 1.0


def test_normalised_margin_hardly_depends_on_the_line_count_and_leakage():
    """μ = Γ3 N Δt² / M̂ sets the loop above the band (the bank is an integrator of gain Γ3 N
    there): at the same μ, 41 lines or another leakage leave the margin within a few %, so
    the design's margin is the μ's, not the grid's (docs/tawe.md T20.2)."""
    base = gain_margin(
        AxisLoop.normalised(M_RUD, M_RUD, G_RUD, K1, DT, ROBUST_FREQUENCIES_HZ, ROBUST_MU, 0.6)
    )
    fine = np.linspace(2.0, 7.0, 41)
    for freqs, sigma in ((fine, 0.6), (ROBUST_FREQUENCIES_HZ, 1.5)):
        loop = AxisLoop.normalised(M_RUD, M_RUD, G_RUD, K1, DT, freqs, ROBUST_MU, sigma)
        assert gain_margin(loop) == pytest.approx(base, rel=0.05)


# ---------------------------------------------------------------------------------------
# TAWE: the constraint set and the identification terms
# ---------------------------------------------------------------------------------------
def test_every_exact_hand_parameterisation_is_inside_the_tawe_set():
    """θ(m) = [m, I_O − m(|p|²1 − ppᵀ), …] reproduces the hand for every m (docs/tawe.md T19.2):
    the set constrains I_O, so the whole family with the true I_O is feasible."""
    from iorac_mj.robots import tawe
    from iorac_mj.scenarios import tawe as tawe_scenario

    proj: PolyhedralProjection = tawe_scenario.robust_projection()
    p = tawe_scenario.wrist_centre_offset()
    hand = tawe.DEFAULT_PARAMETERS.hand
    c_O = p + np.array(hand.com)
    I_O = hand.tensor() + hand.mass * ((c_O @ c_O) * np.eye(3) - np.outer(c_O, c_O))
    skew = (p @ p) * np.eye(3) - np.outer(p, p)
    b_true = np.r_[[tawe.DEFAULT_PARAMETERS.b_hand] * 3, [tawe.DEFAULT_PARAMETERS.b_exo] * 6]
    for m in (0.0, 0.05, hand.mass, 1.0, 2.0):
        I_f = I_O - m * skew
        theta = np.r_[m, I_f[0, 0], I_f[0, 1], I_f[0, 2], I_f[1, 1], I_f[1, 2], I_f[2, 2], 0, 0, 0, b_true]
        assert proj.slack(theta).min() >= 0, m  # m = 0 sits on its bound
    assert proj.feasible(np.zeros(19))


def test_consistent_rotation_makes_the_compensation_affine_in_theta():
    """The robust law needs comp(θ) = c₀ + Φᵀθ at ζ = q̇ (docs/tawe.md T19.1): true with the
    consistent rotation, not with the original's (docs/tawe.md T14.5)."""
    from iorac_mj.interfaces import Measurement
    from iorac_mj.robots import tawe

    rng = np.random.default_rng(2)
    theta = np.r_[0.6, 2e-3, -4e-4, 1e-4, 1.5e-3, 7e-5, 2.5e-3, 0.2, 0.1, 0.15, rng.uniform(0, 0.2, 9)]
    q = np.r_[0.2, -0.15, 0.0, rng.uniform(-0.2, 0.2, 6)]
    qd = rng.normal(0, 0.5, 9)
    acc = rng.normal(0, 2.0, 2)
    errors = {}
    for rotation in ("hand_adjust", "hand"):
        model = tawe.TaweIORACModel(tawe.CONTROLLER_WKI, regressor_rotation=rotation)
        out = []
        for th in (theta, np.zeros(19)):
            model.set_parameters(th)
            _, qd_c = model.observe(Measurement(0.0, q, qd))
            out.append(model.control_terms(qd_c, acc, qd_c))
        (f1, Y, _), (f0, _, _) = out
        errors[rotation] = np.abs(f1 - f0 - Y.T @ theta).max() / np.abs(f1 - f0).max()
    assert errors["hand_adjust"] < 1e-10
    assert errors["hand"] > 1e-4  # measured 7e-4 of the θ-dependent force here


# ---------------------------------------------------------------------------------------
# tremor models
# ---------------------------------------------------------------------------------------
def study_tones(seed: int = 0):
    return tawe_wki_scenario.draw_signals(seed).tremor


def test_tremor_models_carry_the_tones_power_in_their_band():
    from scipy.signal import welch

    tones = study_tones()
    t = np.arange(int(round(120.0 / 0.002))) * 0.002
    rms = tremor_rms(tones)
    np.testing.assert_allclose(np.sqrt(np.mean(tones.evaluate(t) ** 2, axis=0)), rms, rtol=0.01)
    for model, band in (("fm", (2.8, 6.2)), ("narrowband", (3.0, 6.0))):
        x = tremor_torque(model, t, tones, np.random.default_rng([0, 16]), 0.002)
        np.testing.assert_allclose(np.sqrt(np.mean(x**2, axis=0)), rms, rtol=0.03)
        f, psd = welch(x, fs=500.0, nperseg=8192, axis=0)
        inside = (f >= band[0]) & (f <= band[1])
        assert np.all(psd[inside].sum(axis=0) > 0.95 * psd.sum(axis=0)), model
        # off the study's grid: a real spread, not a few lines (the largest bin holds < 10 %)
        assert np.all(psd.max(axis=0) < 0.1 * psd.sum(axis=0)), model
    np.testing.assert_array_equal(
        tremor_torque("tones", t[:100], tones, np.random.default_rng(0), 0.002), tones.evaluate(t[:100])
    )


def test_tremor_models_are_deterministic_in_their_generator():
    tones = random_harmonic(np.random.default_rng(5), 2, 0.2, np.linspace(3.0, 6.0, 7))
    t = np.arange(3000) * 0.002
    for model in ("fm", "narrowband"):
        a = tremor_torque(model, t, tones, np.random.default_rng([3, 16]), 0.002)
        b = tremor_torque(model, t, tones, np.random.default_rng([3, 16]), 0.002)
        c = tremor_torque(model, t, tones, np.random.default_rng([4, 16]), 0.002)
        assert a.tobytes() == b.tobytes()
        assert not np.allclose(a, c)
    with pytest.raises(UserError, match="unknown tremor model"):
        tremor_torque("chirp", t, tones, np.random.default_rng(0), 0.002)


def write_csv(path, header, rows):
    path.write_text(",".join(header) + "\n" + "".join(",".join(str(v) for v in r) + "\n" for r in rows))
    return path


def test_tremor_csv_round_trip_and_column_order(tmp_path):
    f = write_csv(
        tmp_path / "ok.csv", ["w_2", "t", "w_1"], [(0.1 * k, 0.002 * k, -0.2 * k) for k in range(6)]
    )
    w = read_tremor_csv(f, n_samples=5, timestep=0.002)
    np.testing.assert_allclose(w, np.column_stack((-0.2 * np.arange(5), 0.1 * np.arange(5))))


@pytest.mark.parametrize(
    "header, rows, message",
    [
        (["t", "w_1"], [(0.0, 0.1)] * 5, "exactly the columns t, w_1, w_2"),
        (["t", "w_1", "w_2", "w_3"], [(0.0, 0.1, 0.1, 0.1)] * 5, "exactly the columns"),
        (
            ["t", "w_1", "w_2"],
            [(0.002 * k, "nan" if k == 2 else 0.1, 0.0) for k in range(5)],
            "row 4, column 'w_1': value is nan",
        ),
        (
            ["t", "w_1", "w_2"],
            [(0.002 * k, 0.1, 0.0) for k in range(3)],
            "has 3 data rows, the tremor cases need 5",
        ),
        (["t", "w_1", "w_2"], [(0.003 * k, 0.1, 0.0) for k in range(5)], "row 3, column 't'"),
        (["t", "w_1", "w_2"], [(0.002 * k, "x", 0.0) for k in range(5)], "not a number"),
    ],
)
def test_tremor_csv_errors_are_one_line(tmp_path, header, rows, message):
    f = write_csv(tmp_path / "bad.csv", header, rows)
    with pytest.raises(UserError, match=message) as info:
        read_tremor_csv(f, n_samples=5, timestep=0.002)
    assert "\n" not in str(info.value)


SHORT = ["--duration", "0.3", "--identification", "0.3", "--no-progress", "--no-mcap"]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--tremor", "{short}"], "the tremor cases need 151"),
        (["--tremor", "{nan}"], "value is NaN"),
        (["--tremor", "{columns}"], "exactly the columns t, w_1, w_2"),
        (["--tremor", "{short}", "--tremor-model", "fm"], "choose one"),
        (["--bmflc", "robust", "--adaptation", "study"], "--bmflc robust runs on the robust adaptation"),
        (["--tremor-model", "chirp"], "--tremor-model"),
        (["--bmflc-mu", "0.2"], "--bmflc-mu sets the robust bank's gain: it needs --bmflc robust"),
        (["--bmflc", "robust", "--bmflc-mu", "0"], "--bmflc-mu"),
    ],
)
def test_tawe_wki_tremor_options_bad_input_is_one_line_exit_2_and_writes_nothing(
    tmp_path, capsys, args, message
):
    files = {
        "short": write_csv(
            tmp_path / "short.csv", ["t", "w_1", "w_2"], [(0.002 * k, 0.0, 0.0) for k in range(20)]
        ),
        "nan": write_csv(
            tmp_path / "nan.csv", ["t", "w_1", "w_2"], [(0.002 * k, "NaN", 0.0) for k in range(151)]
        ),
        "columns": write_csv(
            tmp_path / "cols.csv", ["t", "w_1", "u_2"], [(0.002 * k, 0.0, 0.0) for k in range(151)]
        ),
    }
    out = tmp_path / "never"
    argv = SHORT + [a.format(**files) for a in args] + ["--out", str(out)]
    try:
        code = study_main(tawe_wki.TaweWkiStudy())(argv)
    except SystemExit as exc:  # argparse errors exit from the parser
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err
    assert not out.exists()


def test_tawe_wki_robust_run_uses_the_csv_tremor_and_is_deterministic(tmp_path):
    """``--bmflc robust`` (robust adaptation underneath) with a CSV tremor: the recorded
    disturbance on the human inputs is the file's, the config records the design, two runs
    give the same bytes, and the frozen-hand baseline of the robust bank runs."""
    n = 151
    t = np.arange(n) * 0.002
    w = np.column_stack((0.05 * np.sin(2 * np.pi * 4.3 * t), 0.04 * np.cos(2 * np.pi * 5.1 * t)))
    csv = write_csv(
        tmp_path / "tremor.csv",
        ["t", "w_1", "w_2"],
        [(repr(float(t[k])), repr(float(w[k, 0])), repr(float(w[k, 1]))) for k in range(n)],
    )
    outs = []
    for name in ("a", "b"):
        out = tmp_path / name
        argv = SHORT + [
            "--cases",
            "tremor_active,tremor_active_frozen",
            "--bmflc",
            "robust",
            "--tremor",
            str(csv),
            "--out",
            str(out),
        ]
        assert run_study(tawe_wki.TaweWkiStudy(), argv) == 0
        outs.append(out)
    a, b = (np.load(o / "tremor_active.npz") for o in outs)
    for key in a.files:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    np.testing.assert_array_equal(a["disturbance"][:, :2], w)
    assert a["p_hat"].shape[1] == 19 + 4 * 26
    metrics = json.loads((outs[0] / "metrics.json").read_text())
    # the frozen-hand baseline adapts the bank alone (Φ's BMFLC rows, the normalised gain): it runs
    frozen = metrics["runs"]["tremor_active_frozen"]
    assert "diverged_at_s" not in frozen and all(np.isfinite(frozen["rms_error"]))
    assert np.load(outs[0] / "tremor_active_frozen.npz")["p_hat"].shape[1] == 4 * 26
    config = metrics["config"]
    assert (
        config["adaptation"] == "robust" and config["bmflc"] == "robust" and config["bmflc_frequencies"] == 26
    )
    assert config["tremor_model"] == "csv" and config["bmflc_robust"]["mu"] == ROBUST_MU


def test_tawe_no_wki_adaptation_option(tmp_path, capsys):
    """``--adaptation robust`` takes the consistent regressor (and refuses the original's);
    the default run's log options carry no new key."""
    import argparse

    from iorac_mj.scenarios import tawe as tawe_scenario
    from iorac_mj.studies import tawe as S

    study = S.TaweStudy()
    parser = argparse.ArgumentParser()
    study.add_options(parser)
    parser.add_argument("--duration", type=float, default=1.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--reference", default=None)
    robust = study.configure(parser.parse_args(["--adaptation", "robust"]))
    assert robust.regressor == "consistent" and tawe_scenario.log_options(robust)["adaptation"] == "robust"
    default = study.configure(parser.parse_args([]))
    assert default.regressor == "original" and "adaptation" not in tawe_scenario.log_options(default)
    assert tawe_scenario.adaptation_record(default) == {"adaptation": "study"}
    out = tmp_path / "never"
    code = study_main(S.TaweStudy())(
        ["--duration", "0.2", "--adaptation", "robust", "--regressor", "original", "--out", str(out)]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2 and "needs the consistent regressor" in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_frozen_hand_model_terms_have_the_bmflc_rows_only():
    """The frozen-hand baseline's θ holds the BMFLC amplitudes alone, so its fused terms must
    hand out their rows only, the same as its separate regressor (the law reads Φ row k for
    θ_k)."""
    from iorac_mj.robots import tawe

    config = tawe_wki_scenario.TaweWkiConfig(identification=0.02)
    signals = tawe_wki_scenario.draw_signals(0)
    plant = tawe.TawePlant()
    snapshot, _ = tawe_wki_scenario.run_identification(config, signals, plant, False)
    observer = tawe_wki_scenario.LoggingObserver(plant.model)
    observer.reset(snapshot)
    bank = BmflcRegressor("study", ROBUST_FREQUENCIES_HZ)
    model = tawe_wki_scenario.FrozenHandModel(observer, bank, "phi", tawe.exact_parameters())
    model.set_parameters(np.linspace(-0.01, 0.01, bank.n_parameters))
    plant.reset()
    _, qd = model.observe(plant.measure(0.0))
    zeta, zeta_dot = qd + 0.1, np.array([0.3, -0.2])
    force, Phi, _ = model.control_terms(zeta, zeta_dot, qd - zeta)
    assert Phi.shape == (len(model.parameter_names), 2) == (bank.n_parameters, 2)
    np.testing.assert_allclose(Phi, model.regressor(zeta, zeta_dot), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(force, model.compensation(zeta, zeta_dot), rtol=1e-12, atol=1e-12)


def test_bmflc_mu_scales_the_bank_gain_and_is_recorded():
    """``--bmflc-mu``: the bank's per-tick gain is μ M̂_jj / (N Δt²) with the given μ, the
    config records it, and the default run's logs do not carry it."""
    base = tawe_wki_scenario.TaweWkiConfig(
        identification=0.02, duration=0.02, bmflc="robust", adaptation="robust"
    )
    double = replace(base, bmflc_mu=2 * ROBUST_MU)
    assert tawe_wki_scenario.robust_design_record(double)["bmflc_robust"]["mu"] == 2 * ROBUST_MU
    assert "bmflc_mu" not in tawe_wki_scenario.log_options(base)
    assert tawe_wki_scenario.log_options(double)["bmflc_mu"] == 2 * ROBUST_MU

    # the law the study builds for a (frozen-hand) bank case uses the configured μ
    from types import SimpleNamespace

    M = np.diag([1.7, 1.5])
    model = SimpleNamespace(bmflc=SimpleNamespace(n_freq=26), mass_matrix=lambda: M)
    g = SimpleNamespace(gamma_inv=np.ones(4 * 26), dt=0.004)
    gains = [tawe_wki_scenario.robust_law(c, model, g, frozen=True).rest_gain() for c in (base, double)]
    np.testing.assert_allclose(gains[1], 2 * gains[0])
    np.testing.assert_allclose(gains[0], NormalisedBankGain(lambda: M, 26, ROBUST_MU, 0.004)())


def test_tawe_no_projection_ablation_is_robust_only_and_recorded():
    from iorac_mj.scenarios import tawe as tawe_study

    with pytest.raises(UserError, match="--adaptation robust"):
        tawe_study.TaweConfig(projection=False)
    ablation = tawe_study.TaweConfig(adaptation="robust", regressor="consistent", projection=False)
    robust = replace(ablation, projection=True)
    assert tawe_study.adaptation_record(ablation)["robust_adaptation"]["projection"] == {
        "set": "none (--no-projection)"
    }
    assert "projection" not in tawe_study.log_options(robust)
    assert tawe_study.log_options(ablation)["projection"] is False
    from iorac_mj.robots import tawe

    law = tawe_study.build_controller(ablation, tawe.load()).inner.adaptation
    assert law.projection is None
    assert tawe_study.build_controller(robust, tawe.load()).inner.adaptation.projection is not None
