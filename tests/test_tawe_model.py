"""TAWE MuJoCo model, wrist map, closed-chain placement and plant against the original
model's values (tests/fixtures/tawe_dynamics.json, 25 constraint-consistent states of the
authors' generated model) and against identities.

Tolerances: poses and the study's coordinates after ``set_wrist_state`` are exact in the
fixture and agree to ~5e-11 (checked at 1e-9). The plant's preserved accelerations are
MuJoCo's soft-constraint solution; with the model's equality regularisation they agree
with the exact-constraint ``qdd_ideal`` to ≈ 4e-6 relative (checked at 1e-4, the issue's
bound). Closure over experiment-like motion: < 1e-6 m / rad. Measured: 10 s of random
smooth torques (below) ≈ 2e-9 m, 1e-8 rad; the 60 s no-WKI IO-RAC experiment (seed 0,
|q_FE| up to 1.1 rad, |q̇_p| up to ~2 rad/s) 2.4e-9 m, 2.2e-8 rad, with residual rates
1.1e-6 m/s and 9.8e-6 rad/s (``IORAC_MJ_SLOW=1`` runs that check). The rate is RK4
truncation error at h = 2 ms — it scales as h⁴ — and is checked at 2e-5.
"""

from __future__ import annotations

import copy
import math
import os
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from iorac_mj.errors import ConfigError, UserError
from iorac_mj.robots import tawe
from iorac_mj.robots.inertial import LinkInertial
from iorac_mj.rotations import matrix_to_quat, rot_x, rot_y, rot_z

N_SAMPLES = 25  # samples in tawe_dynamics.json (parametrize runs before fixtures exist)


@pytest.fixture(scope="module")
def plant(tawe_model):
    """A plant on a copy of the shared model (the plant writes the damping tendons' coefficients)."""
    return tawe.TawePlant(model=copy.deepcopy(tawe_model))


def frame_pose(model, data, kind: str, name: str) -> np.ndarray:
    if kind == "site":
        pos = data.site(name).xpos.copy()
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, data.site(name).xmat)
    else:
        pos = data.body(name).xpos.copy()
        quat = data.body(name).xquat.copy()
    return np.concatenate([pos, quat])


# ----------------------------------------------------------------------------- params
def test_parameter_vector_matches_fixture(tawe_fixture):
    assert len(tawe_fixture["samples"]) == N_SAMPLES
    np.testing.assert_allclose(
        tawe.DEFAULT_PARAMETERS.vector(), tawe_fixture["meta"]["param_vector_118"], rtol=0, atol=1e-12
    )


def test_controller_sets_follow_the_spec():
    true = tawe.DEFAULT_PARAMETERS.vector()
    no_wki = tawe.CONTROLLER_NO_WKI.vector()
    wki = tawe.CONTROLLER_WKI.vector()
    # docs/tawe.md T3: P_Sys -> [g, 0, 100, 0, 0, r_tet], P_Inert1 -> 0, P_Uncertain -> estimates
    np.testing.assert_array_equal(no_wki[:6], [true[0], 0.0, true[2], 0.0, 0.0, true[5]])
    np.testing.assert_array_equal(no_wki[62:69], 0.0)
    unknown = np.r_[1:6, 62:69, 111:118]  # 0-based entries that differ
    keep = np.setdiff1d(np.arange(118), unknown)
    np.testing.assert_array_equal(no_wki[keep], true[keep])
    # with WKI additionally idx 7-12, 27-29, 42-44 (1-based) are 0
    zeroed = np.r_[6:12, 26:29, 41:44]
    np.testing.assert_array_equal(wki[zeroed], 0.0)
    keep_wki = np.setdiff1d(np.arange(118), zeroed)
    np.testing.assert_array_equal(wki[keep_wki], no_wki[keep_wki])
    est = tawe.controller_parameters(False, uncertain=[0.1, 1, 2, 3, 4, 5, 6]).vector()
    np.testing.assert_array_equal(est[111:118], [0.1, 1, 2, 3, 4, 5, 6])
    with pytest.raises(ConfigError, match="7 entries"):
        tawe.controller_parameters(False, uncertain=[1.0])


def test_model_structure(tawe_model):
    assert (tawe_model.nq, tawe_model.nv, tawe_model.nu, tawe_model.neq) == (10, 10, 4, 3)
    assert tawe_model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert tawe_model.opt.timestep == pytest.approx(0.002)
    assert tawe_model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    np.testing.assert_allclose(tawe_model.opt.gravity, [0, 0, -9.8067])
    for name in ("imu1", "imu2", "exo_imu2", "hand_com", "hand_mpt1", "hand_mpt2", "hand_mpt3", "hand_mpt4"):
        tawe_model.site(name)
    np.testing.assert_allclose(tawe_model.dof_damping[4:], 0.05)
    np.testing.assert_allclose(tawe_model.tendon_damping, 0.1)
    # the hand's mass and inertia (docs/tawe.md T5.1) as MuJoCo compiled them
    adjust = tawe_model.body("hand_adjust").id
    assert tawe_model.body_mass[adjust] == pytest.approx(0.656)
    np.testing.assert_allclose(tawe_model.body_ipos[adjust], [-0.01538, 0.01649, -0.02805], atol=1e-15)
    # gravity compensation only where g_hand differs from g
    assert tawe_model.body_gravcomp[adjust] == 0.0
    assert tawe.load(tawe.CONTROLLER_NO_WKI).body_gravcomp[adjust] == pytest.approx(1.0)


def test_scene_compiles_and_includes_the_robot():
    scene = tawe.load(scene=True)
    assert scene.nv == 10 and scene.ncam >= 1
    scene.geom("floor")


def test_cad_option(tmp_path):
    with pytest.raises(UserError, match="does not exist"):
        tawe.build_spec(cad_meshes=tmp_path / "nowhere")
    from iorac_mj.assets import meshes

    # the authors' folder: six files (stand-ins written here), three links missing
    for _name, (cad, scale) in tawe.CAD_MESHES.items():
        if cad is not None:
            meshes.write_stl(tmp_path / cad, meshes.box((0.02, 0.02, 0.02)), scale=1.0 / scale)
    spec = tawe.build_spec(cad_meshes=tmp_path)
    log = tawe.cad_mesh_log(tmp_path)
    model = spec.compile()
    assert model.nmesh == 9
    missing = [line for line in log if "lacks" in line]
    assert len(missing) == 3 and all("generated" in line for line in missing)
    assert spec.mesh("tawe_hand").file.endswith("taweArmHand.STL")
    np.testing.assert_allclose(spec.mesh("tawe_hand").scale, 0.001)
    np.testing.assert_allclose(spec.mesh("tawe_pan").scale, 1.0)
    (tmp_path / "taweExoPan.STL").unlink()
    with pytest.raises(UserError, match="taweExoPan.STL"):
        tawe.build_spec(cad_meshes=tmp_path)


# ---------------------------------------------------------------------------- wrist map
def test_wrist_map_spec_example():
    # docs/tawe.md T2.3: a = 0.2, c = 0.3 gives q_FE = 0.5944, q_SP = -0.05874, q_RUD = 0.3913
    wm = tawe.wrist_angles([0.2, 0.3, 0.2, 0.3])
    np.testing.assert_allclose(wm.angles, [0.3913, 0.5944, -0.05874], atol=6e-5)
    R = rot_z(0.2) @ rot_x(0.3)
    np.testing.assert_allclose(wm.rotation, R @ R, atol=1e-15)
    rud, fe, sp = wm.angles
    np.testing.assert_allclose(rot_z(rud) @ rot_y(sp) @ rot_x(fe), R @ R, atol=1e-14)
    # constraint 7 of the original: Q_y(R_w) = 1/2 sin(s1/2) sin(s3/2) with s = [2c, 0, 2a]
    quat = matrix_to_quat(R @ R)
    assert quat[2] == pytest.approx(0.5 * math.sin(0.3) * math.sin(0.2), abs=1e-15)


def test_wrist_jacobian_and_derivative_by_finite_differences():
    rng = np.random.default_rng(5)
    for _ in range(5):
        th = rng.uniform(-0.4, 0.4, 4)
        thd = rng.uniform(-2, 2, 4)
        wm = tawe.wrist_angles(th, thd)
        eps = 1e-6
        G_fd = np.column_stack(
            [
                (tawe.wrist_angles(th + eps * e).angles - tawe.wrist_angles(th - eps * e).angles) / (2 * eps)
                for e in np.eye(4)
            ]
        )
        np.testing.assert_allclose(wm.G, G_fd, atol=1e-9)
        Gd_fd = (tawe.wrist_angles(th + eps * thd).G - tawe.wrist_angles(th - eps * thd).G) / (2 * eps)
        np.testing.assert_allclose(wm.G_dot, Gd_fd, atol=1e-8)
        np.testing.assert_allclose(wm.rates, wm.G @ thd, atol=1e-15)


def test_wrist_rotation_matches_mujoco_kinematics(tawe_model):
    data = mujoco.MjData(tawe_model)
    data.qpos[:4] = [0.1, -0.2, 0.15, 0.05]
    mujoco.mj_kinematics(tawe_model, data)
    base = data.body("wrist_base").xmat.reshape(3, 3)
    hand = data.body("hand").xmat.reshape(3, 3)
    np.testing.assert_allclose(base.T @ hand, tawe.wrist_angles(data.qpos[:4]).rotation, atol=1e-15)


def test_split_wrist_rotation_inverts_the_map():
    a, c = tawe.split_wrist_rotation(0.3913, 0.5944)
    wm = tawe.wrist_angles([a, c, a, c])
    np.testing.assert_allclose(wm.angles[:2], [0.3913, 0.5944], atol=1e-13)


# ------------------------------------------------------------- set_wrist_state, poses
@pytest.mark.parametrize("k", range(N_SAMPLES))
def test_poses_and_coordinates_at_fixture_states(tawe_model, k, tawe_fixture):
    s = tawe_fixture["samples"][k]
    data = mujoco.MjData(tawe_model)
    q, qd = np.array(s["q"]), np.array(s["qd"])
    tawe.set_wrist_state(tawe_model, data, q[0], q[1], qd[0], qd[1], exo_guess=np.zeros(6))
    for frame, (kind, name) in tawe.FRAMES.items():
        expected = np.array(s["poses"][frame])
        pose = frame_pose(tawe_model, data, kind, name)
        if pose[3:] @ expected[3:] < 0:
            pose[3:] *= -1
        np.testing.assert_allclose(pose, expected, atol=1e-9, err_msg=frame)
    q_model, qd_model = tawe.study_state(tawe_model, data)
    np.testing.assert_allclose(q_model, q, atol=1e-9)
    np.testing.assert_allclose(qd_model, qd, atol=1e-9)
    # the wrist hinges are the study's half rotations: a = s3/2, c = s1/2 (docs/tawe.md T15)
    nh = s["nh"]
    np.testing.assert_allclose(data.qpos[:4], [nh[2] / 2, nh[0] / 2, nh[2] / 2, nh[0] / 2], atol=1e-9)


def test_set_wrist_state_reports_missing_closed_pose():
    short = replace(tawe.DEFAULT_PARAMETERS, name="short", link_offsets=(0.02, 0.02, 0.03, 0.01, -0.025))
    m = tawe.load(short)
    with pytest.raises(UserError, match="no closed pose"):
        tawe.set_wrist_state(m, mujoco.MjData(m), 0.0, 0.0)
    with pytest.raises(UserError, match="not finite"):
        tawe.set_wrist_state(m, mujoco.MjData(m), float("nan"), 0.0)


# ------------------------------------------------------------------------------ plant
def test_plant_protocol(plant):
    plant.reset()
    meas = plant.measure(0.0)
    assert meas.q.shape == (9,) and meas.qd.shape == (9,)
    np.testing.assert_allclose(meas.q[:2], 0.0, atol=1e-13)
    assert np.all(np.abs(meas.qd) < 1e-13)
    # the original's q = 0 is off the manifold by ~9 µm (docs/tawe.md T4); the closed pose is near it
    assert np.abs(meas.q[2:]).max() < 2e-3
    assert meas.sensors.shape == (plant.model.nsensordata,)
    err = plant.closure_error()
    assert max(err.values()) < 1e-12
    with pytest.raises(ValueError, match="4 inputs"):
        plant.apply(np.zeros(2))


def test_plant_accelerations_match_exact_constraint(plant, tawe_fixture, rel_err):
    """MuJoCo's preserved accelerations at the fixture states with the sample's TAWE
    torques against the original's exact-constraint accelerations qdd_ideal."""
    worst_p, worst_all = 0.0, 0.0
    for s in tawe_fixture["samples"]:
        q, qd = np.array(s["q"]), np.array(s["qd"])
        plant.set_state(q[0], q[1], qd[0], qd[1], exo_guess=q[3:])
        plant.apply(np.r_[0.0, 0.0, s["u_exo"]])
        plant.forward()
        qdd = plant.study_acceleration()
        worst_p = max(worst_p, rel_err(qdd[:2], s["qdd_ideal"][:2]))
        worst_all = max(worst_all, rel_err(qdd, s["qdd_ideal"]))
    assert worst_p < 1e-4
    assert worst_all < 1e-4
    plant.apply(np.zeros(4))


def test_hand_damping_is_the_euler_rate_damping(plant, tawe_fixture):
    s = tawe_fixture["samples"][3]
    q, qd = np.array(s["q"]), np.array(s["qd"])
    plant.set_state(q[0], q[1], qd[0], qd[1], exo_guess=q[3:])
    plant.forward()
    S, _, _ = tawe.study_jacobian(plant.model, plant.data)
    b = np.r_[[0.1] * 3, [0.05] * 6]
    expected = S.T @ (-b * qd)  # generalized force of -b_i qd_i in the study coordinates
    np.testing.assert_allclose(plant.data.qfrc_passive, expected, atol=1e-12)


def smooth_torques(
    rng: np.random.Generator, t: np.ndarray, amplitude: float, freqs: np.ndarray
) -> np.ndarray:
    a = rng.uniform(-amplitude / 2, amplitude / 2, (len(freqs), 2))
    return (
        a[:, :1] * np.sin(2 * np.pi * freqs[:, None] * t) + a[:, 1:] * np.cos(2 * np.pi * freqs[:, None] * t)
    ).sum(0)


def test_closure_holds_over_10s_of_random_smooth_torques():
    """Experiment-like motion: random smooth TAWE and human torques on top of a PD hold
    (gravity compensation and input matrix frozen at q = 0, docs/tawe.md T8); the wrist swings
    over ±0.3 rad at up to ~1.5 rad/s, like the 0.2–0.4 Hz reference of the experiments."""
    plant = tawe.TawePlant()
    rng = np.random.default_rng(11)
    h = plant.model.opt.timestep
    t = np.arange(int(10.0 / h)) * h
    B0 = np.array([[0.4788, 0.3102], [-0.2264, 0.6698]])  # reduced TAWE input matrix at q = 0
    h0 = np.array([-0.1713, -0.5697])  # reduced gravity at q = 0
    drive = np.vstack([smooth_torques(rng, t, 0.8, np.linspace(0.2, 0.8, 6)) for _ in range(2)])
    human = np.vstack([smooth_torques(rng, t, 0.05, np.linspace(0.5, 3.0, 5)) for _ in range(2)])
    worst: dict[str, float] = {}
    span, speed = np.zeros(2), 0.0
    for k in range(len(t)):
        meas = plant.measure(t[k])
        qp, qdp = meas.q[:2], meas.qd[:2]
        u_tawe = np.linalg.solve(B0, -h0 - 3.0 * qp - 0.08 * qdp + drive[:, k])
        plant.apply(np.r_[human[:, k], u_tawe])
        plant.step()
        if k % 25 == 0:
            for key, v in plant.closure_error().items():
                worst[key] = max(worst.get(key, 0.0), v)
            span = np.maximum(span, np.abs(qp))
            speed = max(speed, float(np.abs(qdp).max()))
    assert 0.15 < span.max() < 0.8 and speed > 0.5, (
        f"motion not experiment-like: |q_p| {span}, |qd_p| {speed}"
    )
    assert worst["position"] < 1e-6 and worst["rotation"] < 1e-6 and worst["wrist"] < 1e-6, worst
    assert worst["position_rate"] < 2e-5 and worst["rotation_rate"] < 2e-5 and worst["wrist_rate"] < 2e-5, (
        worst
    )


def test_energy_balance_without_damping():
    """Kinetic + potential energy change equals the work of the TAWE torques over 2 s
    (damping off). The torques are held over each step (as the runner does) and the
    TAWE generalized force is the joint torque itself, so the work of a step is exactly
    u·Δq_w."""
    params = replace(tawe.DEFAULT_PARAMETERS, name="undamped", b_hand=0.0, b_exo=0.0)
    plant = tawe.TawePlant(params)
    m, d = plant.model, plant.data
    rng = np.random.default_rng(3)
    h = m.opt.timestep
    n = int(2.0 / h)
    t = np.arange(n) * h
    drive = np.vstack([smooth_torques(rng, t, 0.6, np.linspace(0.3, 1.5, 4)) for _ in range(2)])
    B0 = np.array([[0.4788, 0.3102], [-0.2264, 0.6698]])  # reduced input matrix at q = 0
    h0 = np.array([-0.1713, -0.5697])  # reduced gravity at q = 0
    w_idx = [m.jnt_qposadr[m.joint(j).id] for j in ("w1", "w2")]

    def energy() -> float:
        mujoco.mj_energyPos(m, d)
        mujoco.mj_energyVel(m, d)
        return float(d.energy[0] + d.energy[1])

    plant.forward()
    e0 = energy()
    work = 0.0
    kinetic_peak = 0.0
    for k in range(n):
        meas = plant.measure(t[k])
        # a PD hold plus the drive; whatever the law, it is the input's work
        u = np.linalg.solve(B0, -h0 - 3.0 * meas.q[:2] - 0.02 * meas.qd[:2] + drive[:, k])
        q_before = d.qpos[w_idx].copy()
        plant.apply(np.r_[0.0, 0.0, u])
        plant.step()
        work += float(u @ (d.qpos[w_idx] - q_before))
        mujoco.mj_energyVel(m, d)
        kinetic_peak = max(kinetic_peak, float(d.energy[1]))
    e1 = energy()
    assert kinetic_peak > 1e-3  # it really moved
    gap = abs((e1 - e0) - work) / max(abs(work), abs(e1 - e0))
    assert gap < 1e-6, f"energy change {e1 - e0:.6g} J vs work {work:.6g} J (relative gap {gap:.2e})"


def test_load_writes_dynamic_parameters_through_mjspec():
    """A modified parameter set: MuJoCo's inertia matrix and weights (hand gravity scaled
    by g_hand through gravcomp) equal the rigid-body sums of the same parameters."""
    from iorac_mj.dynamics.chain import ChainDynamics

    p = tawe.DEFAULT_PARAMETERS
    modified = replace(
        p,
        name="modified",
        g_hand=0.5 * p.g,
        hand=LinkInertial.from_upper_triangle(
            0.5, (0.0, 0.02, -0.01), (1e-3, 1e-4, -2e-4, 8e-4, 1e-4, 1.2e-3)
        ),
        exo=(
            LinkInertial.from_upper_triangle(
                0.092, (0.01, 0.02, -0.01), (3e-4, 2e-5, -1e-5, 2e-4, 3e-5, 4e-4)
            ),
        )
        + p.exo[1:],
    )
    m = tawe.load(modified)
    d = mujoco.MjData(m)
    d.qpos[:] = np.random.default_rng(0).uniform(-1, 1, m.nq)
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    terms, loads = tawe.dynamics_terms(m, modified)
    chain = ChainDynamics(m, terms, loads, gravity=modified.g)
    chain.update(d.qpos.copy(), d.qvel.copy())
    np.testing.assert_allclose(M, chain.mass_matrix() + np.diag(m.dof_armature), rtol=0, atol=1e-15)
    weights = -d.qfrc_bias + d.qfrc_gravcomp  # at rest: gravity and its compensation only
    np.testing.assert_allclose(weights, chain.gravity_force(), rtol=0, atol=1e-14)


@pytest.mark.skipif(os.environ.get("IORAC_MJ_SLOW") != "1", reason="a 60 s experiment; set IORAC_MJ_SLOW=1")
def test_closure_over_the_60s_experiment():
    from iorac_mj.scenarios import tawe as study

    config = study.TaweConfig(duration=60.0, seed=0)
    reference = study.reference_for(config, 30001)
    res = study.run_one(config, reference, progress=False)
    c = res.info["closure"]
    assert c["position"] < 1e-6 and c["rotation"] < 1e-6 and c["wrist"] < 1e-6, c
    assert c["position_rate"] < 2e-5 and c["rotation_rate"] < 2e-5, c


def test_sensors_are_the_imu_frames(plant, tawe_fixture):
    s = tawe_fixture["samples"][5]
    q, qd = np.array(s["q"]), np.array(s["qd"])
    plant.set_state(q[0], q[1], qd[0], qd[1], exo_guess=q[3:])
    meas = plant.measure(0.0)
    sl = tawe.sensor_slices(plant.model)
    pose = np.array(s["poses"]["ArmIMU2Frame"])
    np.testing.assert_allclose(meas.sensors[sl["imu2_pos"]], pose[:3], atol=1e-9)
    quat = meas.sensors[sl["imu2_quat"]]
    np.testing.assert_allclose(quat * np.sign(quat @ pose[3:]), pose[3:], atol=1e-9)
    np.testing.assert_allclose(meas.sensors[sl["imu1_quat"]], [1, 0, 0, 0], atol=1e-15)
    # gyro: hand angular velocity in the IMU2 frame = z-y-x Euler-rate map of docs/tawe.md T11
    phi, theta = q[1], q[2]
    E = np.array(
        [
            [1, 0, -np.sin(theta)],
            [0, np.cos(phi), np.sin(phi) * np.cos(theta)],
            [0, -np.sin(phi), np.cos(phi) * np.cos(theta)],
        ]
    )  # (φ̇, θ̇, ψ̇) -> ω_body
    np.testing.assert_allclose(meas.sensors[sl["imu2_gyro"]], E @ qd[[1, 2, 0]], atol=1e-9)
    np.testing.assert_allclose(meas.sensors[sl["w3_pos"]], q[5], atol=1e-12)


def test_stepped_hand_damping_matches_per_stage_exact_damping():
    """The plant's Euler-rate damping (tendons, G held at the step's predicted midpoint)
    against the same damping evaluated exactly at every RK4 stage (a passive-force
    callback): the wrist angles agree to < 1e-8 rad after 3 s of driven motion."""

    def run(exact: bool) -> tuple[np.ndarray, float]:
        plant = tawe.TawePlant()
        span = 0.0
        m = plant.model
        if exact:
            m.tendon_damping[:] = 0.0
            b = plant.params.b_hand

            def passive(model, data):
                if model.nv != m.nv:
                    return
                wm = tawe.wrist_angles(data.qpos[:4], data.qvel[:4])
                data.qfrc_passive[:4] -= b * wm.G.T @ (wm.G @ data.qvel[:4])

            mujoco.set_mjcb_passive(passive)
        try:
            rng = np.random.default_rng(1)
            f, a, ph = np.linspace(0.2, 0.8, 6), rng.uniform(-0.3, 0.3, (2, 6)), rng.uniform(0, 6, (2, 6))
            B0 = np.array([[0.4788, 0.3102], [-0.2264, 0.6698]])
            h0 = np.array([-0.1713, -0.5697])
            h = m.opt.timestep
            for k in range(int(3.0 / h)):
                if k % 2 == 0:
                    meas = plant.measure(k * h)
                    span = max(span, float(np.abs(meas.q[:2]).max()))
                    drive = (a * np.sin(2 * np.pi * f * k * h + ph)).sum(axis=1)
                    plant.apply(
                        np.r_[
                            0.0, 0.0, np.linalg.solve(B0, -h0 - 3.0 * meas.q[:2] - 0.08 * meas.qd[:2] + drive)
                        ]
                    )
                plant.step()
            return plant.measure(3.0).q, span
        finally:
            mujoco.set_mjcb_passive(None)

    (q_plant, span), (q_exact, _) = run(False), run(True)
    assert span > 0.05  # it moved
    assert np.abs(q_plant - q_exact).max() < 1e-8
