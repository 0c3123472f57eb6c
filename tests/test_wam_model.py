"""WAM model, kinematics and dynamics against the spec and independent computations."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from iorac_mj import kinematics as K
from iorac_mj.errors import ConfigError
from iorac_mj.robots import wam

# ---- independent data written from the spec (docs/wam.md) ----------------------
# standard DH (a, alpha, d) of docs/wam.md W2, d7 = 0.060
DH = [
    (0.0, -np.pi / 2, 0.0),
    (0.0, np.pi / 2, 0.0),
    (0.045, -np.pi / 2, 0.55),
    (-0.045, np.pi / 2, 0.0),
    (0.0, -np.pi / 2, 0.30),
    (0.0, np.pi / 2, 0.0),
    (0.0, 0.0, 0.060),
]
# world <- DH frame 0: yaw +90 deg, shoulder at (0.61, 0.72, 1.12 + 0.346) (docs/wam.md W3)
T_W0 = np.array([[0.0, -1.0, 0.0, 0.61], [1.0, 0.0, 0.0, 0.72], [0.0, 0.0, 1.0, 1.466], [0, 0, 0, 1.0]])
G_ST0 = np.array([[0.0, -1.0, 0.0, 0.61], [1.0, 0.0, 0.0, 0.72], [0.0, 0.0, 1.0, 2.376], [0, 0, 0, 1.0]])
# docs/wam.md W5.2 (mass, com, Ixx Iyy Izz Ixy Ixz Iyz) and docs/wam.md W6 armature
MASS = [10.7677, 3.8749, 1.8023, 2.17266212, 0.35655692, 0.40915886, 0.07548270]
COM = [
    (-0.00443, 0.12189, -0.00066),
    (-0.00237, 0.03106, 0.01542),
    (-0.03826, 0.20751, 0.00003),
    (0.00553408, 0.00006822, 0.11927695),
    (0.00005483, 0.02886286, 0.00148493),
    (-0.00005923, -0.01686123, 0.02419052),
    (0.00014836, 0.00007252, -0.00335185),
]
INERTIA = [
    (0.13488033, 0.11328369, 0.09046330, -0.00213041, -0.00012485, 0.00068555),
    (0.02140958, 0.01377875, 0.01558906, 0.00027172, 0.00002461, -0.00181920),
    (0.05911077, 0.00324550, 0.05927043, -0.00249612, 0.00000738, -0.00001767),
    (0.01067491, 0.01058659, 0.00282036, 0.00004503, -0.00135557, -0.00011002),
    (0.00037112, 0.00019434, 0.00038209, -0.00000008, -0.00000003, -0.00001613),
    (0.00054889, 0.00023846, 0.00045133, 0.00000019, -0.00000010, -0.00004430),
    (0.00003911, 0.00003877, 0.00007614, 0.00000019, 0.0, 0.0),
]
ARMATURE = [0.2052, 0.1888, 0.0669, 0.0346, 0.00323, 0.00323, 0.00032]


def dh_frames(q):
    """World <- DH frame i for i = 0..7 (independent of MuJoCo)."""
    frames = [T_W0.copy()]
    for (a, alpha, d), th in zip(DH, q, strict=False):
        ct, st, ca, sa = np.cos(th), np.sin(th), np.cos(alpha), np.sin(alpha)
        A = np.array(
            [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]]
        )
        frames.append(frames[-1] @ A)
    return frames


def spec_twists():
    """Spatial twists (v, w) from the spec's q = 0 axes (docs/wam.md W2), mapped to the world."""
    axes0 = [(0, 0, 1), (0, 1, 0), (0, 0, 1), (0, 1, 0), (0, 0, 1), (0, 1, 0), (0, 0, 1)]
    points0 = [(0, 0, 0), (0, 0, 0), (0, 0, 0), (0.045, 0, 0.55), (0, 0, 0.55), (0, 0, 0.85), (0, 0, 0.85)]
    R, p = T_W0[:3, :3], T_W0[:3, 3]
    tw = []
    for w0, p0 in zip(axes0, points0, strict=False):
        w = R @ np.array(w0, float)
        pt = R @ np.array(p0, float) + p
        tw.append(np.concatenate([-np.cross(w, pt), w]))
    return np.array(tw)


def independent_mass_matrix_and_gravity(q, g=9.81):
    """Composite sum of link Jacobians from the DH frames (+ armature on the diagonal) and
    the gravity torque dV/dq."""
    frames = dh_frames(q)
    M = np.diag(ARMATURE).astype(float)
    grav = np.zeros(7)
    for i in range(7):
        Ti = frames[i + 1]
        R = Ti[:3, :3]
        c = Ti[:3, :3] @ np.array(COM[i]) + Ti[:3, 3]
        Jv, Jw = np.zeros((3, 7)), np.zeros((3, 7))
        for j in range(i + 1):
            z, o = frames[j][:3, 2], frames[j][:3, 3]
            Jv[:, j] = np.cross(z, c - o)
            Jw[:, j] = z
        ixx, iyy, izz, ixy, ixz, iyz = INERTIA[i]
        I = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        M += MASS[i] * Jv.T @ Jv + Jw.T @ R @ I @ R.T @ Jw
        grav += MASS[i] * g * Jv[2]  # dV/dq with V = sum m g z
    return M, grav


def adjoint(g: np.ndarray) -> np.ndarray:
    """6x6 adjoint of ``g`` acting on twists ``(v, w)``."""
    R, p = g[:3, :3], g[:3, 3]
    ad = np.zeros((6, 6))
    ad[:3, :3] = R
    ad[:3, 3:] = K.skew(p) @ R
    ad[3:, 3:] = R
    return ad


def exp_twist(xi: np.ndarray, theta: float) -> np.ndarray:
    """``exp(xi^ theta)`` of a revolute twist (unit rotation axis), Rodrigues' formula."""
    v, w = np.asarray(xi[:3], float), np.asarray(xi[3:], float)
    W = K.skew(w)
    R = np.eye(3) + np.sin(theta) * W + (1 - np.cos(theta)) * (W @ W)
    g = np.eye(4)
    g[:3, :3] = R
    g[:3, 3] = (np.eye(3) - R) @ np.cross(w, v) + np.outer(w, w) @ v * theta
    return g


class PoEChain:
    """The product-of-exponentials oracle for iorac_mj.kinematics.SiteKinematics:
    ``g(q) = e^{xi_1 q_1} ... e^{xi_n q_n} g(0)`` from spatial twists ``(v, w)`` at q = 0
    and the tool pose ``home`` at q = 0, with the adjoint-formula Jacobians."""

    def __init__(self, twists: np.ndarray, home: np.ndarray):
        self.twists, self.home = twists, home

    def forward(self, q: np.ndarray) -> np.ndarray:
        g = np.eye(4)
        for xi, th in zip(self.twists, q, strict=True):
            g = g @ exp_twist(xi, th)
        return g @ self.home

    def spatial_jacobian(self, q: np.ndarray) -> np.ndarray:
        """(6, n) ``J^s = [xi_1, Ad_{e^{xi_1 q_1}} xi_2, ...]``."""
        J = np.zeros((6, len(self.twists)))
        g = np.eye(4)
        for i, xi in enumerate(self.twists):
            J[:, i] = adjoint(g) @ xi
            g = g @ exp_twist(xi, q[i])
        return J

    def body_jacobian(self, q: np.ndarray) -> np.ndarray:
        """(6, n) ``J^b = Ad_{g^-1} J^s``."""
        return adjoint(K.inverse_transform(self.forward(q))) @ self.spatial_jacobian(q)


def potential(q, g=9.81):
    frames = dh_frames(q)
    return sum(
        MASS[i] * g * (frames[i + 1][:3, :3] @ np.array(COM[i]) + frames[i + 1][:3, 3])[2] for i in range(7)
    )


@pytest.fixture(scope="module")
def kin(wam_model):
    return K.SiteKinematics(wam_model, wam.TOOL_SITE)


def random_q(rng, shrink=1.0):
    mid = 0.5 * (wam.JOINT_LOWER + wam.JOINT_UPPER)
    half = 0.5 * (wam.JOINT_UPPER - wam.JOINT_LOWER) * shrink
    return rng.uniform(mid - half, mid + half)


# ---- model and parameter sets ---------------------------------------------------------
def test_xml_carries_the_nominal_set_and_home_pose(wam_model):
    raw = mujoco.MjModel.from_xml_path(str(wam.MODEL_XML))
    ids = [raw.body(n).id for n in wam.LINK_NAMES]
    np.testing.assert_allclose(raw.body_mass[ids], MASS, rtol=0, atol=1e-12)
    np.testing.assert_allclose(raw.dof_armature, ARMATURE, atol=1e-12)
    np.testing.assert_allclose(raw.jnt_range[:, 0], [-2.6, -2.0, -2.8, -0.9, -4.76, -1.6, -3.0])
    np.testing.assert_allclose(raw.actuator_ctrlrange[:, 1], [62.6, 84.2, 50.1, 26.8, 6.9, 6.9, 1.36])
    for name in ("body_mass", "body_ipos", "body_inertia", "body_iquat", "dof_armature", "dof_damping"):
        np.testing.assert_allclose(getattr(wam_model, name), getattr(raw, name), atol=1e-15, err_msg=name)
    data = mujoco.MjData(wam_model)
    mujoco.mj_forward(wam_model, data)
    sid = wam_model.site(wam.TOOL_SITE).id
    np.testing.assert_allclose(data.site_xpos[sid], G_ST0[:3, 3], atol=1e-12)
    np.testing.assert_allclose(data.site_xmat[sid].reshape(3, 3), G_ST0[:3, :3], atol=1e-12)
    assert wam_model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT


def test_spec_reference_values(wam_model):
    """docs/wam.md W6 mass-matrix diagonal at q = 0 and docs/wam.md W12 gravity torques (no armature needed)."""
    data = mujoco.MjData(wam_model)
    mujoco.mj_forward(wam_model, data)
    M = np.zeros((7, 7))
    mujoco.mj_fullM(wam_model, data, M)
    np.testing.assert_allclose(
        np.diag(M), [0.345, 2.074, 0.074, 0.161, 0.0041, 0.0040, 0.00039], rtol=5e-3, atol=5e-5
    )
    table = {
        (0, 0, 0, 0, 0, 0, 0): (0, -0.147, 0, 1.212, 0, 0, 0),
        (0, np.pi / 2, 0, 0, 0, 0, 0): (0, -27.960, -0.060, -5.057, -0.062, -0.140, 0),
        (0, -2, 0, 3.13, 0, 0, 0): (0, 17.335, 0.055, -4.056, -0.056, -0.126, 0),
        (0, np.pi / 4, 0, np.pi / 2, 0, np.pi / 4, 0): (0, -21.490, -0.043, -4.334, -0.044, 0, 0),
    }
    for q, tau in table.items():
        data.qpos[:] = q
        data.qvel[:] = 0
        mujoco.mj_forward(wam_model, data)
        np.testing.assert_allclose(data.qfrc_bias, tau, atol=1.5e-3)


def test_test_set_is_a_seeded_bounded_perturbation():
    a, b = wam.make_test_set(), wam.make_test_set()
    assert a == b
    c = wam.make_test_set(seed=wam.TEST_SEED + 1)
    assert c != a
    for la, ln in zip(a.links, wam.NOMINAL.links, strict=False):
        r = la.mass / ln.mass
        assert 0.85 <= r <= 1.15
        ratio = np.asarray(la.inertia)[:3] / np.asarray(ln.inertia)[:3]
        assert np.allclose(ratio, ratio[0]) and 0.85 <= ratio[0] <= 1.15
        com_ratio = np.asarray(la.com) / np.asarray(ln.com)
        assert np.all((com_ratio >= 0.85) & (com_ratio <= 1.15))
    arm = np.asarray(a.armature) / np.asarray(wam.NOMINAL.armature)
    assert np.all((arm >= 0.85) & (arm <= 1.15)) and not np.allclose(arm, 1)
    m = wam.load(a)
    np.testing.assert_allclose(m.dof_armature, a.armature)
    np.testing.assert_allclose(m.dof_damping, a.damping)
    np.testing.assert_allclose(m.body_mass[m.body("link4").id], a.links[3].mass)


def test_invalid_parameters_name_the_field():
    import dataclasses

    bad = dataclasses.replace(
        wam.NOMINAL, links=(wam.LinkInertial(-1.0, (0, 0, 0), (1, 1, 1, 0, 0, 0)),) + wam.NOMINAL.links[1:]
    )
    with pytest.raises(ConfigError, match=r"links\[0\] \(link1\)\.mass"):
        wam.load(bad)
    bad = dataclasses.replace(wam.NOMINAL, damping=(1.0, -2.0, 0, 0, 0, 0, 0))
    with pytest.raises(ConfigError, match=r"damping\[1\] \(j2\)"):
        bad.validate()
    bad = dataclasses.replace(
        wam.NOMINAL, links=(wam.LinkInertial(1.0, (0, 0, 0), (1, 1, 5, 0, 0, 0)),) + wam.NOMINAL.links[1:]
    )
    with pytest.raises(ConfigError, match="triangle"):
        bad.validate()
    with pytest.raises(ConfigError, match="unknown WAM parameter set"):
        wam.parameter_set("real")


def test_scene_adds_no_dynamics(wam_model):
    scene = wam.load(wam.NOMINAL, scene=True)
    assert scene.camera("study").id >= 0
    d1, d2 = mujoco.MjData(wam_model), mujoco.MjData(scene)
    rng = np.random.default_rng(15)
    M1, M2 = np.zeros((7, 7)), np.zeros((7, 7))
    for d in (d1, d2):
        d.qpos[:] = random_q(rng) if d is d1 else d1.qpos
        d.qvel[:] = 0.3
    for m, d, M in ((wam_model, d1, M1), (scene, d2, M2)):
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M)
    np.testing.assert_array_equal(M1, M2)
    np.testing.assert_array_equal(d1.qfrc_bias, d2.qfrc_bias)


JOINT_LIMITS = ([-2.6, -2.0, -2.8, -0.9, -4.76, -1.6, -3.0], [2.6, 2.0, 2.8, 3.1, 1.24, 1.6, 3.0])
TORQUE = [62.6, 84.2, 50.1, 26.8, 6.9, 6.9, 1.36]
DAMPING = [1.27, 1.15, 0.41, 0.23, 0.016, 0.016, 0.0027]


def test_python_reads_the_nominal_set_and_limits_from_the_xml():
    """NOMINAL, the joint and torque limits (read from wam.xml) are the spec's numbers."""
    assert wam.DEFAULT_PARAMETERS is wam.NOMINAL
    for link, mass, com, inertia in zip(wam.NOMINAL.links, MASS, COM, INERTIA, strict=True):
        assert link.mass == mass and link.com == com and link.inertia == inertia
    assert wam.NOMINAL.armature == tuple(ARMATURE) and wam.NOMINAL.damping == tuple(DAMPING)
    assert wam.NOMINAL.frictionloss == (0.0,) * 7
    np.testing.assert_array_equal(wam.JOINT_LOWER, JOINT_LIMITS[0])
    np.testing.assert_array_equal(wam.JOINT_UPPER, JOINT_LIMITS[1])
    np.testing.assert_array_equal(wam.TORQUE_LIMITS, TORQUE)
    assert wam.TEST == wam.make_test_set() == wam.parameter_set("test") != wam.NOMINAL


def test_home_keyframe_and_plant_reset(wam_model):
    """``home`` is q = 0 (tool at g_st(0)); the plant resets to it unless given q0 and
    builds its model from params or steps a given one; ``path_start`` is the study's path
    start pose."""
    from iorac_mj.scenarios.wam import WamConfig

    home = wam_model.key(wam.HOME_KEY)
    np.testing.assert_array_equal(home.qpos, np.zeros(7))
    np.testing.assert_array_equal(home.qvel, np.zeros(7))
    np.testing.assert_array_equal(wam_model.key("path_start").qpos, WamConfig().path_start_q)
    data = mujoco.MjData(wam_model)
    mujoco.mj_resetDataKeyframe(wam_model, data, home.id)
    mujoco.mj_forward(wam_model, data)
    sid = wam_model.site(wam.TOOL_SITE).id
    np.testing.assert_allclose(data.site_xpos[sid], wam.HOME_POSE[:3, 3], atol=1e-12)
    np.testing.assert_allclose(data.site_xmat[sid].reshape(3, 3), wam.HOME_POSE[:3, :3], atol=1e-12)
    plant = wam.WamPlant(wam.TEST)
    plant.apply(np.full(7, 0.5))
    plant.step()
    plant.reset()
    np.testing.assert_array_equal(plant.data.qpos, home.qpos)
    np.testing.assert_array_equal(plant.data.qvel, np.zeros(7))
    assert plant.data.time == 0.0 and np.all(plant.data.ctrl == 0.0)
    assert plant.params is wam.TEST
    np.testing.assert_array_equal(plant.model.body_mass, wam.load(wam.TEST).body_mass)
    q0 = np.linspace(-0.5, 0.5, 7)
    given = wam.WamPlant(model=wam_model, q0=q0)
    given.reset()
    np.testing.assert_array_equal(given.data.qpos, q0)
    assert given.model is wam_model and given.params is None
    with pytest.raises(ConfigError, match="not both"):
        wam.WamPlant(wam.TEST, model=wam_model)
    with pytest.raises(ConfigError, match="not both"):
        wam.WamPlant(model=wam_model, scene=True)
    spec = wam.build_spec()
    spec.delete(spec.key(wam.HOME_KEY))
    with pytest.raises(ConfigError, match="keyframe"):
        wam.WamPlant(model=spec.compile())


def test_actuators_follow_the_joint_motor_pattern(wam_model):
    names = tuple(wam_model.actuator(i).name for i in range(wam_model.nu))
    assert names == wam.ACTUATOR_NAMES == tuple(f"j{i}_motor" for i in range(1, 8))
    for i, joint in enumerate(wam.JOINT_NAMES):
        assert wam_model.actuator_trnid[i, 0] == wam_model.joint(joint).id
    np.testing.assert_array_equal(wam_model.actuator_ctrlrange[:, 1], TORQUE)


def test_controller_model_is_a_fresh_nominal_model(wam_model):
    a, b = wam.load_controller_model(), wam.load_controller_model(timestep=0.001)
    assert a is not b and b.opt.timestep == 0.001 and a.opt.timestep == wam_model.opt.timestep
    for name in ("body_mass", "body_ipos", "body_inertia", "body_iquat", "dof_armature", "dof_damping"):
        np.testing.assert_array_equal(getattr(a, name), getattr(wam_model, name), err_msg=name)
        np.testing.assert_array_equal(getattr(b, name), getattr(wam_model, name), err_msg=name)


# ---- kinematics -----------------------------------------------------------------------
def test_poe_with_spec_twists_equals_mujoco_site(kin):
    chain = PoEChain(spec_twists(), G_ST0)
    rng = np.random.default_rng(11)
    for _ in range(20):
        q = random_q(rng)
        np.testing.assert_allclose(chain.forward(q), kin.pose(q), atol=1e-12)
        np.testing.assert_allclose(dh_frames(q)[-1], kin.pose(q), atol=1e-12)


def test_jacobians_agree_with_the_poe_adjoint_formula(kin):
    chain = PoEChain(spec_twists(), G_ST0)
    rng = np.random.default_rng(12)
    for _ in range(10):
        q = random_q(rng)
        np.testing.assert_allclose(kin.spatial_jacobian(q), chain.spatial_jacobian(q), atol=1e-12)
        np.testing.assert_allclose(kin.body_jacobian(q), chain.body_jacobian(q), atol=1e-12)
        # body twist from a finite difference of the pose: g^-1 dg = (J^b dq)^
        dq = rng.normal(size=7) * 1e-6
        dg = K.inverse_transform(kin.pose(q)) @ kin.pose(q + dq)
        xi = K.log_transform(dg)
        np.testing.assert_allclose(xi, kin.body_jacobian(q) @ dq, atol=1e-11)


@pytest.mark.parametrize("method", ["lm", "dls"])
def test_ik_reaches_random_targets(kin, method):
    rng = np.random.default_rng(13)
    for _ in range(6):
        q_true = random_q(rng, 0.8)
        target = kin.pose(q_true)
        start = np.clip(q_true + rng.normal(0, 0.4, 7), wam.JOINT_LOWER, wam.JOINT_UPPER)
        res = K.solve_ik(kin, target, start, method=method)
        assert np.all(res.q >= wam.JOINT_LOWER) and np.all(res.q <= wam.JOINT_UPPER)
        dp, dr = K.pose_error(target, kin.pose(res.q))
        assert dp < 1e-6 and dr < 1e-6


def test_ik_reports_unreachable_targets(kin):
    far = G_ST0.copy()
    far[:3, 3] = [0.61, 0.72 + 1.5, 1.5]  # 1.5 m from the shoulder, reach is ~0.91 m
    with pytest.raises(K.UnreachableTargetError, match="could not reach"):
        K.solve_ik(kin, far, np.zeros(7), restarts=1, max_iterations=100)


def test_path_to_trajectory_is_consistent_and_checks_limits(kin):
    q0 = np.array([0.0, 0.6, 0.0, 1.7, 0.0, 0.8, 0.0])
    g0 = kin.pose(q0)
    tk = np.linspace(0, 2.0, 21)
    poses = []
    for s in np.sin(np.pi * tk / 2.0) ** 2:
        g = g0.copy()
        g[:3, 3] += [0.1 * s, 0.0, -0.05 * s]
        poses.append(g)
    t = np.linspace(0, 2.0, 2001)
    traj, q_knots = K.path_to_joint_trajectory(kin, tk, poses, q0, t)
    for k in range(0, 21, 5):  # the spline passes through the IK samples
        np.testing.assert_allclose(K.pose_error(poses[k], kin.pose(traj.spline(tk[k])))[0], 0, atol=1e-8)
    # qd and qdd are the derivatives of q (central differences)
    dt = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(traj.q, dt, axis=0)[1:-1], traj.qd[1:-1], atol=2e-5)
    np.testing.assert_allclose(np.gradient(traj.qd, dt, axis=0)[2:-2], traj.qdd[2:-2], atol=5e-3)
    np.testing.assert_allclose(traj.qd[0], 0, atol=1e-12)
    with pytest.raises(ConfigError, match="violates the limit of j2"):
        traj.check_limits(wam.JOINT_LOWER, np.array([2.6, 0.5, 2.8, 3.1, 1.24, 1.6, 3.0]), wam.JOINT_NAMES)
    far = [g.copy() for g in poses]
    far[10][:3, 3] += [0, 2.0, 0]
    with pytest.raises(K.UnreachableTargetError, match="path point 10"):
        K.path_to_joint_trajectory(kin, tk, far, q0, t)


# ---- dynamics -------------------------------------------------------------------------
def test_mass_matrix_and_gravity_against_independent_dh_computation(wam_model):
    data = mujoco.MjData(wam_model)
    M = np.zeros((7, 7))
    rng = np.random.default_rng(14)
    for _ in range(10):
        q = random_q(rng)
        data.qpos[:] = q
        data.qvel[:] = 0
        mujoco.mj_forward(wam_model, data)
        mujoco.mj_fullM(wam_model, data, M)
        M_ref, g_ref = independent_mass_matrix_and_gravity(q)
        np.testing.assert_allclose(M, M_ref, atol=1e-10)
        np.testing.assert_allclose(data.qfrc_bias, g_ref, atol=1e-10)
        # gravity = gradient of the potential energy (central differences)
        eps = 1e-6
        grad = np.array([(potential(q + eps * e) - potential(q - eps * e)) / (2 * eps) for e in np.eye(7)])
        np.testing.assert_allclose(data.qfrc_bias, grad, atol=1e-7)


# ---- visual meshes ----------------------------------------------------------------------
def test_meshes_are_watertight_and_committed_files_match(tmp_path):
    from iorac_mj.assets import meshes, wam_meshes
    from iorac_mj.paths import STL_DIR

    built = wam_meshes.build()
    assert set(built) == {"wam_base"} | {f"wam_link{i}" for i in range(1, 8)}
    for name, mesh in built.items():
        assert meshes.is_watertight(mesh), name
        assert mesh.signed_volume() > 0, name
        committed = (STL_DIR / f"{name}.stl").read_bytes()
        fresh = meshes.write_stl(tmp_path / f"{name}.stl", mesh, header=f"iorac_mj {name}").read_bytes()
        assert committed == fresh, (
            f"{name}.stl differs from the generator (python -m iorac_mj.assets.meshes --robot wam)"
        )
    # the upper-arm tube spans the shoulder-elbow offset of the DH table (d3 = 0.55 m)
    lo, hi = built["wam_link3"].bounds()
    assert lo[1] < 0.0 and hi[1] > 0.40
    # the forearm tube reaches towards the wrist centre (d5 = 0.30 m)
    assert built["wam_link4"].bounds()[1, 2] > 0.24
