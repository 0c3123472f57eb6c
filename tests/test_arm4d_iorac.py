"""IO-RAC on the Arm4D plant: closed-loop identities on short horizons, the gains'
stability checks, determinism, the CSV path and bad input of the experiments."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from iorac_mj.control.iorac import IORACController, IORACGains, SeparateTerms
from iorac_mj.errors import ConfigError
from iorac_mj.robots import arm4d as T
from iorac_mj.robots.arm4d import params as P
from iorac_mj.scenarios import arm4d as S
from iorac_mj.sim import ArrayRecorder, Reference, sample_count, simulate
from iorac_mj.trajectories import read_reference_csv, sample_times, write_reference_csv

ROOT = Path(__file__).resolve().parents[1]
H = P.TIMESTEP


@pytest.fixture(scope="module")
def arm4d():
    from iorac_mj.robots import arm4d

    return arm4d


def smooth_reference(duration: float, amplitude=0.3, freq=0.5) -> Reference:
    """r = q0 + A (1 − cos ωt): starts at q0 with zero rate."""
    t = sample_times(sample_count(duration, H), H)
    w = 2 * np.pi * freq * np.array([1.0, 0.8, 1.2, 0.9])
    A = amplitude * np.array([1.0, -1.0, 0.5, 1.0])
    r = P.Q_INIT + A * (1 - np.cos(np.outer(t, w)))
    rd = A * w * np.sin(np.outer(t, w))
    rdd = A * w**2 * np.cos(np.outer(t, w))
    return Reference(t, r, rd, rdd)


def closed_loop(arm4d, config: S.Arm4DConfig, reference: Reference, theta0=None):
    plant = arm4d.Arm4DPlant(plant=config.plant)
    ctrl = S.build_controller(config, "iorac", arm4d.load())
    if theta0 is not None:
        ctrl.theta0 = np.array(theta0, float)
    rec = ArrayRecorder(extras=("xi", "tracking_error"))
    simulate(plant, ctrl, reference, control_every=2, first_tick=0, recorders=[rec], progress=False)
    return rec.result(), ctrl


def true_quantities(arm4d, a, config, K1):
    """ξ, ε and ½ξᵀMξ from the recorded plant states with the *true* model."""
    dyn = T.plant_dynamics(arm4d.load(), plant=config.plant)
    eps = a["q"] - a["ref"]
    xi = (a["qd"] - a["ref_d"]) + eps @ K1.T
    kin = np.empty(len(eps))
    for k in range(len(eps)):
        dyn.update(a["q"][k], a["qd"][k])
        kin[k] = 0.5 * xi[k] @ dyn.mass_matrix() @ xi[k]
    return eps, xi, kin


def test_exact_model_lyapunov_identity(arm4d):
    """θ̂ = θ* frozen: ε̇ = −K1 ε + ξ and d(½ξᵀMξ)/dt = −ξᵀ G ξ (consistent factorisation,
    corrected fidelity). ZOH at 250 Hz and RK4 make the balance hold to ~1 %."""
    config = S.Arm4DConfig(scenario="link34", duration=3.0, fidelity="corrected", adapt=False, theta0="true")
    ref = S.reference_for(config, sample_count(3.0, H))  # r(0) != q0: a real transient
    a, ctrl = closed_loop(arm4d, config, ref)
    K1 = ctrl.gains.K1
    G = ctrl.feedback_gain()
    eps, xi, V = true_quantities(arm4d, a, config, K1)
    t = a["t"]
    # kinematic identity: central difference of ε against −K1 ε + ξ
    eps_dot = np.gradient(eps, t, axis=0)
    resid = eps_dot[1:-1] - (-(eps @ K1.T) + xi)[1:-1]
    assert np.abs(resid).max() < 1e-3 * max(1.0, np.abs(eps_dot).max())
    # energy-like identity, integrated from 0.1 s (after the first transients)
    start = int(0.1 / H)
    dissipation = np.einsum("ki,ij,kj->k", xi, G, xi)
    integral = np.trapezoid(dissipation[start:], t[start:])
    change = V[-1] - V[start]
    assert integral > 1e-4  # the run is not trivial
    assert abs(change + integral) < 0.02 * integral, (change, -integral)


def test_adaptive_lyapunov_non_increasing(arm4d):
    """Adaptation on, corrected fidelity, θ̂(0) = 0: V = ½ξᵀMξ + ½εᵀK3ε + ½θ̃ᵀΓθ̃
    does not grow from one control tick to the next."""
    config = S.Arm4DConfig(scenario="link34", duration=4.0, fidelity="corrected")
    ref = S.reference_for(config, sample_count(4.0, H))
    a, ctrl = closed_loop(arm4d, config, ref)
    g = ctrl.gains
    eps, xi, kin = true_quantities(arm4d, a, config, g.K1)
    theta_err = a["p_hat"] - T.theta_star("link34")
    Gamma = 1.0 / g.gamma_inv
    V = (
        kin
        + 0.5 * np.einsum("ki,ij,kj->k", eps, g.K3, eps)
        + 0.5 * np.einsum("ki,i,ki->k", theta_err, Gamma, theta_err)
    )
    # θ̂ jumps at the control ticks (Euler update) while u is held in between, so V is
    # compared tick to tick (samples 0, 2, 4, ... with control from t = 0).
    V_ticks = V[0::2]
    rises = np.diff(V_ticks)
    assert V[-1] < 0.5 * V[0]
    assert rises.max() < 1e-6 * V[0], rises.max() / V[0]


def test_started_on_reference_stays(arm4d):
    """ξ(0) = 0 and θ̂ = θ*: θ̂ stays at θ*, ξ stays near zero.

    Only the zero-order hold (u held 4 ms while the reference accelerates) excites ξ:
    measured |ξ| <= 0.012 rad/s and |θ̂ − θ*| <= 0.05 over 2 s, against |ξ| ~ 1.4 rad/s
    and |θ̂ − θ*| ~ 4.5 for the same run started from θ̂ = 0."""
    config = S.Arm4DConfig(scenario="link34", duration=2.0, fidelity="corrected", theta0="true")
    a, ctrl = closed_loop(arm4d, config, smooth_reference(2.0))
    drift = np.abs(a["p_hat"] - T.theta_star("link34")).max()
    assert drift < 0.1
    assert np.abs(a["xi"][1:]).max() < 0.02
    assert np.abs(a["q"] - a["ref"]).max() < 0.005


def test_gain_conditions_are_checked():
    base = dict(K1=4 * np.eye(4), K3=2 * np.eye(4), c1=2.0, gamma_inv=np.ones(14), dt=0.004)
    IORACGains(**base)  # the study's gains pass
    with pytest.raises(ConfigError, match="K1 must be positive definite"):
        IORACGains(**{**base, "K1": -np.eye(4)})
    with pytest.raises(ConfigError, match="c1 must be positive"):
        IORACGains(**{**base, "c1": 0.0})
    with pytest.raises(ConfigError, match="adaptation gain"):
        IORACGains(**{**base, "gamma_inv": -np.ones(14)})
    with pytest.raises(ConfigError, match="feedback gain minus K4/2"):
        IORACGains(**{**base, "K2": 0.01 * np.eye(4)})
    with pytest.raises(ConfigError, match="unknown feedback"):
        IORACGains(**{**base, "feedback": "lqr"})


class ZeroModel(SeparateTerms):
    """A model with no dynamics: the controller's output is its feedback alone."""

    parameter_names = tuple(f"p{i}" for i in range(14))

    def observe(self, meas):
        return meas.q, meas.qd

    def set_parameters(self, theta):
        pass

    def compensation(self, zeta, zeta_dot):
        return np.zeros(4)

    def regressor(self, zeta, zeta_dot):
        return np.zeros((14, 4))

    def input_matrix(self):
        return None

    def mass_matrix(self):
        return np.eye(4)


def test_feedback_variants_match_spec():
    """u_fb of the three variants equals the spec's closed forms (docs/arm4d.md A6)."""
    from iorac_mj.sim import Measurement, ReferenceSample

    xi = np.array([0.01, -0.02, 0.015, -0.005])
    ref = ReferenceSample(0.0, P.Q_INIT, np.full(4, 0.1), np.zeros(4))
    meas = Measurement(0.0, P.Q_INIT.copy(), ref.rd + xi)  # ε = 0, so ξ = q̇ − ṙ
    expected = {
        ("disturbance", "pd"): -2.0 * xi,
        ("disturbance", "smc"): -0.5 * xi - S.SMC_GAIN * np.tanh(50 * xi),
        ("disturbance", "iorac"): -np.array([3.38, 0.82, 3.38, 0.82]) * xi,
        ("link34", "iorac"): -5.0 * xi,
    }
    for (scenario, name), value in expected.items():
        ctrl = IORACController(ZeroModel(), S.gains_for(S.Arm4DConfig(scenario=scenario), name))
        out = ctrl.compute(meas, ref)
        assert np.allclose(out.u_feedback, value, rtol=1e-12, atol=1e-15), (scenario, name)
        assert np.allclose(out.u, value, rtol=1e-12, atol=1e-15)


def test_csv_round_trip_same_run(arm4d, tmp_path):
    config = S.Arm4DConfig(scenario="disturbance", duration=0.5, controllers=("iorac",))
    n = sample_count(0.5, H)
    ref = S.reference_for(config, n)
    path = write_reference_csv(tmp_path / "ref.csv", ref)
    back = read_reference_csv(path, dim=4, timestep=H, n_samples=n, n_inputs=4)
    for name in ("r", "rd", "rdd", "disturbance"):
        assert np.array_equal(getattr(back, name), getattr(ref, name)), name
    r1 = S.run_one(config, "iorac", ref, progress=False).arrays
    r2 = S.run_one(config, "iorac", back, progress=False).arrays
    assert np.array_equal(r1["q"], r2["q"]) and np.array_equal(r1["p_hat"], r2["p_hat"])


def run_cli(*args, cwd=ROOT):
    return subprocess.run(
        [sys.executable, "-m", "experiments.arm4d_link34", "--no-progress", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_experiment_is_deterministic(tmp_path):
    outs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        res = run_cli("--duration", "0.4", "--out", str(out), "--no-mcap")
        assert res.returncode == 0, res.stderr
        outs.append(out)
    a, b = ((o / "iorac.npz").read_bytes() for o in outs)
    assert a == b
    assert "outputs in" in res.stdout


@pytest.mark.parametrize(
    "content, message",
    [
        ("t,r_1\n0,0\n", "missing column 'r_2'"),
        ("", "empty"),
        ("x,y\n1,2\n", "header must start with column 't'"),
    ],
)
def test_bad_csv_exit_2_nothing_written(tmp_path, content, message):
    csv = tmp_path / "bad.csv"
    csv.write_text(content)
    out = tmp_path / "out"
    res = run_cli("--duration", "0.01", "--reference", str(csv), "--out", str(out))
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], res.stderr
    assert not out.exists()


def test_bad_csv_rows_nan_and_step(tmp_path):
    n = sample_count(0.01, H)
    ref = smooth_reference(0.01)
    good = write_reference_csv(tmp_path / "good.csv", ref)
    lines = good.read_text().splitlines()
    # NaN in row 4 (file line 4), column r_2
    bad = lines.copy()
    cells = bad[3].split(",")
    cells[2] = "nan"
    bad[3] = ",".join(cells)
    (tmp_path / "nan.csv").write_text("\n".join(bad) + "\n")
    with pytest.raises(Exception, match=r"row 4, column 'r_2'"):
        read_reference_csv(tmp_path / "nan.csv", dim=4, timestep=H, n_samples=n)
    with pytest.raises(Exception, match="the run needs"):
        read_reference_csv(good, dim=4, timestep=H, n_samples=n + 5)
    with pytest.raises(Exception, match="differs from the plant step"):
        read_reference_csv(good, dim=4, timestep=0.001, n_samples=n)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--duration", "-1"], "must be a positive number"),
        (["--fidelity", "exact"], "invalid choice"),
        (["--c1", "0.01"], "stability condition violated"),
    ],
)
def test_bad_options_exit_2(tmp_path, args, message):
    out = tmp_path / "out"
    res = run_cli(*args, "--out", str(out))
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], res.stderr
    assert not out.exists()


def test_unknown_controller_exit_2(tmp_path):
    out = tmp_path / "out"
    res = subprocess.run(
        [sys.executable, "-m", "experiments.arm4d_disturbance", "--controllers", "pd,lqr", "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "unknown controller 'lqr'" in lines[0], res.stderr
    assert not out.exists()


def test_divergence_stops_with_time_and_quantity(arm4d):
    """A destabilising controller: the run stops with the simulated time and the joint."""
    from iorac_mj.errors import SimulationError
    from iorac_mj.sim import ControlOutput

    class Destabilising:
        parameter_names, parameters = (), np.zeros(0)

        def reset(self, m):
            pass

        def compute(self, m, ref):
            u = 1e3 * m.qd + np.array([0.0, 0.0, 0.0, 50.0])
            return ControlOutput(u=u, u_feedback=u)

    ref = smooth_reference(20.0)
    rec = ArrayRecorder()
    with pytest.raises(SimulationError) as info:
        simulate(arm4d.Arm4DPlant(), Destabilising(), ref, recorders=[rec], progress=False)
    err = info.value
    assert 0 < err.time < 20.0 and err.quantity.startswith(("qvel[j", "qpos[", "qacc", "ctrl", "controller"))
    assert f"t = {err.time:.3f} s" in str(err)
    assert rec.ok is False and "simulation stopped" in rec.reason
