"""The compiled WKI and BMFLC kernels (iorac_mj/kernels/wki_*.py, bmflc_regressor.py) against
readable NumPy versions: the EKF's prediction and observation with their Jacobians
(tests/_wki_oracle.py: chain rule through iorac_mj.rotations, and complex-step
differentiation of the batched model), the filter step against filterpy's
ExtendedKalmanFilter with the oracle's Jacobians, the IMU input through MuJoCo's
``mju_*``, the controller-side state, the IMU noise, the BMFLC regressor, update and
control terms, and the WKI controller model's fused terms against its separate methods.
Then determinism of the kernels in two fresh processes.

Tolerance: 1e-12 relative to the largest entry (round-off of differently ordered sums);
along a filter run the comparison is per step, from the same previous posterior.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _tawe_common import rel_err
from _wki_oracle import OracleEKF
from _wki_oracle import controller_wrist_state as oracle_controller_state
from _wki_oracle import imu_measurement as oracle_imu_measurement
from _wki_oracle import observe_with_jacobians as oracle_observe
from _wki_oracle import predict_with_jacobians as oracle_predict
from _wki_oracle import wrist_constraint_gradient as oracle_gradient
from scipy.spatial.transform import Rotation

from iorac_mj.control.bmflc import (
    BmflcRegressor,
    bmflc_control_terms,
    bmflc_update,
    tremor_estimate,
)
from iorac_mj.estimation.imu_noise import ImuNoise
from iorac_mj.estimation.wki import (
    WkiSettings,
    WristKinematicsEKF,
    controller_wrist_state,
    imu_measurement,
    observe_with_jacobians,
    predict_with_jacobians,
    wrist_constraint,
    wrist_constraint_gradient,
)
from iorac_mj.rotations import ypr_to_quat

REL = 1e-12
ROOT = Path(__file__).resolve().parents[1]
DT = 1.0 / 250.0


def random_point(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A filter state (quat0 off the unit sphere, any c_w, integrals) and an input."""
    x = np.empty(17)
    x[0:4] = ypr_to_quat(rng.uniform(-0.6, 0.6, 3)) * rng.uniform(0.9, 1.1)
    x[4] = rng.uniform(0, 1)
    x[5:11] = rng.normal(0, 0.06, 6)
    x[11:14] = rng.uniform(-0.6, 0.6, 3)
    x[14:17] = rng.normal(size=3)
    u = np.concatenate(
        (ypr_to_quat(rng.uniform(-0.6, 0.6, 3)) * rng.uniform(0.95, 1.05), rng.normal(0, 0.1, 3))
    )
    return x, u


def test_model_and_jacobians_match_the_numpy_chain_rule_and_the_complex_step():
    rng = np.random.default_rng(12)
    complex_step = OracleEKF(jacobians="complex-step")
    weights = np.array([1.0, 0.5, 2.0])
    for _ in range(40):
        x, u = random_point(rng)
        for kernel, oracle in zip(predict_with_jacobians(x, u, DT), oracle_predict(x, u, DT), strict=True):
            assert rel_err(kernel, oracle) < REL
        for kernel, oracle in zip(
            observe_with_jacobians(x, u, weights), oracle_observe(x, u, weights), strict=True
        ):
            assert rel_err(kernel, oracle) < REL
        for kernel, oracle in zip(
            WristKinematicsEKF().observation_jacobians(x, u),
            complex_step.observation_jacobians(x, u),
            strict=True,
        ):
            assert rel_err(kernel, oracle) < 1e-11  # the complex step carries the map's own rounding
        for kernel, oracle in zip(
            WristKinematicsEKF().prediction_jacobians(x, u),
            complex_step.prediction_jacobians(x, u),
            strict=True,
        ):
            assert rel_err(kernel, oracle) < 1e-11


def wrist_inputs(n: int, seed: int) -> np.ndarray:
    """EKF inputs (n × 7) of a two-joint wrist moving like the protocol's reference, with
    the spec's geometry and IMU noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    w = 2 * np.pi * np.linspace(0.2, 0.4, 10)
    rud = 0.5 * (np.sin(np.outer(t, w)) @ rng.uniform(-0.2, 0.2, 10))
    fe = np.cos(np.outer(t, w)) @ rng.uniform(-0.2, 0.2, 10)
    half = Rotation.from_euler("ZX", np.stack((rud / 2, fe / 2), axis=-1))
    base = Rotation.from_euler("ZYX", [0.087, 0.26, -0.17])
    imu2 = base * half * half
    pos = np.array([-6.28, 70.0, -41.0]) * 1e-3 + imu2.apply(np.array([-1.0, 62.0, 28.0]) * 1e-3)
    noise = ImuNoise.draw(rng, time_offset=120.0)
    out = np.empty((n, 7))
    for k in range(n):
        n_d, n_theta = noise.at(t[k])
        q, d = oracle_imu_measurement(
            np.zeros(3), np.array([1.0, 0, 0, 0]), pos[k], imu2[k].as_quat(scalar_first=True), n_d, n_theta
        )
        out[k, :4], out[k, 4:] = q, d
    return out


@pytest.mark.parametrize("weights", [(1.0, 1.0, 1.0), (0.0, 0.0, 0.0)])
def test_filter_step_matches_filterpy(weights):
    """Each compiled step against filterpy's predict/update with the oracle's Jacobians,
    from the same previous posterior (x, P, and the prior of the step)."""
    settings = WkiSettings(integral_weights=weights)
    kernel, oracle = WristKinematicsEKF(settings), OracleEKF(settings)
    inputs = wrist_inputs(300, seed=3)
    for k, u in enumerate(inputs):
        oracle.x, oracle.P = kernel.x.copy(), kernel.P.copy()
        kernel.step(u[:4], u[4:])
        oracle.step(u[:4], u[4:])
        assert rel_err(kernel.x_prior, oracle.x_prior) < REL, k
        assert rel_err(kernel.P_prior, oracle.P_prior) < REL, k
        assert rel_err(kernel.x, oracle.x) < REL, k
        assert rel_err(kernel.P, oracle.P) < REL, k
    assert kernel.steps == len(inputs)


def test_imu_input_matches_mujoco_quaternion_products():
    rng = np.random.default_rng(8)
    for _ in range(30):
        p1, p2 = rng.normal(size=3), rng.normal(size=3)
        q1 = Rotation.from_euler("ZYX", rng.uniform(-1, 1, 3)).as_quat(scalar_first=True)
        q2 = Rotation.from_euler("ZYX", rng.uniform(-1, 1, 3)).as_quat(scalar_first=True)
        n_d, n_theta = rng.normal(0, 1e-4, 3), rng.normal(0, 1e-3, 3)
        for noise in ((None, None), (n_d, None), (n_d, n_theta)):
            for kernel, oracle in zip(
                imu_measurement(p1, q1, p2, q2, *noise),
                oracle_imu_measurement(p1, q1, p2, q2, *noise),
                strict=True,
            ):
                assert rel_err(kernel, oracle) < REL


def test_controller_state_and_constraint_gradient():
    rng = np.random.default_rng(9)
    for _ in range(30):
        x, _ = random_point(rng)
        gyro = rng.normal(size=3)
        for source in ("estimate", "original"):
            kernel = controller_wrist_state(x, gyro, source)
            oracle = oracle_controller_state(x, gyro, source)
            for name in ("q_wrist", "qd_wrist", "l11", "l12", "wrist_base_ypr", "wrist_base_quat"):
                assert rel_err(getattr(kernel, name), getattr(oracle, name)) < REL, name
            assert rel_err(kernel.constraint_gradient, oracle.constraint_gradient) < REL
            assert kernel.c_w == oracle.c_w and kernel.c_w_estimate == oracle.c_w_estimate
        q_wrist, c_w = rng.uniform(-0.6, 0.6, 3), rng.uniform(0, 1)
        grad = wrist_constraint_gradient(q_wrist, c_w)
        assert rel_err(grad, oracle_gradient(q_wrist, c_w)) < REL
        # against central differences of the model (κ = (FE, SP, RUD))
        h = 1e-6
        kappa = np.array([q_wrist[1], q_wrist[2], q_wrist[0]])
        fd = [
            (wrist_constraint(kappa + h * e, c_w) - wrist_constraint(kappa - h * e, c_w)) / (2 * h)
            for e in np.eye(3)
        ]
        np.testing.assert_allclose(grad, [fd[2], fd[0], fd[1]], atol=1e-9)


def test_imu_noise_equals_the_harmonic_signals():
    noise = ImuNoise.draw(np.random.default_rng(5), time_offset=120.0)
    for t in np.linspace(0.0, 200.0, 41):
        n_d, n_theta = noise.at(t)
        assert rel_err(n_d, noise.position.evaluate(t + 120.0)[0]) < REL
        assert rel_err(n_theta, noise.angle.evaluate(t + 120.0)[0]) < REL


# ---------------------------------------------------------------------------------------
# BMFLC
# ---------------------------------------------------------------------------------------
def oracle_phi(omega: np.ndarray, phase_time: float | None) -> np.ndarray:
    """Φ written out: per axis n sines then n cosines of ω t (or of ω)."""
    phase = omega if phase_time is None else omega * phase_time
    n = omega.size
    phi = np.zeros((4 * n, 2))
    for axis in range(2):
        phi[2 * n * axis : 2 * n * axis + n, axis] = np.sin(phase)
        phi[2 * n * axis + n : 2 * n * (axis + 1), axis] = np.cos(phase)
    return phi


@pytest.mark.parametrize("n_freq", [16, 31])
def test_bmflc_kernels_match_numpy(n_freq):
    rng = np.random.default_rng(n_freq)
    study_reg = BmflcRegressor(frequencies_hz=np.linspace(2.0, 7.0, n_freq))
    original = BmflcRegressor("original", frequencies_hz=np.linspace(2.0, 7.0, n_freq))
    np.testing.assert_array_equal(original(3.0), oracle_phi(original.omega, None))
    for t in rng.uniform(0.0, 150.0, 20):
        phi = study_reg(t)
        assert rel_err(phi, oracle_phi(study_reg.omega, t)) < REL
        p = rng.normal(size=phi.shape[0])
        xi = rng.normal(size=2)
        Bh = np.eye(2) + rng.normal(0, 0.1, (2, 2))
        gain = rng.uniform(1, 10, phi.shape[0])
        assert rel_err(tremor_estimate(phi, p), phi.T @ p) < REL
        assert rel_err(bmflc_update(p, phi, xi, 0.004, 10.0), p - 0.004 * (10.0 * (phi @ xi))) < REL
        assert (
            rel_err(bmflc_update(p, phi, xi, 0.004, gain, Bh), p - 0.004 * (gain * (phi @ (Bh.T @ xi)))) < REL
        )
        force, rows = rng.normal(size=2), rng.normal(size=(19, 2))
        for mapped in (False, True):
            f_out, r_out = bmflc_control_terms(force, rows, phi, p, Bh, mapped)
            assert rel_err(f_out, force + Bh @ (phi.T @ p)) < REL
            assert rel_err(r_out, np.vstack((rows, phi @ Bh.T if mapped else phi))) < REL


def test_wki_controller_fused_terms_equal_its_separate_methods():
    """The WKI adapter's control_terms (the base model's fused pass + the BMFLC kernel)
    against its compensation / regressor / mass matrix (the reduced matrices)."""
    from iorac_mj.robots import tawe
    from iorac_mj.scenarios import tawe_wki as W
    from iorac_mj.sim import Measurement

    plant = tawe.TawePlant()
    rng = np.random.default_rng(6)
    for update in ("phi", "mapped"):
        observer = W.LoggingObserver(plant.model)
        model = W.WkiIORACModel(observer, BmflcRegressor(), update)
        theta = np.r_[rng.uniform(0, 0.1, 19), rng.normal(0, 0.01, 64)]
        for k in range(3):
            plant.set_state(*rng.uniform(-0.2, 0.2, 2), *rng.uniform(-1, 1, 2))
            meas = plant.measure(0.004 * (k + 1))
            model.set_parameters(theta)
            model.observe(Measurement(meas.t, meas.q, meas.qd, meas.sensors))
            zeta, zeta_dot, xi = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
            force, rows, xMx = model.control_terms(zeta, zeta_dot, xi)
            assert rel_err(force, model.compensation(zeta, zeta_dot)) < REL
            assert rel_err(rows, model.regressor(zeta, zeta_dot)) < REL
            assert xMx == pytest.approx(xi @ model.mass_matrix() @ xi, rel=REL)


# ---------------------------------------------------------------------------------------
# determinism
# ---------------------------------------------------------------------------------------
PROBE = r"""
import hashlib, json, sys
import numpy as np
sys.path.insert(0, "tests")
from test_kernels_wki import wrist_inputs
from iorac_mj.control.bmflc import BmflcRegressor, bmflc_control_terms
from iorac_mj.estimation.wki import WristKinematicsEKF, controller_wrist_state
ekf = WristKinematicsEKF()
digest = hashlib.sha256()
reg = BmflcRegressor()
for k, u in enumerate(wrist_inputs(200, seed=4)):
    x = ekf.step(u[:4], u[4:])
    est = controller_wrist_state(x, np.array([0.1, -0.2, 0.3]))
    phi = reg(0.004 * k)
    force, rows = bmflc_control_terms(est.q_wrist[:2], np.zeros((1, 2)), phi, np.full(64, 0.01), np.eye(2))
    for a in (x, ekf.P, est.qd_wrist, force, rows):
        digest.update(np.ascontiguousarray(a).tobytes())
print(json.dumps({"digest": digest.hexdigest(), "x": ekf.x.tolist()}))
"""


def run_probe(cache_dir: Path | None = None) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir)
    out = subprocess.run(
        [sys.executable, "-c", PROBE], capture_output=True, text=True, env=env, cwd=ROOT, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_kernels_are_deterministic_across_processes():
    first = run_probe()
    assert run_probe() == first
    ekf = WristKinematicsEKF()
    for u in wrist_inputs(200, seed=4):
        ekf.step(u[:4], u[4:])
    np.testing.assert_array_equal(ekf.x, np.array(first["x"]))


@pytest.mark.skipif(
    os.environ.get("IORAC_MJ_SLOW") != "1", reason="compiles every WKI kernel (~10 s); set IORAC_MJ_SLOW=1"
)
def test_cold_and_warm_numba_cache_give_the_same_bytes(tmp_path):
    cold = run_probe(tmp_path)
    assert any(tmp_path.rglob("*.nbi")), "the first process wrote no numba cache"
    assert run_probe(tmp_path) == cold
    assert run_probe() == cold
