"""The compiled TAWE kernels (iorac_mj/kernels/tawe_*.py) against readable NumPy versions
of the same quantities, on random states: the wrist map and its split, the plant's
measurement and per-step damping coefficients, the closed chain's rate map, the reduction
and the fused controller terms, the damping force, the input matrices. Then determinism:
the same kernels in two fresh processes, the first compiling into an empty numba cache
and the second loading from it, give bit-identical results.

The oracles here are NumPy written for reading (3×3 rotation products, ``np.linalg.inv``,
explicit matrix products), or the library's general path (``ClosedChain.rows``, the
full-coordinate M and C of ``reduce_dynamics``); ``Ġ`` is checked against complex-step
differentiation of the NumPy wrist map. Tolerance: 1e-12 relative to the largest entry
(round-off of differently ordered sums).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from _tawe_common import rel_err

from iorac_mj.robots import tawe
from iorac_mj.robots.tawe.wrist import solve_wrist_split
from iorac_mj.rotations import arcsin_cs, atan2_cs
from iorac_mj.scenarios import tawe as study
from iorac_mj.sim import Measurement

REL = 1e-12
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def model():
    return tawe.load()


def random_states(model, n: int, seed: int):
    """n closed states (qpos, qvel, study q, study q̇) with random wrist angles and rates."""
    rng = np.random.default_rng(seed)
    data = mujoco.MjData(model)
    chain = tawe.closed_chain(model)
    out = []
    for _ in range(n):
        rud, fe = rng.uniform(-0.25, 0.25), rng.uniform(-0.5, 0.5)
        tawe.set_wrist_state(
            model,
            data,
            rud,
            fe,
            rng.uniform(-1.5, 1.5),
            rng.uniform(-2, 2),
            exo_guess=np.zeros(6),
            chain=chain,
        )
        q, qd = tawe.study_state(model, data)
        out.append((data.qpos.copy(), data.qvel.copy(), q, qd))
    return out


# ---------------------------------------------------------------------------------------
# the NumPy wrist map
# ---------------------------------------------------------------------------------------
def elementary(axis: str, a):
    """Rotation about x or z by ``a`` (complex angles allowed)."""
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(c), np.zeros_like(c)
    if axis == "x":
        return np.array([[one, zero, zero], [zero, c, -s], [zero, s, c]])
    return np.array([[c, -s, zero], [s, c, zero], [zero, zero, one]])


AXES = ("z", "x", "z", "x")


def oracle_wrist(h):
    """(angles (ψ, φ, θ), G, R_w) of hinges h from the 3×3 products: R_w = R1 R2 R3 R4,
    w_j = (R_{j+1}···R_4)ᵀ e_j, G = E⁻¹ W. Works for complex h (complex-step safe)."""
    factors = [elementary(ax, hj) for ax, hj in zip(AXES, h, strict=True)]
    R = factors[0] @ factors[1] @ factors[2] @ factors[3]
    W = []
    for j, ax in enumerate(AXES):
        tail = np.eye(3, dtype=R.dtype)
        for F in factors[j + 1 :]:
            tail = tail @ F
        W.append(tail.T[:, "xyz".index(ax)])
    W = np.array(W).T  # columns w_j
    psi = atan2_cs(R[1, 0], R[0, 0])
    phi = atan2_cs(R[2, 1], R[2, 2])
    theta = -arcsin_cs(R[2, 0])
    sp, cp, ct, tt = np.sin(phi), np.cos(phi), np.cos(theta), np.tan(theta)
    zero, one = np.zeros_like(sp), np.ones_like(sp)
    E_inv = np.array([[zero, sp / ct, cp / ct], [one, sp * tt, cp * tt], [zero, cp, -sp]])
    return np.array([psi, phi, theta]), E_inv @ W, R


def oracle_G_dot(h, hd, step=1e-30):
    """Ġ along hd by complex-step differentiation of :func:`oracle_wrist`."""
    _, G, _ = oracle_wrist(np.asarray(h, float) + 1j * step * np.asarray(hd, float))
    return G.imag / step


def test_wrist_map_matches_the_rotation_products():
    """Angles, rates, G, Ġ and R_w of the kernel against the NumPy map (Ġ by complex
    step), and the G-only, angle/rate and (G, Ġ) variants against the full map."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        th = rng.uniform(-0.6, 0.6, 4)
        thd = rng.uniform(-3, 3, 4)
        angles, G, R = oracle_wrist(th)
        wm = tawe.wrist_angles(th, thd)
        assert rel_err(wm.angles, angles) < REL
        assert rel_err(wm.rotation, R) < REL
        assert rel_err(wm.G, G) < REL
        assert rel_err(wm.rates, G @ thd) < REL
        assert rel_err(wm.G_dot, oracle_G_dot(th, thd)) < REL
        np.testing.assert_array_equal(tawe.wrist_jacobian(th), wm.G)
        np.testing.assert_array_equal(tawe.wrist_angles_and_rates(th, thd), np.r_[wm.angles, wm.rates])
        G2, G_dot = tawe.wrist_jacobians(th, thd)
        np.testing.assert_array_equal(G2, wm.G)
        np.testing.assert_array_equal(G_dot, wm.G_dot)
        # central differences as a third route (step 1e-6: truncation ~1e-12, round-off ~1e-10)
        eps = 1e-6
        G_fd = np.column_stack(
            [(oracle_wrist(th + eps * e)[0] - oracle_wrist(th - eps * e)[0]) / (2 * eps) for e in np.eye(4)]
        )
        np.testing.assert_allclose(wm.G, G_fd, atol=1e-9)


def test_wrist_map_singularity_is_a_user_error():
    from iorac_mj.errors import UserError

    with pytest.raises(UserError, match="singularity"):
        tawe.wrist_angles([0.0, math.pi / 2, math.pi / 2, 0.0])  # q_SP = ±π/2
    with pytest.raises(UserError, match="singularity"):
        tawe.wrist_jacobian([0.0, math.pi / 2, math.pi / 2, 0.0])


def oracle_split(rud, fe, tol=1e-15):
    """Newton on the NumPy map for (a, c) with ψ, φ of (a, c, a, c) = (rud, fe); returns
    (a, c, 2×2 Jacobian)."""
    x = np.array([0.5 * rud, 0.5 * fe])
    for _ in range(60):
        angles, G, _ = oracle_wrist(np.r_[x, x])
        J = G[:2, :2] + G[:2, 2:]
        err = angles[:2] - (rud, fe)
        if np.abs(err).max() < tol:
            break
        x = x - np.linalg.solve(J, err)
    return x[0], x[1], J


def test_split_matches_a_numpy_newton():
    rng = np.random.default_rng(8)
    for _ in range(30):
        rud, fe = rng.uniform(-0.6, 0.6), rng.uniform(-1.0, 1.0)
        a, c, jac = solve_wrist_split(rud, fe, 1e-14, 50, None)
        a_ref, c_ref, J = oracle_split(rud, fe)
        assert abs(a - a_ref) < REL and abs(c - c_ref) < REL
        assert rel_err(np.array(jac).reshape(2, 2), J) < REL
        assert (a, c) == tawe.split_wrist_rotation(rud, fe)


def test_warm_started_split_equals_a_cold_split(model):
    """state_from_measurement along a smooth path (warm start from the previous tick)
    gives the same hinges as a cold Newton to 1e-12, and rates reproducing q̇_p."""
    ctrl = tawe.TaweIORACModel(model=model)
    dt = 2 * tawe.TIMESTEP
    for k in range(200):
        t = k * dt
        rud, fe = 0.3 * math.sin(2.0 * t), 0.6 * math.sin(1.3 * t + 0.4)
        rud_d, fe_d = 0.6 * math.cos(2.0 * t), 0.78 * math.cos(1.3 * t + 0.4)
        q = np.r_[rud, fe, np.zeros(7)]
        qd = np.r_[rud_d, fe_d, np.zeros(7)]
        qpos, qvel = ctrl.state_from_measurement(q, qd)
        a, c = tawe.split_wrist_rotation(rud, fe, tol=1e-15)
        np.testing.assert_allclose(qpos[:4], [a, c, a, c], rtol=0, atol=1e-12)
        wm = tawe.wrist_angles(qpos[:4], qvel[:4])
        np.testing.assert_allclose(wm.rates[:2], [rud_d, fe_d], rtol=0, atol=1e-12)


def test_plant_measurement_and_damping_coefficients(model):
    """The plant's compiled measurement and per-step rate-tendon coefficients against the
    NumPy wrist map at the same states."""
    plant = tawe.TawePlant(model=model)
    rng = np.random.default_rng(2)
    plant.set_state(0.15, -0.3, 0.9, -1.2)
    pc = plant.chain.preserved
    for _ in range(30):
        plant.apply(np.r_[0.0, 0.0, rng.uniform(-0.5, 0.5, 2)])
        d = plant.data
        theta_mid = d.qpos[:4] + 0.5 * model.opt.timestep * d.qvel[:4]
        plant.step()
        prm = np.array(
            [model.wrap_prm[model.tendon_adr[model.tendon(t).id] + np.arange(4)] for t in tawe.RATE_TENDONS]
        )
        assert rel_err(prm, oracle_wrist(theta_mid)[1]) < REL
        meas = plant.measure(0.0)
        angles, G, _ = oracle_wrist(d.qpos[pc.qpos])
        q = np.r_[angles, d.qpos[pc.exo_qpos]]
        qd = np.r_[G @ d.qvel[pc.dofs], d.qvel[pc.exo_dofs]]
        assert rel_err(meas.q, q) < REL and rel_err(meas.qd, qd) < REL
        q2, qd2 = tawe.study_state(model, plant.data)
        np.testing.assert_allclose(meas.q, q2, rtol=0, atol=1e-15)
        np.testing.assert_allclose(meas.qd, qd2, rtol=0, atol=1e-14)


# ---------------------------------------------------------------------------------------
# the closed chain: rate map, reduction, fused controller terms
# ---------------------------------------------------------------------------------------
def test_rate_map_equals_the_inverse_of_the_constraint_rows(model):
    data = mujoco.MjData(model)
    chain = tawe.closed_chain(model)
    for qpos, qvel, _, _ in random_states(model, 6, seed=11):
        data.qpos[:], data.qvel[:] = qpos, qvel
        chain.evaluate(data, with_dot=True)
        rows = chain.rows(data, with_dot=True)
        G, G_dot = chain.preserved.jacobian(data)
        A = np.vstack([rows.jacobian, G])
        A_inv = np.linalg.inv(A)
        Jc_ref = A_inv[:, chain.n_constraints :]
        Jc_dot_ref = -A_inv @ (np.vstack([rows.jacobian_dot, G_dot]) @ Jc_ref)
        Jc, Jc_dot = chain.rate_map(data, with_dot=True)
        assert rel_err(Jc, Jc_ref) < REL and rel_err(Jc_dot, Jc_dot_ref) < REL
        # and it is the rate map: constraint rows annihilate it, the preserved rows give I
        np.testing.assert_allclose(rows.jacobian @ Jc, 0.0, atol=1e-12)
        np.testing.assert_allclose(G @ Jc, np.eye(2), atol=1e-12)
        Jc0, Jc0_dot = chain.rate_map(data, with_dot=False)
        np.testing.assert_array_equal(Jc0, Jc)
        assert not Jc0_dot.any()


def test_preserved_rows_equal_the_wrist_map(model):
    """``jacobian`` (the protocol's, built on ``jacobian_into``) equals the rows the rate
    map writes in place and the NumPy wrist map's first two rows on the wrist hinges."""
    data = mujoco.MjData(model)
    pc = tawe.WristPreservedCoordinates(model)
    for qpos, qvel, _, _ in random_states(model, 3, seed=13):
        data.qpos[:], data.qvel[:] = qpos, qvel
        G, G_dot = pc.jacobian(data)
        rows, rows_dot = np.full((2, model.nv), np.nan), np.full((2, model.nv), np.nan)
        pc.jacobian_into(data, rows, rows_dot)
        np.testing.assert_array_equal(G, rows)
        np.testing.assert_array_equal(G_dot, rows_dot)
        assert rel_err(G[:, pc.dofs], oracle_wrist(qpos[pc.qpos])[1][:2]) < REL
        assert rel_err(G_dot[:, pc.dofs], oracle_G_dot(qpos[pc.qpos], qvel[pc.dofs])[:2]) < REL
        assert not G[:, pc.exo_dofs].any() and not G_dot[:, pc.exo_dofs].any()


def test_reduce_dynamics_equals_the_matrix_products():
    from iorac_mj.dynamics.reduced import reduce_dynamics

    rng = np.random.default_rng(0)
    for nv, n_p in ((10, 2), (5, 3)):
        Jc, Jcd = rng.normal(size=(nv, n_p)), rng.normal(size=(nv, n_p))
        A = rng.normal(size=(nv, nv))
        M, C, Q = A @ A.T + np.eye(nv), rng.normal(size=(nv, nv)), rng.normal(size=nv)
        B = rng.normal(size=(nv, 4))
        r = reduce_dynamics(Jc, Jcd, M, C, Q, {"b": B})
        assert rel_err(r.M, Jc.T @ M @ Jc) < REL
        assert rel_err(r.C, Jc.T @ C @ Jc + Jc.T @ M @ Jcd) < REL
        assert rel_err(r.h, Jc.T @ Q) < REL
        assert rel_err(r.inputs["b"], Jc.T @ B) < REL


def test_control_terms_with_another_full_factorization_use_the_reduced_matrices(model):
    """A reduced model whose full model uses another C factorisation cannot take the fused
    pass: its control terms are the reduced matrices' (M̄ ζ̇ + C̄ ζ − h̄ with its own C̄),
    equal to the fused terms of a model built with that factorisation throughout."""
    from iorac_mj.dynamics.reduced import ReducedChainModel

    rng = np.random.default_rng(3)
    other = tawe.reduced_model(model=model, factorization="consistent")
    mixed = ReducedChainModel(
        other.chain,
        other.full,
        extra_force=other.extra_force,
        input_matrices=other.input_matrices_fn,
        factorization="original",
    )
    fused = tawe.reduced_model(model=model, factorization="original")
    assert other.full.factorization == "consistent" and fused.full.factorization == "original"
    for qpos, qvel, _, _ in random_states(model, 3, seed=17):
        theta = rng.uniform(0.0, 0.1, 10)
        for m in (mixed, fused):
            m.set_parameters(theta)
            m.prepare(qpos, qvel)
        zeta, zeta_dot, xi = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
        force, phi, xMx = mixed.control_terms(zeta, zeta_dot, xi)
        t = mixed.current_terms()
        np.testing.assert_array_equal(force, t.M @ zeta_dot + t.C @ zeta - t.h)
        ref_force, ref_phi, ref_xMx = fused.control_terms(zeta, zeta_dot, xi)
        assert rel_err(force, ref_force) < REL and rel_err(phi, ref_phi) < REL
        assert abs(xMx - ref_xMx) < REL * abs(ref_xMx)


def test_fused_controller_terms_equal_the_reduced_matrices(model):
    """``control_terms`` (one pass of the full model at J_c-lifted arguments, lift and
    projection compiled) against M̄ ζ̇ + C̄ ζ − h̄ + J_cᵀ(p̂₂ ∘ q̇), the stacked regressor and
    ξᵀ M̄ ξ from ``reduce_dynamics`` of the full M and C, with J_c in study coordinates
    and the input matrices from the study Jacobian S."""
    rng = np.random.default_rng(7)
    ctrl = tawe.TaweIORACModel(model=model)
    reference = tawe.TaweIORACModel(model=model)
    for _qpos, _qvel, q, qd in random_states(model, 4, seed=5):
        theta = study.true_parameters() * rng.uniform(0.5, 1.5, 19)
        for m in (ctrl, reference):
            m.set_parameters(theta)
        ctrl.observe(Measurement(0.0, q, qd))
        reference.observe(Measurement(0.0, q, qd))
        terms = reference.reduced.update(reference.qpos, reference.qvel)  # the full reduction
        zeta, zeta_dot, xi = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
        force, phi, xMx = ctrl.control_terms(zeta, zeta_dot, xi)
        S, _, _ = tawe.study_jacobian(model, reference.reduced.data)
        Jc_study = S @ terms.Jc
        assert rel_err(ctrl.Jc_study, Jc_study) < REL
        expected = terms.M @ zeta_dot + terms.C @ zeta - terms.h + Jc_study.T @ (theta[10:] * qd)
        assert rel_err(force, expected) < REL
        expected_phi = np.vstack(
            [
                reference.reduced.full.regressor(terms.Jc @ zeta, terms.Jc @ zeta_dot + terms.Jc_dot @ zeta)
                @ terms.Jc,
                qd[:, None] * Jc_study,
            ]
        )
        assert rel_err(phi, expected_phi) < REL
        assert xMx == pytest.approx(xi @ terms.M @ xi, rel=REL)
        assert rel_err(ctrl.input_matrix(), terms.inputs["tawe"]) < REL
        assert rel_err(ctrl.human_input_matrix(), terms.inputs["human"]) < REL
        # the lazily reduced terms of the fused model are the same reduction
        assert rel_err(ctrl.terms.M, terms.M) < REL and rel_err(ctrl.terms.h, terms.h) < REL
        assert rel_err(ctrl.terms.inputs["human"], terms.inputs["human"]) < REL


def test_damping_force_by_blocks_equals_the_study_map(model):
    """wrist_damping_force (wrist and exo blocks) against Sᵀ(−b ∘ S q̇) with S the 9 × nv
    study Jacobian of the NumPy wrist map."""
    data = mujoco.MjData(model)
    pc = tawe.WristPreservedCoordinates(model)
    for qpos, qvel, _, _ in random_states(model, 3, seed=9):
        data.qpos[:], data.qvel[:] = qpos, qvel
        S = np.zeros((9, model.nv))
        S[:3, pc.dofs] = oracle_wrist(qpos[pc.qpos])[1]
        S[np.arange(3, 9), pc.exo_dofs] = 1.0
        b = np.r_[[0.1] * 3, [0.05] * 6]
        expected = S.T @ (-b * (S @ qvel))
        assert rel_err(tawe.wrist_damping_force(model, data, 0.1, 0.05), expected) < REL


def test_input_matrices_equal_the_jacobian_products(model):
    """B, B_h, B_μ against the MuJoCo Jacobians multiplied out in NumPy."""
    data = mujoco.MjData(model)
    ids = tawe.InputIds.of(model)
    for qpos, qvel, _, _ in random_states(model, 3, seed=21):
        data.qpos[:], data.qvel[:] = qpos, qvel
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        inputs = tawe.input_matrices(model, data, 9.81, ids)
        jacr = np.zeros((3, model.nv))
        mujoco.mj_jacBody(model, data, None, jacr, ids.hand)
        z_base = data.xmat[ids.wrist_base].reshape(3, 3)[:, 2]
        x_hand = data.xmat[ids.hand].reshape(3, 3)[:, 0]
        assert rel_err(inputs["human"], np.column_stack([jacr.T @ z_base, jacr.T @ x_hand])) < REL
        expected_mu = []
        for site in ids.tetrahedron_sites:
            jacp = np.zeros((3, model.nv))
            mujoco.mj_jacSite(model, data, jacp, None, site)
            expected_mu.append(-9.81 * jacp[2])
        assert rel_err(inputs["mu"], np.column_stack(expected_mu)) < REL
        B = np.zeros((model.nv, 2))
        B[list(ids.tawe_dofs), [0, 1]] = 1.0
        np.testing.assert_array_equal(inputs["tawe"], B)


# ---------------------------------------------------------------------------------------
# determinism: two fresh processes, cold and warm numba cache
# ---------------------------------------------------------------------------------------
PROBE = r"""
import hashlib, json, sys
import numpy as np
from iorac_mj.scenarios import tawe as study
config = study.TaweConfig(duration=0.4)
res = study.run_one(config, study.reference_for(config, 201), progress=False)
digest = hashlib.sha256()
for key in sorted(res.arrays):
    value = np.ascontiguousarray(res.arrays[key])
    if value.dtype.kind in "fc":
        digest.update(key.encode())
        digest.update(value.tobytes())
print(json.dumps({"digest": digest.hexdigest(), "q_last": res.arrays["q"][-1].tolist()}))
"""


def run_probe(cache_dir: Path | None = None) -> dict:
    """The probe in a fresh process (``cache_dir``: its NUMBA_CACHE_DIR; None: the default
    cache beside the kernels, or the user cache folder)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir)
    out = subprocess.run(
        [sys.executable, "-c", PROBE], capture_output=True, text=True, env=env, cwd=ROOT, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_kernels_are_deterministic_across_processes():
    """A short TAWE closed loop (every TAWE kernel) in two fresh processes and in this one:
    identical bytes (in a fresh checkout the first process compiles and the second loads
    the compiled code)."""
    first = run_probe()
    second = run_probe()
    assert second == first
    config = study.TaweConfig(duration=0.4)
    here = study.run_one(config, study.reference_for(config, 201), progress=False)
    np.testing.assert_array_equal(here.arrays["q"][-1], np.array(first["q_last"]))


@pytest.mark.skipif(
    os.environ.get("IORAC_MJ_SLOW") != "1", reason="compiles every TAWE kernel (~20 s); set IORAC_MJ_SLOW=1"
)
def test_cold_and_warm_numba_cache_give_the_same_bytes(tmp_path):
    """The probe compiling into an empty cache, then loading from it: identical bytes."""
    cold = run_probe(tmp_path)
    assert any(tmp_path.rglob("*.nbi")), "the first process wrote no numba cache"
    warm = run_probe(tmp_path)
    assert warm == cold
    assert warm == run_probe()
