"""Identifiable quantities and their true values (docs/tawe.md T17, docs/arm4d.md A11),
checked against independent computations: the MuJoCo model's own frames and bodies, the
plant's reduced dynamics, the controller models' regressors and a numerical null space."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from iorac_mj.interfaces import Measurement
from iorac_mj.robots import arm4d, tawe
from iorac_mj.robots.arm4d import identifiable as arm4d_ident
from iorac_mj.scenarios import identifiability as report
from iorac_mj.scenarios.arm4d import Arm4DConfig, gamma_inv, reference_for, run_one
from iorac_mj.scenarios.tawe import GAMMA, true_parameters
from iorac_mj.sim import sample_count

P = tawe.DEFAULT_PARAMETERS


# ------------------------------------------------------------------------------ TAWE
def test_wrist_centre_offset_is_the_models_frame_6_origin(tawe_model):
    """p from the parameters equals the compiled model's hand_adjust origin relative to
    the hand body's origin (where all wrist hinges sit), in hand_adjust axes, at any pose."""
    data = mujoco.MjData(tawe_model)
    hid, aid = tawe_model.body("hand").id, tawe_model.body("hand_adjust").id
    for rud, fe in ((0.0, 0.0), (0.3, -0.2)):
        tawe.set_wrist_state(tawe_model, data, rud, fe, 0.0, 0.0)
        mujoco.mj_kinematics(tawe_model, data)
        R = data.xmat[aid].reshape(3, 3)
        np.testing.assert_allclose(
            tawe.wrist_centre_offset(), R.T @ (data.xpos[aid] - data.xpos[hid]), rtol=0, atol=1e-15
        )
        for j in tawe.WRIST_JOINTS:  # every wrist hinge axis passes through O
            jid = tawe_model.joint(j).id
            np.testing.assert_allclose(data.xanchor[jid], data.xpos[hid], atol=1e-15)


def test_true_hand_quantities_by_the_parallel_axis_theorem_per_point():
    """I_O and h_O against the hand modelled as 8 point masses with the hand's mass, COM
    and COM inertia (the eigen-decomposition of I_com), placed about O by p."""
    io, ho = tawe.identifiable_hand_parameters()
    m, c = P.hand.mass, np.array(P.hand.com) + tawe.wrist_centre_offset()
    w, V = np.linalg.eigh(P.hand.tensor())
    # 6 points ±a_k along the principal axes with masses m/6 have the inertia diag(...)
    s = (w.sum() / 2 - w) * 3 / m  # second moments Σ m_i x_k² per axis / (m/6·2)
    pts = [c + sign * np.sqrt(s[k]) * V[:, k] for k in range(3) for sign in (1, -1)]
    inertia = sum((m / 6) * ((p @ p) * np.eye(3) - np.outer(p, p)) for p in pts)
    np.testing.assert_allclose(inertia, io, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(sum((m / 6) * p for p in pts), ho, rtol=1e-12)


def _closed_states(model, n, seed):
    rng = np.random.default_rng(seed)
    chain = tawe.closed_chain(model)
    data = mujoco.MjData(model)
    for _ in range(n):
        mujoco.mj_resetData(model, data)
        chain.place(data, rng.uniform(-0.4, 0.4, 2), rng.normal(0, 1, 2))
        yield data.qpos.copy(), data.qvel.copy()


@pytest.mark.parametrize("mass", [0.0, 0.05, 0.656, 1.0, 3.0])
def test_theta_of_m_reproduces_the_plant_exactly(tawe_model, rel_err, mass):
    """For every mass m, θ(m) gives the controller model the plant's M̄, C̄q̇ and h̄
    (damping aside) to 1e-12 on random closed states: the mass alone is not identifiable."""
    plant = tawe.reduced_model(replace(P, b_hand=0.0, b_exo=0.0), tawe_model)
    ctrl = tawe.reduced_model(tawe.CONTROLLER_NO_WKI, tawe_model)
    theta = tawe.hand_parameters_for_mass(mass)
    assert theta[0] == mass
    ctrl.set_parameters(theta)
    for qpos, qvel in _closed_states(tawe_model, 4, seed=1):
        a, b = plant.update(qpos, qvel), ctrl.update(qpos, qvel)
        qd = np.linalg.lstsq(a.Jc, qvel, rcond=None)[0]
        assert rel_err(b.M, a.M) < 1e-12
        assert rel_err(b.h, a.h) < 1e-12
        assert rel_err(b.C @ qd, a.C @ qd) < 1e-11
    io, ho = tawe.implied_hand_parameters(theta)
    np.testing.assert_allclose(io, tawe.identifiable_hand_parameters()[0], rtol=0, atol=1e-17)
    np.testing.assert_allclose(ho, tawe.identifiable_hand_parameters()[1], rtol=0, atol=1e-16)


def test_exact_parameters_make_the_compensation_the_plants_dynamics(tawe_model, rel_err):
    """With exact_parameters the no-WKI controller's compensation(q̇_p, a) equals the
    plant's M̄ a + C̄ q̇_p − h̄, damping included (the compensator J_cᵀ(b̂∘q̇))."""
    plant = tawe.reduced_model(P, tawe_model)
    ctrl = tawe.TaweIORACModel(tawe.CONTROLLER_NO_WKI, tawe_model, regressor_rotation="hand_adjust")
    ctrl.set_parameters(tawe.exact_parameters())
    data = mujoco.MjData(tawe_model)
    rng = np.random.default_rng(2)
    for qpos, qvel in _closed_states(tawe_model, 3, seed=2):
        data.qpos[:], data.qvel[:] = qpos, qvel
        q, qd = tawe.study_state(tawe_model, data)
        t = plant.update(qpos, qvel)
        acc = rng.normal(size=2)
        ctrl.observe(Measurement(0.0, q, qd))
        expected = t.M @ acc + t.C @ qd[:2] - t.h
        assert rel_err(ctrl.compensation(qd[:2], acc), expected) < 1e-9


def test_study_reference_misses_the_cross_terms(rel_err):
    """The study's θ* has the true h_O but an I_O off by exactly m(2 p·c 1 − p cᵀ − c pᵀ)
    (its body has the mass at the frame origin), which makes M̄ ~27 % wrong; the exact θ
    makes it right."""
    io, ho = tawe.identifiable_hand_parameters()
    io_s, ho_s = tawe.implied_hand_parameters(true_parameters())
    p, c, m = tawe.wrist_centre_offset(), np.array(P.hand.com), P.hand.mass
    cross = m * (2 * (p @ c) * np.eye(3) - np.outer(p, c) - np.outer(c, p))
    np.testing.assert_allclose(io - io_s, cross, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(ho_s, ho, rtol=1e-12)
    assert 0.2 < tawe.reduced_inertia_error(true_parameters()) < 0.35
    assert tawe.reduced_inertia_error(tawe.exact_parameters()) < 1e-12


def test_mass_null_direction_is_a_null_direction_of_the_regressor(tawe_model):
    """d = ∂θ(m)/∂m leaves (Î_O, ĥ_O) unchanged, and the consistent regressor has Φᵀd = 0
    at random states (the study's law does not move the estimate along d)."""
    d = tawe.mass_null_direction()
    th = tawe.hand_parameters_for_mass(0.3)
    for k in (-2.0, 0.7):
        for x, y in zip(
            tawe.implied_hand_parameters(th + k * d), tawe.implied_hand_parameters(th), strict=True
        ):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-15)
    ctrl = tawe.TaweIORACModel(tawe.CONTROLLER_NO_WKI, tawe_model, regressor_rotation="hand_adjust")
    data = mujoco.MjData(tawe_model)
    rng = np.random.default_rng(3)
    for qpos, qvel in _closed_states(tawe_model, 3, seed=3):
        data.qpos[:], data.qvel[:] = qpos, qvel
        q, qd = tawe.study_state(tawe_model, data)
        ctrl.observe(Measurement(0.0, q, qd))
        phi = ctrl.regressor(rng.normal(size=2), rng.normal(size=2))[:10]
        assert np.abs(phi.T @ d).max() < 1e-12 * np.abs(phi).max()


def test_damping_gram_and_reduced_damping(tawe_model, rel_err):
    """The Gram of tawe_damping_gram equals the mean of Y₂Y₂ᵀ with Y₂ the controller's own
    regressor rows; D̄(q = 0) equals the plant's damping torque −Δh̄ / q̇_p."""
    ctrl = tawe.TaweIORACModel(tawe.CONTROLLER_NO_WKI, tawe_model)
    data = mujoco.MjData(tawe_model)
    qs, qds = [], []
    for qpos, qvel in _closed_states(tawe_model, 4, seed=4):
        data.qpos[:], data.qvel[:] = qpos, qvel
        q, qd = tawe.study_state(tawe_model, data)
        qs.append(q)
        qds.append(qd)
    gram = report.tawe_damping_gram(np.arange(4.0), np.array(qs), np.array(qds), every=1)
    expected = np.zeros((9, 9))
    for q, qd in zip(qs, qds, strict=True):
        ctrl.observe(Measurement(0.0, q, qd))
        y = ctrl.regressor(np.zeros(2), np.zeros(2))[10:]
        expected += y @ y.T / 4
    assert rel_err(gram, expected) < 1e-12
    # D̄ at q = 0 against the plant's damping force
    b = tawe.exact_parameters()[10:]
    damped, undamped = (
        tawe.reduced_model(P, tawe_model),
        tawe.reduced_model(replace(P, b_hand=0, b_exo=0), tawe_model),
    )
    chain = tawe.closed_chain(tawe_model)
    mujoco.mj_resetData(tawe_model, data)
    for qp_dot in (np.array([1.0, 0.0]), np.array([0.0, 1.0])):
        chain.place(data, np.zeros(2), qp_dot)
        dh = (
            undamped.update(data.qpos.copy(), data.qvel.copy()).h
            - damped.update(data.qpos.copy(), data.qvel.copy()).h
        )
        D = report.tawe_reduced_damping(b)
        np.testing.assert_allclose(np.array([[D[0], D[1]], [D[1], D[2]]]) @ qp_dot, dh, rtol=1e-9, atol=1e-14)


def test_tawe_report_of_the_exact_estimate_has_no_error():
    """A run ending at the exact θ reports zero I_O, h_O and M̄ errors, the true mass as
    predicted when it started there, and the damping along every Gram direction exact."""
    exact = tawe.exact_parameters()
    q = np.zeros((3, 9))
    qd = np.zeros((3, 9))
    qd[:, 0], qd[:, 1] = 0.3, -0.2
    rep = report.tawe_report(np.arange(3.0), q, qd, np.tile(exact, (3, 1)), exact, GAMMA, true_parameters())
    hand = rep["hand"]
    assert hand["inertia_about_wrist_centre"]["relative_error_max"] < 1e-12
    assert hand["first_moment_about_wrist_centre"]["relative_error"] < 1e-12
    assert hand["reduced_inertia_error"] < 1e-12
    assert hand["mass"]["predicted_by_conservation"] == pytest.approx(P.hand.mass, abs=1e-12)
    assert hand["study_reference_reduced_inertia_error"] > 0.2
    np.testing.assert_allclose(rep["damping"]["estimate_along"], rep["damping"]["true_along"], atol=1e-15)
    vec = np.array(rep["damping"]["directions"])
    np.testing.assert_allclose(vec @ vec.T, np.eye(9), atol=1e-12)


def test_mass_predicted_by_conservation_from_zero():
    """From θ0 = 0 the Γ-weighted projection onto θ(m) (the estimate the study's law
    reaches when I_O and h_O converge) has m ≈ 0.05 kg, and that point reproduces I_O, h_O."""
    d = tawe.mass_null_direction()
    w = d / GAMMA[:10]
    exact = tawe.exact_parameters()[:10]
    alpha = w @ (0 - exact) / (w @ d)
    end = exact + alpha * d
    assert w @ end == pytest.approx(0.0, abs=1e-15)  # the conserved quantity kept its start value
    assert 0.04 < end[0] < 0.06
    io, ho = tawe.implied_hand_parameters(end)
    np.testing.assert_allclose(io, tawe.identifiable_hand_parameters()[0], atol=1e-15)
    np.testing.assert_allclose(ho, tawe.identifiable_hand_parameters()[1], atol=1e-15)


# ----------------------------------------------------------------------------- Arm4D
def _random_terms(model, n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q, qd, z, zd = (rng.normal(size=4) for _ in range(4))
        model.observe(Measurement(0.0, q, qd))
        yield q, qd, z, zd


def test_null_directions_are_exact_for_the_exact_model(arm4d_model):
    """corrected fidelity (exact J̇): Φ(q̇, a)ᵀn = 0 and nᵀΦ(ζ, ζ̇)(q̇ − ζ) = 0 to 1e-12 on
    random states, and independently M, C q̇ and g of θ* and θ* + n agree."""
    model = arm4d.build_controller_model(arm4d_model, "link34", "corrected")
    theta = arm4d.theta_star("link34")
    for name, n in arm4d_ident.null_directions("link34").items():
        for _, qd, z, zd in _random_terms(model, 20, seed=5):
            Y = model.regressor(qd, zd)
            assert np.abs(Y.T @ n).max() < 1e-12 * np.abs(Y).max(), name
            law = model.regressor(z, zd) @ (qd - z)
            assert abs(n @ law) < 1e-12 * np.abs(law).max(), name
            model.set_parameters(theta)
            M0, f0 = model.mass_matrix(), model.compensation(qd, zd)
            model.set_parameters(theta + 0.7 * n)
            M1, f1 = model.mass_matrix(), model.compensation(qd, zd)
            assert np.abs(M1 - M0).max() < 1e-12 * np.abs(M0).max(), name
            assert np.abs(f1 - f0).max() < 1e-12 * np.abs(f0).max(), name
            model.set_parameters(np.zeros(14))


def test_null_directions_with_the_original_numerics(arm4d_model):
    """fidelity original: the weight split stays exact; the inertia split holds to the
    O(h) error of the forward-difference J̇ (~1e-4 of Φ at unit rates)."""
    model = arm4d.build_controller_model(arm4d_model, "link34", "original")
    n1, n2 = arm4d_ident.null_directions("link34").values()
    for _, qd, _, zd in _random_terms(model, 10, seed=6):
        Y = model.regressor(qd, zd)
        assert np.abs(Y.T @ n2).max() < 1e-12 * np.abs(Y).max()
        assert np.abs(Y.T @ n1).max() < 1e-3 * np.abs(Y).max()


@pytest.mark.parametrize("case", ["link34", "link4"])
def test_numerical_null_space_is_spanned_by_the_listed_directions(arm4d_model, case):
    """The stacked identification regressors over random states have exactly as many zero
    singular values as listed null directions, and those directions span the null space."""
    model = arm4d.build_controller_model(arm4d_model, case, "corrected")
    rows = np.vstack([model.regressor(qd, zd).T for _, qd, _, zd in _random_terms(model, 40, seed=7)])
    _, s, vt = np.linalg.svd(rows)
    nulls = list(arm4d_ident.null_directions(case).values())
    k = len(nulls)
    assert np.all(s[: len(s) - k] > 1e-6 * s[0])
    assert np.all(s[len(s) - k :] < 1e-13 * s[0])
    if k:
        basis = vt[-k:].T
        for n in nulls:
            residual = n - basis @ (basis.T @ n)
            assert np.linalg.norm(residual) < 1e-10 * np.linalg.norm(n)


@pytest.mark.parametrize("case", ["link34", "link4"])
def test_identifiable_quantities(case):
    """Full row rank n_θ − (number of null directions), orthogonal to the null directions;
    at θ* the first moments are Δm·d of the uncertain bodies (their true COMs)."""
    names, A = arm4d_ident.identifiable_matrix(case)
    nulls = arm4d_ident.null_directions(case)
    assert np.linalg.matrix_rank(A) == len(names) == A.shape[1] - len(nulls)
    for n in nulls.values():
        assert np.abs(A @ n).max() == 0.0
    q = arm4d_ident.identifiable_quantities(arm4d.theta_star(case), case)
    theta = arm4d.theta_star(case)
    for link in (3, 4) if case == "link34" else (4,):
        dm = theta[0 if link == 3 else 4] if case == "link34" else theta[0]
        h = dm * arm4d.true_com_of_difference(link)
        for axis, v in zip("yz", h[1:], strict=True):
            assert q[f"h{link}_{axis}"] == pytest.approx(v, rel=1e-12)
    np.testing.assert_allclose(A @ theta, list(q.values()), rtol=1e-14, atol=1e-15)


def test_predicted_offsets_and_com_errors():
    """From θ0 = 0 with the study's Γ: ∓0.2538 kg·m² on the four moments (the README's
    ±0.25) and the weight split's COM errors, by the formula d̂ − d = β (v₁ − v₂)/Δm."""
    theta, gi = arm4d.theta_star("link34"), gamma_inv("link34")
    n1, n2 = arm4d_ident.null_directions("link34").values()
    a1 = arm4d_ident.predicted_null_offset(n1, np.zeros(14), theta, gi)
    assert a1 == pytest.approx(-0.2538, abs=1e-4)
    assert (n1 / gi) @ (theta + a1 * n1) == pytest.approx(0.0, abs=1e-14)
    b = arm4d_ident.predicted_null_offset(n2, np.zeros(14), theta, gi)
    v = arm4d.UNCERTAIN_LINK3.vertices[0] - arm4d.UNCERTAIN_LINK3.vertices[1]
    errs = report.arm4d_predicted_com_errors("link34", np.zeros(14), gi)
    assert errs["link3"] == pytest.approx(abs(b) * np.linalg.norm(v) / theta[0], rel=1e-12)
    v4 = arm4d.UNCERTAIN_LINK4.vertices[0] - arm4d.UNCERTAIN_LINK4.vertices[1]
    assert errs["link4"] == pytest.approx(abs(b) * np.linalg.norm(v4) / theta[4], rel=1e-12)
    assert report.arm4d_predicted_com_errors("link4", np.zeros(7), gamma_inv("link4"))["link4"] < 1e-12


def test_update_law_conserves_the_null_components_in_a_run():
    """A 2-s closed loop with the exact numerics: nᵀΓθ̂ stays at its start value (0) to
    round-off for both directions, and the report says so."""
    config = Arm4DConfig(scenario="link34", duration=2.0, fidelity="corrected")
    res = run_one(config, "iorac", reference_for(config, sample_count(2.0, arm4d.TIMESTEP)), progress=False)
    nulls = res.metrics["identifiable"]["null_directions"]
    for name, v in nulls.items():
        assert v["conserved_drift"] < 1e-12 * max(v["conserved_scale"], 1e-3), name
    gi = gamma_inv("link34")
    for n in arm4d_ident.null_directions("link34").values():
        drift = res.arrays["p_hat"] @ (n / gi)
        assert np.abs(drift).max() < 1e-12
    q = res.metrics["identifiable"]["quantities"]
    assert len(q) == 12 and "I3xx" in q and len(q["I3xx"]["error_history"]) == len(report.HISTORY_FRACTIONS)
