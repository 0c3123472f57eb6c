"""WAM controllers, tuning, EKF and the experiment's input checks."""

from __future__ import annotations

import json

import control
import mujoco
import numpy as np
import pytest
from scipy.optimize import brentq

from iorac_mj.control.common import PIDGains
from iorac_mj.control.computed_torque import STUDY_KD, STUDY_KP, ComputedTorque
from iorac_mj.control.feedforward import FeedforwardPID
from iorac_mj.control.pid import DecentralizedPID
from iorac_mj.control.tuning import JointLinearModel, loop_metrics, pid_transfer_function, pole_placement_pid
from iorac_mj.errors import ConfigError
from iorac_mj.estimation.joint_ekf import STUDY_R, Joint1EKF, JointEKFController
from iorac_mj.robots import wam
from iorac_mj.sim import ArrayRecorder, Measurement, Reference, ReferenceSample, simulate

Q_MID = np.array([0.2, 0.6, -0.3, 1.5, -0.5, 0.4, 0.3])


def test_computed_torque_error_obeys_the_linear_error_equation():
    """Exact model, no noise: e'' + Kd e' + Kp e = 0, compared with its analytic solution."""
    h, duration = 1e-4, 1.0
    e0 = np.array([0.02, -0.03, 0.04, 0.02, -0.05, 0.05, 0.05])
    plant = wam.WamPlant(wam.NOMINAL, q0=Q_MID - e0, timestep=h)
    ctrl = ComputedTorque(wam.load(wam.NOMINAL, timestep=h), STUDY_KP, STUDY_KD, period=h)
    n = int(duration / h) + 1
    t = np.arange(n) * h
    ref = Reference(t, np.tile(Q_MID, (n, 1)), np.zeros((n, 7)), np.zeros((n, 7)))
    rec = ArrayRecorder()
    simulate(plant, ctrl, ref, control_every=1, first_tick=0, recorders=[rec], progress=False)
    e = Q_MID - rec.arrays["q"]
    wn = np.sqrt(STUDY_KP)
    zeta = STUDY_KD / (2 * wn)
    wd = wn * np.sqrt(1 - zeta**2)  # every study pair is underdamped
    tt = rec.arrays["t"][:, None]
    e_ref = e0 * np.exp(-zeta * wn * tt) * (np.cos(wd * tt) + zeta * wn / wd * np.sin(wd * tt))
    # the remaining deviation is the O(h) zero-order hold / integrator error (6e-5 observed)
    assert np.max(np.abs(e - e_ref)) < 2e-4 * np.max(np.abs(e0))
    assert not ctrl.saturation.clipped_ticks.any()


def test_feedforward_torque_is_inverse_dynamics_plus_feedback():
    model = wam.load(wam.NOMINAL)
    gains = PIDGains(
        kp=np.linspace(100, 10, 7), ki=np.linspace(50, 5, 7), kd=np.linspace(20, 1, 7), n_filter=100.0
    )
    period = 0.0025
    ctrl = FeedforwardPID(model, gains, period)
    rng = np.random.default_rng(21)
    q_d, qd_d, qdd_d = Q_MID, rng.normal(0, 0.5, 7), rng.normal(0, 1.0, 7)
    q, qd = Q_MID + rng.normal(0, 0.01, 7), qd_d + rng.normal(0, 0.05, 7)
    ctrl.reset(Measurement(0.0, q, qd))
    # independent ID: M qdd + bias + damping qd (mj_fullM, qfrc_bias) and mj_inverse
    other = wam.load(wam.NOMINAL)
    d = mujoco.MjData(other)
    d.qpos[:], d.qvel[:] = q_d, qd_d
    mujoco.mj_forward(other, d)
    M = np.zeros((7, 7))
    mujoco.mj_fullM(other, d, M)
    tau_id = M @ qdd_d + d.qfrc_bias + other.dof_damping * qd_d
    d.qacc[:] = qdd_d
    mujoco.mj_inverse(other, d)
    np.testing.assert_allclose(d.qfrc_inverse, tau_id, atol=1e-10)
    e, ed = q_d - q, qd_d - qd
    out1 = ctrl.compute(Measurement(0.0, q, qd), ReferenceSample(0.0, q_d, qd_d, qdd_d))
    np.testing.assert_allclose(out1.u, tau_id + gains.kp * e + gains.kd * ed, atol=1e-10)
    np.testing.assert_allclose(out1.u_feedback, gains.kp * e + gains.kd * ed, atol=1e-12)
    out2 = ctrl.compute(Measurement(period, q, qd), ReferenceSample(period, q_d, qd_d, qdd_d))
    np.testing.assert_allclose(
        out2.u, tau_id + gains.kp * e + gains.kd * ed + period * gains.ki * e, atol=1e-10
    )


def test_pid_filtered_derivative_and_anti_windup():
    ts = 1e-3
    gains = PIDGains(kp=0.0, ki=0.0, kd=1.0, n_filter=50.0)
    pid = DecentralizedPID(gains, ts)
    slope = 0.3
    out = []
    for k in range(400):  # error ramp e = -slope t -> kd * D -> -slope (1 - exp(-N t))
        out.append(
            pid.compute(
                Measurement(k * ts, np.array([slope * k * ts]), np.zeros(1)),
                ReferenceSample(k * ts, np.zeros(1), np.zeros(1), np.zeros(1)),
            ).u[0]
        )
    t = np.arange(400) * ts
    np.testing.assert_allclose(out, -slope * (1 - np.exp(-50.0 * t)), atol=0.02 * slope)
    # a constant error beyond what the torque limit can correct: the integral stays bounded
    gains = PIDGains(kp=10.0, ki=100.0, kd=0.0, n_filter=10.0)
    with_aw = DecentralizedPID(gains, ts, torque_limits=np.array([5.0]))
    meas, ref = (
        Measurement(0.0, np.zeros(1), np.zeros(1)),
        ReferenceSample(0.0, np.ones(1), np.zeros(1), np.zeros(1)),
    )
    for _ in range(5000):
        u = with_aw.compute(meas, ref).u
    assert u[0] == 5.0 and with_aw.saturation.clipped_ticks[0] == 5000
    assert abs(with_aw.integral[0]) < 5.0 + 10.0  # unprotected it would be ki * 5 s = 500
    # after the error reverses, output leaves saturation quickly (no wind-up to unwind)
    ref_back = ReferenceSample(0.0, -np.ones(1) * 0.1, np.zeros(1), np.zeros(1))
    outs = [with_aw.compute(meas, ref_back).u[0] for _ in range(100)]
    assert outs[20] < 5.0
    with pytest.raises(ConfigError, match=r"kd\[0\]"):
        DecentralizedPID(PIDGains(1.0, 1.0, -1.0, 10.0), ts)


def test_pole_placement_and_python_control_metrics():
    lin = JointLinearModel(np.array([1.3, 0.15]), np.array([1.2, 0.4]))
    gains = pole_placement_pid(lin, np.array([10.0, 20.0]), n_ratio=10.0)
    s = control.tf("s")
    for j, w in enumerate((10.0, 20.0)):
        C = gains.kp[j] + gains.ki[j] / s + gains.kd[j] * s  # unfiltered PID
        poles = control.poles(control.feedback(C * lin.transfer_function(j), 1))
        np.testing.assert_allclose(np.sort(poles.real), [-w] * 3, rtol=1e-3)
        np.testing.assert_allclose(poles.imag, 0, atol=1e-3 * w)
    rows = loop_metrics(lin, gains, ["a", "b"])
    for j, row in enumerate(rows):  # phase margin by hand at |L(jw)| = 1

        def L(w, j=j):
            C = (
                gains.kp[j]
                + gains.ki[j] / (1j * w)
                + gains.kd[j] * gains.n_filter[j] * 1j * w / (1j * w + gains.n_filter[j])
            )
            return C / (lin.inertia[j] * (1j * w) ** 2 + lin.damping[j] * 1j * w)

        wc = brentq(lambda w: abs(L(w)) - 1.0, 1.0, 1e3)
        pm = 180.0 + np.degrees(np.angle(L(wc)))
        assert row.crossover == pytest.approx(wc, rel=1e-4)
        assert row.phase_margin_deg == pytest.approx(pm, abs=1e-2)
        assert 0 < row.rise_time < row.settling_time and row.overshoot > 0
    tf = pid_transfer_function(1.0, 2.0, 3.0, 40.0)
    assert abs(control.evalfr(tf, 2j) - (1 + 2 / 2j + 3 * 40 * 2j / (2j + 40))) < 1e-12


def test_ekf_filters_the_study_noise():
    """Synthetic joint-1 motion with the study's model; raw noise 0.0226 rad; the filtered
    angle's RMS error is at least 4x smaller than the raw measurement's."""
    dt, m11, n = 0.0005, 1.25, 12000
    rng = np.random.default_rng(22)
    t = np.arange(n) * dt
    u = 2.0 * np.sin(2 * np.pi * 0.5 * t)
    x = np.zeros((n, 2))
    for k in range(n - 1):
        x[k + 1] = [x[k, 0] + x[k, 1] * dt, x[k, 1] + u[k] / m11 * dt]
    z = x[:, 0] + rng.normal(0.0, 0.0226, n)
    ekf = Joint1EKF(dt, m11)
    assert ekf.R[0, 0] == STUDY_R
    ekf.reset(z[0])
    est = np.array([ekf.estimate] + [ekf.step(u[k - 1], z[k]) for k in range(1, n)])
    tail = t > 0.5
    rms_raw = np.sqrt(np.mean((z - x[:, 0])[tail] ** 2))
    rms_ekf = np.sqrt(np.mean((est[tail, 0] - x[tail, 0]) ** 2))
    assert rms_ekf < rms_raw / 4.0
    with pytest.raises(ConfigError, match="measurement_var"):
        Joint1EKF(dt, m11, measurement_var=-1.0)


def test_ekf_wrapper_needs_the_observe_callback():
    model = wam.load(wam.NOMINAL)
    inner = ComputedTorque(model, period=0.0025)
    wrapper = JointEKFController(inner, Joint1EKF(0.0005, 1.25))
    meas = Measurement(0.0, Q_MID.copy(), np.zeros(7))
    wrapper.reset(meas)
    with pytest.raises(ConfigError, match="observe"):
        wrapper.compute(meas, ReferenceSample(0.0, Q_MID, np.zeros(7), np.zeros(7)))
    wrapper.observe(meas)
    out = wrapper.compute(meas, ReferenceSample(0.0, Q_MID, np.zeros(7), np.zeros(7)))
    assert out.extras["ekf_angle"] == pytest.approx(Q_MID[0], abs=1e-12)


def test_plant_noise_saturation_and_bad_noise():
    with pytest.raises(ConfigError, match="noise_std"):
        wam.WamPlant(noise_std=-0.1, rng=np.random.default_rng(0))
    with pytest.raises(ConfigError, match="Generator"):
        wam.WamPlant(noise_std=0.02)
    plant = wam.WamPlant(q0=Q_MID, noise_std=0.0226, rng=np.random.default_rng(5))
    plant.reset()
    q1 = np.array([plant.measure(0.0).q for _ in range(4000)])
    assert np.std(q1[:, 0] - Q_MID[0]) == pytest.approx(0.0226, rel=0.05)
    np.testing.assert_array_equal(q1[:, 1:], np.tile(Q_MID[1:], (4000, 1)))
    plant.apply(np.array([100.0, 0, 0, 0, 0, 0, -2.0]))
    np.testing.assert_allclose(plant.data.ctrl[[0, 6]], [62.6, -1.36])
    assert plant.saturation.clipped_steps.tolist() == [1, 0, 0, 0, 0, 0, 1]


def _run_cli(argv, capsys):
    from iorac_mj.studies.base import study_main
    from iorac_mj.studies.wam import WamStudy

    code = study_main(WamStudy())(argv)
    return code, capsys.readouterr()


def test_cli_rejects_bad_noise_and_controllers(tmp_path, capsys):
    out = tmp_path / "x"
    code, cap = _run_cli(["--noise-std", "-1", "--out", str(out)], capsys)
    assert code == 2 and cap.err.count("\n") == 1 and "noise-std" in cap.err and not out.exists()
    code, cap = _run_cli(["--controllers", "lqr", "--out", str(out)], capsys)
    assert code == 2 and "unknown controller 'lqr'" in cap.err and not out.exists()


def test_cli_short_run_writes_the_cases(tmp_path, capsys):
    out = tmp_path / "run"
    code, cap = _run_cli(
        [
            "--duration",
            "1",
            "--no-mcap",
            "--no-figures",
            "--no-progress",
            "--controllers",
            "feedforward,computed_torque",
            "--out",
            str(out),
        ],
        capsys,
    )
    assert code == 0, cap.err
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["cases"]) == {
        "feedforward/clean",
        "feedforward/noisy",
        "computed_torque/clean",
        "computed_torque/noisy",
    }
    for case in metrics["cases"].values():
        assert len(case["JAE"]) == 7 and case["TAE"] == pytest.approx(sum(case["JAE"]))
        assert np.isfinite(case["TAE"])
    data = np.load(out / "computed_torque_noisy.npz")
    ref, q = data["ref"], data["q"]
    np.testing.assert_allclose(
        np.mean(np.abs(ref - q), axis=0), metrics["cases"]["computed_torque/noisy"]["JAE"], rtol=1e-12
    )
    assert "ekf_angle" in data.files and (out / "pid_tuning.csv").exists()
    # same seed -> byte-identical arrays (noise drawn from the seeded Generator only)
    out2 = tmp_path / "run2"
    code, cap = _run_cli(
        [
            "--duration",
            "1",
            "--no-mcap",
            "--no-figures",
            "--no-progress",
            "--controllers",
            "computed_torque",
            "--settings",
            "noisy",
            "--out",
            str(out2),
        ],
        capsys,
    )
    assert code == 0, cap.err
    assert (out2 / "computed_torque_noisy.npz").read_bytes() == (
        out / "computed_torque_noisy.npz"
    ).read_bytes()


# ---------------------------------------------------------------------------------------
# EKF covariance choice, q1 independence, libbarrett gains (WAM)
# ---------------------------------------------------------------------------------------
def test_ekf_measurement_covariance_default_matches_the_noise_and_study_option():
    from dataclasses import replace

    from iorac_mj.scenarios.wam import WamConfig, make_controller, tune

    cfg = WamConfig()
    assert cfg.ekf_r == "matched"
    assert cfg.ekf_measurement_var == pytest.approx(0.0226**2, rel=1e-15)  # 5.1e-4 rad^2
    study = replace(cfg, ekf_r="study")  # derived again, not copied
    assert study.ekf_measurement_var == STUDY_R == 5.3e-5
    assert replace(cfg, noise_std=0.01).ekf_measurement_var == pytest.approx(1e-4, rel=1e-12)
    assert 9.6 < cfg.ekf_measurement_var / STUDY_R < 9.7  # the study's R: 10x below its noise
    tuning = tune(cfg)
    for c, r in ((cfg, 0.0226**2), (study, 5.3e-5), (replace(cfg, ekf_process_cov=(0.0, 1e-6)), 0.0226**2)):
        ekf = make_controller("computed_torque", c, tuning).ekf
        assert ekf.R[0, 0] == pytest.approx(r, rel=1e-15)
        np.testing.assert_array_equal(ekf.Q, np.diag(c.ekf_process_cov))


@pytest.mark.parametrize("params", ["NOMINAL", "TEST"])
def test_mass_matrix_gravity_and_bias_do_not_depend_on_q1(params, rel_err):
    """J1 is vertical: turning the whole arm about it changes neither M nor the bias (velocity
    products and gravity). The same check on q2 must see a change (the test can fail)."""
    model = wam.load(getattr(wam, params))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(16)

    def terms(q, qd):
        data.qpos[:], data.qvel[:] = q, qd
        mujoco.mj_forward(model, data)
        M = np.zeros((7, 7))
        mujoco.mj_fullM(model, data, M)
        bias = np.zeros(7)
        mujoco.mj_rne(model, data, 0, bias)
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        return M, bias, data.qfrc_bias.copy()  # qfrc_bias at rest = gravity

    # the arm stretched horizontally: the largest holding torque (about 28 N m at J2, W12)
    g_scale = np.max(np.abs(terms(np.array([0.0, np.pi / 2, 0, 0, 0, 0, 0]), np.zeros(7))[2]))
    assert 25.0 < g_scale < 32.0
    for _ in range(20):
        q = rng.uniform(wam.JOINT_LOWER, wam.JOINT_UPPER)
        qd = rng.normal(0.0, 1.0, 7)
        ref = terms(q, qd)
        for q1 in rng.uniform(wam.JOINT_LOWER[0], wam.JOINT_UPPER[0], 3):
            M, bias, gravity = terms(np.r_[q1, q[1:]], qd)
            assert rel_err(M, ref[0]) < 1e-14
            # gravity and bias are sums of link moments that cancel near upright poses: their
            # rounding is relative to the arm's largest gravity torque (or the bias, if larger)
            assert rel_err(gravity, ref[2], scale=g_scale) < 1e-14
            assert rel_err(bias, ref[1], scale=max(g_scale, np.max(np.abs(ref[1])))) < 1e-14
        moved = terms(np.r_[q[0], q[1] + 0.3, q[2:]], qd)
        assert rel_err(moved[0], ref[0]) > 1e-3 and rel_err(moved[2], ref[2]) > 1e-3


# libbarrett config/wam7w.conf, joint_position_control (transcribed independently of the code)
LIBBARRETT_WAM7W = {
    "kp": [900, 2500, 600, 500, 50, 50, 8],
    "ki": [2.5, 5, 2, 0.5, 0.5, 0.5, 0.1],
    "kd": [10, 20, 5, 2, 0.5, 0.5, 0.05],
}


def test_libbarrett_gains_equal_the_documented_numbers_and_reach_the_controllers():
    import re
    from pathlib import Path

    from iorac_mj.scenarios.wam import WamConfig, make_controller, tune

    doc = (Path(__file__).resolve().parents[1] / "docs" / "wam.md").read_text()
    documented = {}
    for name in ("kp", "ki", "kd"):
        row = re.search(rf"^\| {name} \[[^]]*\] \|(.*)\|\s*$", doc, re.M)
        assert row, f"docs/wam.md W9 has no {name} row"
        documented[name] = [float(v) for v in row.group(1).split("|")]
    lb, project = tune(WamConfig(gains="libbarrett")), tune(WamConfig())
    for name, values in LIBBARRETT_WAM7W.items():
        assert documented[name] == values
        np.testing.assert_array_equal(getattr(lb.pid, name), values)
        np.testing.assert_array_equal(getattr(lb.feedforward, name), values)
        assert not np.allclose(getattr(project.pid, name), values)
    cfg = WamConfig(gains="libbarrett")
    pid = make_controller("decentralized", cfg, lb)
    ff = make_controller("feedforward", cfg, lb)
    for ctrl in (pid, ff):
        np.testing.assert_array_equal(ctrl.gains.kp, LIBBARRETT_WAM7W["kp"])
        np.testing.assert_array_equal(ctrl.gains.kd, LIBBARRETT_WAM7W["kd"])
        np.testing.assert_array_equal(ctrl.gains.ki, LIBBARRETT_WAM7W["ki"])
    # the derivative is practically libbarrett's raw difference: filter coefficient < 0.01
    assert np.all(1.0 / (1.0 + pid.gains.n_filter * pid.period) < 0.01)
    # computed torque keeps its own gains (--ct-gains) with either set
    for name in ("ct_kp", "ct_kd", "ct_ki"):
        np.testing.assert_array_equal(getattr(lb, name), getattr(project, name))
    # the loop metrics describe the gains in use
    assert [m.kp for m in lb.metrics_pid] == LIBBARRETT_WAM7W["kp"]


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--gains", "ideal"], "--gains"),
        (["--ekf-r", "sigma"], "--ekf-r"),
        (["--ekf-q22", "-1"], "--ekf-q22"),
        (["--ekf-q22", "nan"], "--ekf-q22"),
        (["--ekf-q22", "0"], "--ekf-q22"),
    ],
)
def test_cli_rejects_bad_gain_and_ekf_options(argv, needle, tmp_path, capsys):
    out = tmp_path / "x"
    code, cap = _run_cli([*argv, "--out", str(out)], capsys)
    assert code == 2 and cap.err.count("\n") == 1 and needle in cap.err and not out.exists()


def test_cli_options_are_recorded_deterministic_and_change_the_run(tmp_path, capsys):
    common = ["--duration", "0.5", "--no-mcap", "--no-figures", "--no-progress", "--settings", "noisy"]
    runs = {}
    for tag, extra in (
        ("lb_study", ["--gains", "libbarrett", "--ekf-r", "study", "--ekf-q22", "1e-6"]),
        ("lb_study_again", ["--gains", "libbarrett", "--ekf-r", "study", "--ekf-q22", "1e-6"]),
        ("default", []),
    ):
        out = tmp_path / tag
        code, cap = _run_cli(
            [*common, "--controllers", "decentralized,computed_torque", "--out", str(out), *extra], capsys
        )
        assert code == 0, cap.err
        runs[tag] = out
    metrics = json.loads((runs["lb_study"] / "metrics.json").read_text())
    config = metrics["config"]
    assert (config["gains"], config["ekf_r"]) == ("libbarrett", "study")
    assert config["ekf_measurement_var"] == 5.3e-5 and config["ekf_process_cov"] == [0.0, 1e-6]
    assert metrics["gains"]["decentralized"]["kp"] == LIBBARRETT_WAM7W["kp"]
    assert "study_TAE" in metrics and "not comparable" in metrics["study_TAE_note"]
    default = json.loads((runs["default"] / "metrics.json").read_text())
    assert (default["config"]["gains"], default["config"]["ekf_r"]) == ("project", "matched")
    assert default["config"]["ekf_measurement_var"] == pytest.approx(0.0226**2, rel=1e-15)
    for name in ("decentralized_noisy.npz", "computed_torque_noisy.npz"):
        first = (runs["lb_study"] / name).read_bytes()
        assert first == (runs["lb_study_again"] / name).read_bytes()  # same options: same bytes
        assert first != (runs["default"] / name).read_bytes()  # other gains / other EKF: other run
    for tag in runs:
        case = json.loads((runs[tag] / "metrics.json").read_text())["cases"]["computed_torque/noisy"]
        u = np.load(runs[tag] / "computed_torque_noisy.npz")["u"]
        np.testing.assert_array_equal(case["peak_abs_torque"], np.max(np.abs(u), axis=0))
