"""The consistent uncertain bodies of the rigid Arm4D plant (iorac_mj/dynamics/consistent.py,
docs/arm4d.md A13), checked against independent computations: the rigid MuJoCo plant's own
M, bias, passive and actuator forces at θ*, MuJoCo's inverse dynamics of a random rigid
body welded to a link (the regressor), direct sums over point clouds (the representation
and the pseudo-inertia), a numerical rank and null space (the identifiable quantities), an
SLSQP solution (the pseudo-inertia projection), closed loops (consistent estimates,
determinism, tracking with the exact model) and the command line's refusal of
``--uncertain-body consistent`` with the original plant."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.optimize import minimize

from iorac_mj.dynamics.consistent import (
    pseudo_inertia,
    pseudo_inertia_basis,
    representation_matrix,
    standard_parameters,
    tensor_from_vector,
    vector_from_tensor,
)
from iorac_mj.robots import arm4d
from iorac_mj.robots.arm4d import identifiable as arm4d_ident
from iorac_mj.scenarios.arm4d import ROBUST_BOUNDS, Arm4DConfig, reference_for, robust_projection, run_one
from iorac_mj.sim import sample_count

ROOT = Path(__file__).resolve().parents[1]
CASES = ("link4", "link34")
N_BODIES = {"link4": 1, "link34": 2}


# ---------------------------------------------------------------------------------------
# helpers (independent of the code under test)
# ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def kin_model() -> mujoco.MjModel:
    """The controller's kinematic model (the original plant: same kinematics as the rigid one)."""
    return arm4d.load()


def _model(kin_model, case: str, fidelity: str = "corrected", **kw):
    return arm4d.build_controller_model(kin_model, case, fidelity, "rigid", uncertain_body="consistent", **kw)


def _states(rng: np.random.Generator, n: int):
    """n random (q, q̇, q̈) [rad, rad/s, rad/s²]."""
    for _ in range(n):
        yield rng.uniform(-np.pi, np.pi, 4), rng.normal(0.0, 2.0, 4), rng.normal(0.0, 5.0, 4)


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _point_inertia(v: np.ndarray) -> np.ndarray:
    """Inertia about the origin of a unit point mass at v, from its definition −[v]×[v]×."""
    return -_skew(v) @ _skew(v)


def _cloud_parameters(masses: np.ndarray, points: np.ndarray) -> np.ndarray:
    """θ_b of point masses by direct summation: (Σ m_i, Σ m_i x_i, Σ m_i (−[x_i]×²))."""
    I = sum(m * _point_inertia(x) for m, x in zip(masses, points, strict=True))
    h = masses @ points
    return np.concatenate([[masses.sum()], h, [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]])


def _random_cloud(rng: np.random.Generator, k: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """k positive masses [kg] at random points [m] (a non-degenerate cloud)."""
    return rng.uniform(0.1, 1.0, k), rng.normal(0.0, 0.12, (k, 3)) + rng.uniform(-0.15, 0.15, 3)


def _body_min_eigenvalues(theta: np.ndarray) -> np.ndarray:
    """Smallest eigenvalue of each body's pseudo-inertia (10 parameters per body)."""
    theta = np.asarray(theta, float)
    return np.array([np.linalg.eigvalsh(pseudo_inertia(th))[0] for th in theta.reshape(-1, 10)])


def _linear_rows_hold(theta: np.ndarray, tol: float = 1e-9) -> bool:
    """m ≤ m_max and m r² ≥ ½ tr I_O for every body (docs/arm4d.md A13.4), written out."""
    r2, m_max = ROBUST_BOUNDS["r_gyr"] ** 2, ROBUST_BOUNDS["m_max"]
    ok = True
    for th in np.asarray(theta, float).reshape(-1, 10):
        ok &= th[0] <= m_max + tol and th[0] * r2 - 0.5 * th[4:7].sum() >= -tol
    return bool(ok)


# ---------------------------------------------------------------------------------------
# θ* makes the controller model the rigid plant
# ---------------------------------------------------------------------------------------
def test_the_rigid_plant_is_what_the_model_assumes(arm4d_rigid_model):
    """Ordinary gravity (−z, 9.81), joint damping 0.01, no armature, friction, stiffness or
    gravity compensation, four direct motors (gear 1) on j1..j4."""
    m = arm4d_rigid_model
    np.testing.assert_array_equal(m.opt.gravity, [0.0, 0.0, -arm4d.DEFAULT_PARAMETERS.gravity])
    assert arm4d.DEFAULT_PARAMETERS.gravity == 9.81
    np.testing.assert_array_equal(m.dof_damping, np.full(4, 0.01))
    for arr in (m.dof_armature, m.dof_frictionloss, m.jnt_stiffness, m.body_gravcomp):
        assert not np.any(arr)
    np.testing.assert_array_equal(m.actuator_gear[:, 0], np.ones(4))
    np.testing.assert_array_equal(m.actuator_trnid[:, 0], np.arange(4))


@pytest.mark.parametrize("fidelity", arm4d.FIDELITIES)
@pytest.mark.parametrize("case", CASES)
def test_theta_star_gives_the_rigid_plants_terms(kin_model, arm4d_rigid_model, rel_err, case, fidelity):
    """With θ* the model's M, weights and damping equal the rigid plant's mj_fullM, static
    qfrc_bias and qfrc_passive to 1e-12 at random states (either fidelity); with the exact
    J̇ (``corrected``) also C q̇ (both factorisations) − Q_g = qfrc_bias, the compensation at
    (q̇, q̈) = mj_inverse's qfrc_inverse, and forward dynamics with u = ctrl = qfrc_actuator
    gives MuJoCo's qacc. ``original`` (J̇ by a forward difference of step h = 2 ms): C q̇ to
    first order in h (≈ 5h relative; h/100 gives 1/100 of the error)."""
    plant = arm4d_rigid_model
    model = _model(kin_model, case, fidelity)
    # original fidelity: the same model with a 100 times smaller difference step
    fine = _model(kin_model, case, fidelity, timestep=arm4d.TIMESTEP / 100)
    for m in (model, fine):
        m.set_parameters(arm4d.theta_star(case, "consistent"))
    assert model.input_matrix() is None  # generalized force = u
    data, static = mujoco.MjData(plant), mujoco.MjData(plant)
    rng = np.random.default_rng(11)
    for q, qd, qdd in _states(rng, 20):
        u = rng.normal(0.0, 20.0, 4)
        data.qpos[:], data.qvel[:], data.ctrl[:] = q, qd, u
        mujoco.mj_forward(plant, data)
        M = np.zeros((4, 4))
        mujoco.mj_fullM(plant, data, M)
        static.qpos[:], static.qvel[:] = q, 0.0
        mujoco.mj_forward(plant, static)
        model.update(q, qd)
        gravity = model.chain.gravity_force()
        assert rel_err(model.mass_matrix(), M) < 1e-12
        assert rel_err(-gravity, static.qfrc_bias) < 1e-12
        np.testing.assert_allclose(data.qfrc_passive, -0.01 * qd, rtol=1e-14, atol=1e-16)
        assert rel_err(model.chain.damping_force(), data.qfrc_passive) < 1e-12
        assert rel_err(model.generalized_force(), data.qfrc_passive - static.qfrc_bias) < 1e-12
        np.testing.assert_allclose(data.qfrc_actuator, u, rtol=1e-14, atol=1e-14)  # input: identity
        fine.update(q, qd)
        for factorization in ("consistent", "original"):  # C q̇ does not depend on it
            bias = model.coriolis_matrix(factorization) @ qd - gravity
            bias_fine = fine.coriolis_matrix(factorization) @ qd - gravity
            if fidelity == "corrected":
                assert rel_err(bias, data.qfrc_bias) < 1e-12, factorization
                assert rel_err(bias_fine, data.qfrc_bias) < 1e-12, factorization
            else:
                assert rel_err(bias, data.qfrc_bias) < 25 * arm4d.TIMESTEP, factorization
                assert rel_err(bias_fine, data.qfrc_bias) < 0.25 * arm4d.TIMESTEP, factorization
        if fidelity != "corrected":
            continue
        qacc = np.linalg.solve(
            model.mass_matrix(), u - model.coriolis_matrix() @ qd + model.generalized_force()
        )
        assert rel_err(qacc, data.qacc) < 1e-10
        data.qacc[:] = qdd
        mujoco.mj_inverse(plant, data)
        assert rel_err(model.compensation(qd, qdd), data.qfrc_inverse) < 1e-12


# ---------------------------------------------------------------------------------------
# the regressor
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("case", CASES)
def test_compensation_is_linear_in_theta_through_the_regressor(kin_model, rel_err, case):
    """compensation(θ) − compensation(0) = Φ(ζ, ζ̇)ᵀ θ for random θ, ζ, ζ̇ (consistent
    factorisation, exact J̇)."""
    model = _model(kin_model, case)
    rng = np.random.default_rng(12)
    n = 10 * N_BODIES[case]
    for q, qd, _ in _states(rng, 15):
        theta = rng.normal(0.0, 1.0, n)
        zeta, zeta_dot = rng.normal(0.0, 2.0, 4), rng.normal(0.0, 5.0, 4)
        model.set_parameters(theta)
        model.update(q, qd)
        with_theta = model.compensation(zeta, zeta_dot)
        Phi = model.regressor(zeta, zeta_dot)
        model.set_parameters(np.zeros(n))
        model.update(q, qd)
        without = model.compensation(zeta, zeta_dot)
        assert Phi.shape == (n, 4)
        assert rel_err(Phi.T @ theta, with_theta - without) < 1e-11
        np.testing.assert_array_equal(model.regressor(zeta, zeta_dot), Phi)  # θ-independent


def _numpy_regressor(model, zeta: np.ndarray, zeta_dot: np.ndarray) -> np.ndarray:
    """The readable oracle of the compiled regressor (docs/arm4d.md A13.2), with every
    Jacobian from mj_jac / mj_jacDot at the representation points and frame origins."""
    ch = model.chain
    m, d = ch.model, ch.data
    mujoco.mj_comVel(m, d)
    g = ch.gravity
    basis = [np.diag(e) for e in np.eye(3)]
    for r, c in ((0, 1), (0, 2), (1, 2)):
        E = np.zeros((3, 3))
        E[r, c] = E[c, r] = 1.0
        basis.append(E)
    out = []
    for spec, T in zip(model.uncertain, model.representation, strict=True):
        R = d.xmat[spec.body_id].reshape(3, 3)
        rows = []
        for v in np.asarray(spec.points, float):
            point = d.xpos[spec.body_id] + R @ v
            jp, jr, jpd, jrd = (np.zeros((3, 4)) for _ in range(4))
            mujoco.mj_jac(m, d, jp, jr, point, spec.body_id)
            mujoco.mj_jacDot(m, d, jpd, jrd, point, spec.body_id)
            rows.append(jp.T @ (jp @ zeta_dot + jpd @ zeta) + g * jp[2])
        jp, jr, jpd, jrd = (np.zeros((3, 4)) for _ in range(4))
        mujoco.mj_jac(m, d, jp, jr, d.xpos[spec.body_id], spec.body_id)
        mujoco.mj_jacDot(m, d, jpd, jrd, d.xpos[spec.body_id], spec.body_id)
        w = jr @ ch.qd
        for E in basis:
            Ew = R @ E @ R.T
            rows.append(jr.T @ (Ew @ (jr @ zeta_dot + jrd @ zeta)) + jr.T @ _skew(w) @ Ew @ jr @ zeta)
        out.append(T.T @ np.array(rows))
    return np.vstack(out)


@pytest.mark.parametrize("case", CASES)
def test_the_compiled_kernels_equal_their_numpy_oracle(kin_model, rel_err, case):
    """The consistent-body kernels of iorac_mj/kernels/iorac_chain.py: the regressor equals the NumPy
    oracle above (exact J̇) and set_parameters leaves the chain with the masses, tensors and
    loads that the representation T θ_b gives, summed per mass point."""
    model = _model(kin_model, case)
    rng = np.random.default_rng(21)
    n = 10 * N_BODIES[case]
    for q, qd, _ in _states(rng, 8):
        model.set_parameters(rng.normal(0.0, 1.0, n))
        model.update(q, qd)
        zeta, zeta_dot = rng.normal(0.0, 2.0, 4), rng.normal(0.0, 5.0, 4)
        assert rel_err(model.regressor(zeta, zeta_dot), _numpy_regressor(model, zeta, zeta_dot)) < 1e-12
    a = model.chain.arrays
    theta = rng.normal(0.0, 1.0, n)
    model.set_parameters(theta)
    for b, T in enumerate(model.representation):
        rep = T @ theta[10 * b : 10 * b + 10]
        names = [t.name for t in model.chain.terms]
        for i in range(4):
            assert a.term_mass[names.index(f"uncertain{b}_p{i + 1}")] == pytest.approx(rep[i], abs=1e-15)
            loads = [p.name for p in model.chain.loads]
            assert a.load_mass[loads.index(f"uncertain{b}_w{i + 1}")] == pytest.approx(rep[i], abs=1e-15)
        np.testing.assert_allclose(
            a.term_inertia[names.index(f"uncertain{b}_I")], tensor_from_vector(rep[4:])
        )
    summed_mass = np.zeros_like(a.mass_point_mass)
    summed_inertia = np.zeros_like(a.mass_point_inertia)
    for t in range(len(a.term_mass)):
        summed_mass[a.term_slot[t]] += a.term_mass[t]
        summed_inertia[a.term_slot[t]] += a.term_inertia[t]
    np.testing.assert_allclose(a.mass_point_mass, summed_mass, rtol=0, atol=1e-14)
    np.testing.assert_allclose(a.mass_point_inertia, summed_inertia, rtol=0, atol=1e-14)


def _rigid_plant_with_extra_body(link: int, rng: np.random.Generator) -> tuple[mujoco.MjModel, np.ndarray]:
    """The rigid plant with a random rigid body (a point cloud's mass, COM and inertia)
    welded to ``link`` at a random pose, and that body's θ_b in the link frame by direct
    summation over the cloud."""
    spec = arm4d.build_spec(plant="rigid")
    masses, points = _random_cloud(rng)
    m, c = masses.sum(), masses @ points / masses.sum()
    I_c = sum(mi * _point_inertia(x - c) for mi, x in zip(masses, points, strict=True))
    pos = rng.uniform(-0.1, 0.1, 3)
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    child = spec.body(f"link{link}").add_body(name="extra", pos=pos, quat=quat)
    child.explicitinertial = True
    child.mass = m
    child.ipos = c
    child.iquat = [1.0, 0.0, 0.0, 0.0]
    child.fullinertia = [I_c[0, 0], I_c[1, 1], I_c[2, 2], I_c[0, 1], I_c[0, 2], I_c[1, 2]]
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, quat)
    points_in_link = pos + points @ R.reshape(3, 3).T
    return spec.compile(), _cloud_parameters(masses, points_in_link)


@pytest.mark.parametrize(("case", "link"), [("link4", 4), ("link34", 4), ("link34", 3)])
def test_regressor_is_mujocos_inverse_dynamics_of_a_welded_rigid_body(
    kin_model, arm4d_rigid_model, rel_err, case, link
):
    """Φ(q̇, q̈)ᵀ θ with θ_b of a random rigid body on ``link`` (zero for the other body) equals
    the change of mj_inverse's qfrc_inverse when MuJoCo gets that body as a child of the
    link: M q̈ + C q̇ + g of the body, with gravity (also alone, at rest)."""
    rng = np.random.default_rng(13 + link)
    extended, theta_b = _rigid_plant_with_extra_body(link, rng)
    assert extended.nbody == arm4d_rigid_model.nbody + 1
    bodies = (4,) if case == "link4" else (3, 4)
    theta = np.zeros(10 * len(bodies))
    k = bodies.index(link)
    theta[10 * k : 10 * k + 10] = theta_b
    model = _model(kin_model, case)
    base, data = mujoco.MjData(arm4d_rigid_model), mujoco.MjData(extended)
    states = list(_states(rng, 12)) + [(rng.uniform(-np.pi, np.pi, 4), np.zeros(4), np.zeros(4))]
    for q, qd, qdd in states:
        for m, d in ((arm4d_rigid_model, base), (extended, data)):
            d.qpos[:], d.qvel[:], d.qacc[:] = q, qd, qdd
            mujoco.mj_inverse(m, d)
        difference = data.qfrc_inverse - base.qfrc_inverse
        model.update(q, qd)
        assert np.abs(difference).max() > 0.05
        assert rel_err(model.regressor(qd, qdd).T @ theta, difference) < 1e-10


# ---------------------------------------------------------------------------------------
# representation and pseudo-inertia
# ---------------------------------------------------------------------------------------
def test_representation_matrix_reproduces_the_standard_parameters():
    """(p, ΔI) = T θ_b: Σ p = m, Σ p v = h, Σ p (−[v]×²) + ΔI = I_O, for random points and θ_b;
    coplanar, collinear and repeated points are refused."""
    rng = np.random.default_rng(14)
    for _ in range(20):
        V = rng.normal(0.0, 0.2, (4, 3))
        assert abs(np.linalg.det(np.vstack([np.ones(4), V.T]))) > 1e-6
        theta_b = rng.normal(0.0, 1.0, 10)
        rep = representation_matrix(V) @ theta_b
        p, dI = rep[:4], tensor_from_vector(rep[4:])
        np.testing.assert_allclose(p.sum(), theta_b[0], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(p @ V, theta_b[1:4], rtol=1e-12, atol=1e-12)
        I = sum(pi * _point_inertia(v) for pi, v in zip(p, V, strict=True)) + dI
        expected = np.array([theta_b[[4, 7, 8]], theta_b[[7, 5, 9]], theta_b[[8, 9, 6]]])
        np.testing.assert_allclose(I, expected, rtol=0, atol=1e-12 * np.abs(theta_b).max())
        np.testing.assert_allclose(dI, dI.T, atol=0)
    for degenerate in (
        [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.3, 0.7, 0]],  # coplanar (z = 0)
        [[0.1, 0.2, 0.3], [0.2, 0.4, 0.6], [0.3, 0.6, 0.9], [0.4, 0.8, 1.2]],  # collinear
        [[0.1, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]],  # a repeated point
    ):
        with pytest.raises(ValueError, match="affinely independent"):
            representation_matrix(np.array(degenerate, float))


def test_tensor_vector_order_is_fullinertia():
    """(Ixx, Iyy, Izz, Ixy, Ixz, Iyz) ↔ the symmetric tensor, both ways."""
    v = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    T = np.array([[1.0, 4.0, 5.0], [4.0, 2.0, 6.0], [5.0, 6.0, 3.0]])
    np.testing.assert_array_equal(tensor_from_vector(v), T)
    np.testing.assert_array_equal(vector_from_tensor(T), v)


def test_pseudo_inertia_of_point_clouds_and_of_theta_star():
    """For point clouds (positive masses) θ_b by direct summation gives J = Σ m_i [x; 1][x; 1]ᵀ
    ⪰ 0 (also through the basis, and standard_parameters of the cloud's mass, COM and COM
    inertia is that θ_b); a tensor breaking the triangle inequality gives a negative
    eigenvalue; both θ* bodies are strictly inside."""
    rng = np.random.default_rng(15)
    basis = pseudo_inertia_basis()
    assert basis.shape == (10, 4, 4)
    for k in (1, 2, 3, 6, 20):
        for _ in range(5):
            masses, points = _random_cloud(rng, k)
            theta_b = _cloud_parameters(masses, points)
            X = np.hstack([points, np.ones((k, 1))])
            J_direct = (masses[:, None] * X).T @ X
            J = pseudo_inertia(theta_b)
            np.testing.assert_allclose(J, J_direct, rtol=0, atol=1e-12 * np.abs(J_direct).max())
            np.testing.assert_allclose(np.tensordot(theta_b, basis, axes=1), J, rtol=0, atol=1e-15)
            assert np.linalg.eigvalsh(J)[0] >= -1e-12 * np.abs(J).max()
            if k >= 4:
                assert np.linalg.eigvalsh(J)[0] > 1e-8  # a non-degenerate cloud: definite
            m, c = masses.sum(), masses @ points / masses.sum()
            I_c = sum(mi * _point_inertia(x - c) for mi, x in zip(masses, points, strict=True))
            np.testing.assert_allclose(standard_parameters(m, c, I_c), theta_b, rtol=1e-12, atol=1e-14)
    bad = np.concatenate([[1.0, 0.0, 0.0, 0.0], [1.0, 0.1, 0.1, 0.0, 0.0, 0.0]])  # Ixx > Iyy + Izz
    assert np.linalg.eigvalsh(pseudo_inertia(bad))[0] == pytest.approx(-0.4, abs=1e-14)
    for case in CASES:
        theta = arm4d.theta_star(case, "consistent")
        assert theta.shape == (10 * N_BODIES[case],)
        assert np.all(_body_min_eigenvalues(theta) > 1e-3)


# ---------------------------------------------------------------------------------------
# identifiability
# ---------------------------------------------------------------------------------------
def _stacked_regressor(model, rng: np.random.Generator, n: int) -> np.ndarray:
    rows = []
    for q, qd, qdd in _states(rng, n):
        model.update(q, qd)
        rows.append(model.regressor(qd, qdd).T)
    return np.vstack(rows)


def test_link34_null_directions_and_rank(kin_model, rel_err):
    """link34: Φ(q̇, a)ᵀ n = 0 for the three null directions at random states (and M, Q_g do
    not change along n); the regressor stacked over 100 random states has numerical rank
    17 with exactly those directions as its null space; the identifiable matrix A has rank
    17, A n = 0, and every row of A is in the stacked regressor's row space."""
    model = _model(kin_model, "link34")
    nulls = arm4d_ident.null_directions("link34", "consistent")
    assert sorted(nulls) == ["first_moment_x", "inertia_split", "mass_at_joint4"]
    N = np.array(list(nulls.values()))  # (3, 20)
    rng = np.random.default_rng(16)
    theta_star = arm4d.theta_star("link34", "consistent")
    for q, qd, qdd in _states(rng, 15):
        model.set_parameters(theta_star)
        model.update(q, qd)
        Phi = model.regressor(qd, qdd)
        M, g = model.mass_matrix(), model.chain.gravity_force()
        for name, n in nulls.items():
            assert np.abs(Phi.T @ n).max() < 1e-12 * np.abs(Phi).max() * np.abs(n).max(), name
            model.set_parameters(theta_star + 0.3 * n)
            model.update(q, qd)
            assert rel_err(model.mass_matrix(), M) < 1e-12, name
            assert rel_err(model.chain.gravity_force(), g) < 1e-12, name
            model.set_parameters(theta_star)
    Y = _stacked_regressor(model, rng, 100)
    _, s, Vt = np.linalg.svd(Y)
    assert int(np.sum(s > 1e-10 * s[0])) == 17
    assert s[16] > 1e-3 * s[0] and s[17] < 1e-13 * s[0]  # a clear gap
    kernel = Vt[17:]  # orthonormal basis of the numerical null space
    assert np.linalg.norm(N.T - kernel.T @ (kernel @ N.T)) < 1e-10 * np.linalg.norm(N)
    assert np.linalg.matrix_rank(N) == 3
    names, A = arm4d_ident.identifiable_matrix("link34", "consistent")
    assert A.shape == (17, 20) and len(names) == 17
    assert np.linalg.matrix_rank(A) == 17
    np.testing.assert_allclose(A @ N.T, 0.0, atol=1e-13)
    np.testing.assert_allclose(A @ kernel.T, 0.0, atol=1e-10)


def test_link4_has_no_null_direction(kin_model):
    """link4: no null directions, the stacked regressor and A (10 × 10) have full rank."""
    assert arm4d_ident.null_directions("link4", "consistent") == {}
    s = np.linalg.svd(_stacked_regressor(_model(kin_model, "link4"), np.random.default_rng(17), 100))[1]
    assert s.size == 10 and s[-1] > 1e-3 * s[0]
    names, A = arm4d_ident.identifiable_matrix("link4", "consistent")
    assert A.shape == (10, 10) and len(names) == 10 and np.linalg.matrix_rank(A) == 10


# ---------------------------------------------------------------------------------------
# the pseudo-inertia projection
# ---------------------------------------------------------------------------------------
def test_pseudo_inertia_projection_is_feasible_and_optimal():
    """robust_projection("link34", "consistent") with a diagonal P: 20 infeasible points
    (θ* + noise) come out feasible (every J(θ_b) ⪰ −1e-9, the linear rows) and are fixed
    points to 1e-8, feasible points come back unchanged; for 6 of them no SLSQP solution
    of min (θ − x)ᵀP⁻¹(θ − x) s.t. λ_k(J_b) ≥ ε and the linear rows (started from the
    projection's answer and from the interior point, then moved onto the feasible set) is
    better by more than 1e-6."""
    proj = robust_projection("link34", "consistent")
    theta_star = arm4d.theta_star("link34", "consistent")
    rng = np.random.default_rng(18)
    P = rng.uniform(0.1, 1.0, 20)  # the metric's inverse, diagonal
    basis = pseudo_inertia_basis()
    eps = proj.margin

    def eig_fun(th):
        return np.concatenate([np.linalg.eigvalsh(pseudo_inertia(b)) for b in th.reshape(2, 10)]) - eps

    def eig_jac(th):  # dλ_k/dθ_j = u_kᵀ J_j u_k
        out = np.zeros((8, 20))
        for b, th_b in enumerate(th.reshape(2, 10)):
            U = np.linalg.eigh(pseudo_inertia(th_b))[1]
            out[4 * b : 4 * b + 4, 10 * b : 10 * b + 10] = np.einsum("ik,jil,lk->kj", U, basis, U)
        return out

    constraints = [
        {"type": "ineq", "fun": eig_fun, "jac": eig_jac},
        {"type": "ineq", "fun": lambda th: proj.A @ th - proj.b, "jac": lambda th: proj.A},
    ]

    def ok(th, tol=1e-9):
        return _body_min_eigenvalues(th).min() >= eps - tol and _linear_rows_hold(th)

    def onto_feasible(th):  # bisection towards the interior point (feasible: ε − 1e-9)
        if ok(th):
            return th
        lo, hi = 0.0, 1.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if ok(th + mid * (proj.interior - th)) else (mid, hi)
        return th + hi * (proj.interior - th)

    infeasible = []
    while len(infeasible) < 20:  # nearly every draw (the bodies' smallest eigenvalues are ~1e-3)
        x = theta_star + rng.normal(0.0, 1.0, 20) * (0.5 * np.abs(theta_star) + 0.05)
        if not ok(x, 0.0):
            infeasible.append(x)
    feasible = [theta_star, proj.interior]
    feasible += [theta_star + rng.normal(0.0, 2e-4, 20) for _ in range(8)]
    feasible += [proj.interior + rng.normal(0.0, 2e-3, 20) for _ in range(8)]
    for x in feasible:
        assert ok(x, 0.0)
        np.testing.assert_array_equal(proj(x, P), x)
    for i, x in enumerate(infeasible):
        y = proj(x, P)
        assert _body_min_eigenvalues(y).min() >= -1e-9 and _linear_rows_hold(y), i
        assert np.all(proj.A @ y - proj.b >= -1e-9), i
        # (nearly) a fixed point: an answer left after max_cuts rounds can sit a few 1e-9
        # below ε − tol and then moves by as much
        assert np.abs(proj(y, P) - y).max() < 1e-8, i
        if i >= 6:
            continue
        objective = lambda th, x=x: np.sum((th - x) ** 2 / P)  # noqa: E731
        gradient = lambda th, x=x: 2.0 * (th - x) / P  # noqa: E731
        for start in (y, proj.interior):
            res = minimize(
                objective,
                start,
                jac=gradient,
                constraints=constraints,
                method="SLSQP",
                options={"ftol": 1e-12, "maxiter": 200},
            )
            best = objective(onto_feasible(res.x))
            assert objective(y) <= best * (1.0 + 1e-6), (i, objective(y), best)


# ---------------------------------------------------------------------------------------
# closed loops on the rigid plant
# ---------------------------------------------------------------------------------------
def _run_case(**kw):
    config = Arm4DConfig(scenario="link34", plant="rigid", **kw)
    reference = reference_for(config, sample_count(config.duration, arm4d.TIMESTEP))
    return run_one(config, "iorac", reference, progress=False)


def _run(**kw) -> dict[str, np.ndarray]:
    return _run_case(**kw).arrays


def test_robust_law_keeps_every_estimate_physically_consistent_and_is_deterministic():
    """3 s of the robust law with consistent bodies: J(θ̂_b) ⪰ −1e-9 and the linear rows at
    every sample while the estimate moves; the study's law leaves the set at once (so the
    projection is what keeps it there); the same run twice gives identical arrays."""
    kw = dict(duration=3.0, uncertain_body="consistent", adaptation="robust")
    res = _run_case(**kw)
    a = res.arrays
    # metrics count the ticks (one per 4 ms from t = h: the original fidelity) and the
    # projection's active calls, which must be some: the study's law leaves Θ (below)
    counts = res.metrics["robust_adaptation"]
    assert counts["updates"] == 750 and 0 < counts["projection_active"] <= counts["updates"] + 1
    p_hat = a["p_hat"]
    assert p_hat.shape == (len(a["t"]), 20) and len(a["t"]) == 1501
    assert tuple(a["p_names"]) == tuple(arm4d.parameter_names("link34", "consistent"))
    mins = np.array([_body_min_eigenvalues(th) for th in p_hat])
    assert mins.min() >= -1e-9
    assert all(_linear_rows_hold(th) for th in p_hat)
    assert np.abs(p_hat[-1] - p_hat[0]).max() > 0.5  # it adapts
    study = _run(duration=1.0, uncertain_body="consistent", adaptation="study")["p_hat"]
    assert min(_body_min_eigenvalues(th).min() for th in study) < -0.1
    b = _run(**kw)
    assert set(a) == set(b)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_frozen_theta_star_tracks_far_better_with_the_consistent_body():
    """θ̂ frozen at θ* on the rigid plant, 20 s: the consistent body (exact model) tracks
    every joint better than the study's body (model error) over the last half, by the
    measured margin (joint 1 ≈ 7x, its slow start transient decays in ≈ 10 s; joints 2–4
    ≈ 35–60x), and stays within 2 mrad RMS."""
    kw = dict(duration=20.0, adapt=False, theta0="true")
    rms = {}
    for body in ("consistent", "study"):
        a = _run(uncertain_body=body, **kw)
        np.testing.assert_array_equal(
            a["p_hat"], np.broadcast_to(arm4d.theta_star("link34", body), a["p_hat"].shape)
        )
        e = (a["q"] - a["ref"])[len(a["t"]) // 2 :]
        rms[body] = np.sqrt(np.mean(e**2, axis=0))
    ratio = rms["study"] / rms["consistent"]
    assert np.all(rms["consistent"] < 2e-3), rms
    assert ratio[0] > 3.5 and np.all(ratio[1:] > 15.0), ratio


# ---------------------------------------------------------------------------------------
# command line
# ---------------------------------------------------------------------------------------
def test_cli_refuses_the_consistent_body_with_the_original_plant(tmp_path):
    """Exit 2, one line on stderr naming --plant rigid, nothing written."""
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    out = cwd / "new" / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    env.setdefault("MUJOCO_GL", "egl")
    res = subprocess.run(
        [sys.executable, "-m", "experiments.arm4d_link34", "--duration", "0.1", "--plant", "original"]
        + ["--uncertain-body", "consistent", "--out", str(out)],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2, res.stderr[-2000:]
    assert "Traceback" not in res.stderr
    lines = res.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("arm4d_link34: error: "), res.stderr[-2000:]
    assert "--plant rigid" in lines[0]
    assert not out.exists() and not out.parent.exists()
    assert list(cwd.iterdir()) == []


def test_predicted_null_offsets_solve_the_overlapping_directions_jointly():
    """The three consistent directions share entries: from any θ₀ whose Γ-weighted
    components along them equal those of θ* + Nα (θ₀ − θ* − Nα = Γ⁻¹v with Nᵀv = 0), the
    prediction is α itself (the study's disjoint directions give the one-by-one formula)."""
    from iorac_mj.scenarios.arm4d import gamma_inv

    directions = list(arm4d_ident.null_directions("link34", "consistent").values())
    N = np.column_stack(directions)
    gi = gamma_inv("link34", "consistent")
    assert np.abs(np.triu(N.T @ (N / gi[:, None]), 1)).max() > 0.1  # they do overlap
    rng = np.random.default_rng(5)
    star = arm4d.theta_star("link34", "consistent")
    for _ in range(5):
        alpha = rng.normal(0.0, 0.3, 3)
        v = rng.normal(size=20)
        v -= N @ np.linalg.lstsq(N, v, rcond=None)[0]  # Nᵀv = 0
        theta0 = star + N @ alpha + gi * v
        got = arm4d_ident.predicted_null_offsets(directions, theta0, star, gi)
        np.testing.assert_allclose(got, alpha, rtol=0, atol=1e-12)
    study = list(arm4d_ident.null_directions("link34").values())
    gi_study, star_study = gamma_inv("link34"), arm4d.theta_star("link34")
    one_by_one = [arm4d_ident.predicted_null_offset(n, np.zeros(14), star_study, gi_study) for n in study]
    assert list(arm4d_ident.predicted_null_offsets(study, np.zeros(14), star_study, gi_study)) == one_by_one
