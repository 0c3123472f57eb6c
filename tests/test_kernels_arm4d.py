"""The compiled kernels of the IO-RAC chain model and law (iorac_mj.kernels.iorac_chain)
against readable NumPy oracles written here, on random states, to 1e-12 relative.

The oracles work term by term and load by load (the kernels sum terms per mass point),
take every Jacobian from MuJoCo (``mj_jac`` at each term's and load's world point, on the
model's own ``MjData`` after its update) and the regressor from the formulas of
docs/arm4d.md A6.1. Models: both Arm4D cases, both fidelities, both plant conventions
(the ``rigid`` one puts the known links' masses at COM offsets) and the TAWE full model
(full inertia basis, inertia rotated by a neighbouring body, another nv).
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from iorac_mj.control.iorac import IORACController, IORACGains, SeparateTerms
from iorac_mj.robots import arm4d as T
from iorac_mj.robots.arm4d import params as P
from iorac_mj.scenarios import arm4d as S
from iorac_mj.sim import Measurement, ReferenceSample

REL = 1e-12
N_STATES = 6


# ----------------------------------------------------------------------------- oracles
def skew(v: np.ndarray) -> np.ndarray:
    """[v]× with [v]× a = v × a."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def point_jacobian(model, data, body: int, offset: np.ndarray) -> np.ndarray:
    """[Jv; Jω] (6 × nv) of the point ``x_b + R_b offset`` (MuJoCo, current kinematics;
    the point summed in the kernels' order, so that only mj_jac is compared)."""
    R = data.xmat[body].reshape(3, 3)
    point = data.xpos[body] + ((R[:, 0] * offset[0] + R[:, 1] * offset[1]) + R[:, 2] * offset[2])
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jac(model, data, jp, jr, point, body)
    return np.vstack([jp, jr])


def term_state(chain, i: int):
    """(J, J̇, mass, world inertia) of chain term i with its current values."""
    a = chain.arrays
    term = chain.terms[i]
    J, Jd = chain.jac[chain.term_point(i)], chain.jac_dot[chain.term_point(i)]
    R = chain.rotation[term.body_id]
    return J, Jd, a.term_mass[i], R @ a.term_inertia[i] @ R.T


def oracle_mass_matrix(chain) -> np.ndarray:
    M = np.zeros((chain.nv, chain.nv))
    for i in range(len(chain.terms)):
        J, _, m, Iw = term_state(chain, i)
        M += m * J[:3].T @ J[:3] + J[3:].T @ Iw @ J[3:]
    return M


def oracle_coriolis(chain, factorization: str) -> np.ndarray:
    C = np.zeros((chain.nv, chain.nv))
    for i in range(len(chain.terms)):
        J, Jd, m, Iw = term_state(chain, i)
        omega = J[3:] @ chain.qd
        if factorization == "consistent":
            A = Iw @ Jd[3:] + skew(omega) @ Iw @ J[3:]
        else:
            A = Iw @ Jd[3:] - skew(Iw @ omega) @ J[3:]
        C += m * J[:3].T @ Jd[:3] + J[3:].T @ A
    return C


def oracle_gravity(chain) -> np.ndarray:
    """Σ Jv(p)ᵀ (0, 0, −m g) with Jv from mj_jac at each load's own world point."""
    out = np.zeros(chain.nv)
    for load, mass in zip(chain.loads, chain.arrays.load_mass, strict=True):
        J = point_jacobian(chain.model, chain.data, load.body_id, load.offset)
        out += J[:3].T @ np.array([0.0, 0.0, -mass * chain.gravity])
    return out


def oracle_regressor(model, zeta: np.ndarray, zeta_dot: np.ndarray) -> np.ndarray:
    """Φ in the model's layout: inertial rows (consistent factorisation) and the
    tetrahedron's load rows with p4 = m − p1 − p2 − p3 substituted."""
    chain = model.chain
    rows = {}
    for b, spec in enumerate(model.uncertain):
        J = point_jacobian(chain.model, chain.data, spec.body_id, np.zeros(3))
        Jd = chain.jac_dot[chain.term_point([t.name for t in chain.terms].index(f"uncertain{b}"))]
        rot = spec.body_id if spec.rotation_body_id is None else spec.rotation_body_id
        R = chain.rotation[rot]
        omega = J[3:] @ chain.qd
        acc = J @ zeta_dot + Jd @ zeta
        local = [J[:3].T @ acc[:3]]
        for E in spec.inertia_basis:
            Ew = R @ E @ R.T
            local.append(J[3:].T @ (Ew @ acc[3:] + skew(omega) @ Ew @ J[3:] @ zeta))
        load_rows = [
            chain.gravity * point_jacobian(chain.model, chain.data, spec.body_id, np.asarray(v, float))[2]
            for v in spec.vertices
        ]
        local[0] = local[0] + load_rows[3]
        local += [load_rows[i] - load_rows[3] for i in range(3)]
        for j, row in enumerate(local):
            rows[(b, j)] = row
    return np.array([rows[key] for key in model.layout])


def oracle_compensation(model, zeta, zeta_dot) -> np.ndarray:
    chain = model.chain
    return (
        oracle_mass_matrix(chain) @ zeta_dot
        + oracle_coriolis(chain, model.factorization) @ zeta
        - oracle_gravity(chain)
        + chain.damping * chain.qd
    )


def close(actual, expected, rel=REL):
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    scale = max(np.abs(expected).max(), 1e-300)
    err = np.abs(actual - expected).max() / scale
    assert err < rel, f"relative error {err:.2e} >= {rel:.0e}"


# ------------------------------------------------------------------------------ models
CONFIGS = [
    (case, fidelity, plant)
    for case in ("link4", "link34")
    for fidelity in ("original", "corrected")
    for plant in ("original", "rigid")
]


def arm4d_model(case, fidelity, plant):
    return T.build_controller_model(T.load(), case, fidelity, plant)


def tawe_full_model():
    from iorac_mj.robots import tawe

    return tawe.reduced_model(tawe.DEFAULT_PARAMETERS, regressor_rotation="hand").full


def random_states(model, seed: int):
    """(q, q̇, ζ, ζ̇, ξ, θ) around the model's home/initial pose."""
    rng = np.random.default_rng(seed)
    nq, nv, k = model.chain.model.nq, model.nv, len(model.parameter_names)
    q0 = model.chain.model.qpos0 if nq != 4 else P.Q_INIT
    for _ in range(N_STATES):
        yield (
            q0 + rng.uniform(-0.5, 0.5, nq),
            rng.normal(size=nv),
            rng.normal(size=nv),
            rng.normal(size=nv),
            rng.normal(size=nv),
            rng.normal(size=k),
        )


def all_models():
    models = [(f"arm4d-{c}-{f}-{p}", arm4d_model(c, f, p)) for c, f, p in CONFIGS]
    models.append(("tawe-full", tawe_full_model()))
    return models


@pytest.fixture(scope="module")
def models():
    return dict(all_models())


MODEL_NAMES = [f"arm4d-{c}-{f}-{p}" for c, f, p in CONFIGS] + ["tawe-full"]


# ------------------------------------------------------------------------------- tests
@pytest.mark.parametrize("name", MODEL_NAMES)
def test_chain_terms_equal_the_oracle(models, name):
    """M, C (both factorisations), M ζ̇ + C ζ, vᵀ M v, the weights' force, the load z rows
    and the per-mass-point world inertias."""
    model = models[name]
    chain = model.chain
    for q, qd, zeta, zeta_dot, xi, theta in random_states(model, 1):
        model.set_parameters(theta)
        chain.update(q, qd)
        M = oracle_mass_matrix(chain)
        close(chain.mass_matrix(), M)
        for fact in ("consistent", "original"):
            C = oracle_coriolis(chain, fact)
            close(chain.coriolis_matrix(fact), C)
            close(chain.inertial_force(zeta, zeta_dot, fact), M @ zeta_dot + C @ zeta)
        assert abs(chain.mass_quadratic(xi) - xi @ M @ xi) <= REL * abs(xi @ M @ xi)
        close(chain.gravity_force(), oracle_gravity(chain))
        z_rows = [point_jacobian(chain.model, chain.data, ld.body_id, ld.offset)[2] for ld in chain.loads]
        close(chain.load_z_jacobians(), np.array(z_rows).reshape(len(chain.loads), chain.nv))
        inertias = np.zeros((len(chain.arrays.mass_point), 3, 3))
        for i in range(len(chain.terms)):
            inertias[chain.term_mass_point(i)] += term_state(chain, i)[3]
        close(chain.mass_point_world_inertias(), inertias)
        close(chain.velocity_force(), -oracle_coriolis(chain, "consistent") @ qd)


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_adaptive_terms_and_fused_tick_equal_the_oracle(models, name):
    """Φ, the compensation and ξᵀ M̂ ξ, separately and from the fused control_terms."""
    model = models[name]
    for q, qd, zeta, zeta_dot, xi, theta in random_states(model, 2):
        model.set_parameters(theta)
        model.update(q, qd)
        phi = oracle_regressor(model, zeta, zeta_dot)
        comp = oracle_compensation(model, zeta, zeta_dot)
        M = oracle_mass_matrix(model.chain)
        close(model.regressor(zeta, zeta_dot), phi)
        close(model.compensation(zeta, zeta_dot), comp)
        fused_comp, fused_phi, xMx = model.control_terms(zeta, zeta_dot, xi)
        close(fused_comp, comp)
        close(fused_phi, phi)
        assert abs(xMx - xi @ M @ xi) <= REL * abs(xi @ M @ xi)


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_set_parameters_writes_every_term_and_load(models, name):
    """θ → each uncertain body's mass and inertia Σ θ_j E_j, its vertex masses p1..p3 and
    p4 = m − Σp, and the per-mass-point sums (against the terms summed here)."""
    model = models[name]
    chain, a = model.chain, model.chain.arrays
    rng = np.random.default_rng(3)
    theta = rng.normal(size=len(model.parameter_names))
    model.set_parameters(theta)
    for b, spec in enumerate(model.uncertain):
        local = {j: theta[i] for i, (bb, j) in enumerate(model.layout) if bb == b}
        k = len(spec.inertia_basis)
        term = [t.name for t in chain.terms].index(f"uncertain{b}")
        assert a.term_mass[term] == local[0]
        close(a.term_inertia[term], sum(local[1 + j] * E for j, E in enumerate(spec.inertia_basis)))
        loads = [i for i, ld in enumerate(chain.loads) if ld.name.startswith(f"uncertain{b}_")]
        p = [local[1 + k + v] for v in range(3)]
        np.testing.assert_array_equal(a.load_mass[loads[:3]], p)
        assert a.load_mass[loads[3]] == pytest.approx(local[0] - sum(p), rel=1e-15, abs=1e-15)
    sums = np.zeros_like(a.mass_point_mass)
    inertia_sums = np.zeros_like(a.mass_point_inertia)
    for i in range(len(chain.terms)):
        sums[chain.term_mass_point(i)] += a.term_mass[i]
        inertia_sums[chain.term_mass_point(i)] += a.term_inertia[i]
    close(a.mass_point_mass, sums)
    close(a.mass_point_inertia, inertia_sums)


# ------------------------------------------------------------------------- the IO-RAC law
def oracle_law(model, gains: IORACGains, theta, meas, ref, G, B=None):
    """The law of iorac_mj.control.iorac in NumPy on the model's separate terms:
    (u, u_fb, lyapunov, θ_next, ε, ξ)."""
    model.set_parameters(theta)
    q, qd = model.observe(meas)
    eps = q - ref.r
    zeta = ref.rd - gains.K1 @ eps
    zeta_dot = ref.rdd - gains.K1 @ (qd - ref.rd)
    xi = qd - zeta
    tau_model = model.compensation(zeta, zeta_dot)
    phi = model.regressor(zeta, zeta_dot)
    tau_fb = -(G @ xi)
    if gains.feedback == "smc":
        tau_fb = tau_fb - gains.smc_gain * np.tanh(gains.smc_slope * xi)
    if B is None:
        u, u_fb = tau_model + tau_fb, tau_fb
    else:
        u, u_fb = np.linalg.solve(B, tau_model + tau_fb), np.linalg.solve(B, tau_fb)
    lyapunov = 0.5 * xi @ model.mass_matrix() @ xi + 0.5 * eps @ gains.K3 @ eps
    theta_next = theta - gains.dt * gains.gamma_inv * (phi @ xi) if gains.adapt else theta
    return u, u_fb, lyapunov, theta_next, eps, xi


#: (scenario, feedback, fidelity, J_w given as a callable) with the study's gains
LAW_CASES = [
    ("link34", "iorac", "original", False),
    ("link34", "iorac", "corrected", False),
    ("link4", "iorac", "original", False),
    ("disturbance", "iorac", "original", False),
    ("disturbance", "iorac", "corrected", True),
    ("link34", "iorac", "original", True),
    ("disturbance", "pd", "corrected", False),
    ("disturbance", "smc", "original", False),
]


@pytest.mark.parametrize("scenario, feedback, fidelity, callable_jw", LAW_CASES)
def test_iorac_tick_equals_the_oracle(scenario, feedback, fidelity, callable_jw):
    """The controller's tick (the one-kernel path on the chain model) against the NumPy
    law on the model's separate terms: u, u_fb, the extras and the updated θ."""
    config = S.Arm4DConfig(scenario=scenario, fidelity=fidelity)
    gains = S.gains_for(config, feedback)
    if callable_jw:
        Jw = gains.disturbance_jacobian
        gains.disturbance_jacobian = lambda model, Jw=Jw: Jw
    model = T.build_controller_model(T.load(), config.case, fidelity)
    ctrl = IORACController(model, gains)
    oracle_model = T.build_controller_model(T.load(), config.case, fidelity)
    G = ctrl.feedback_gain()
    rng = np.random.default_rng(4)
    for _ in range(N_STATES):
        theta = rng.normal(size=len(ctrl.theta))
        ctrl.theta = theta.copy()
        ctrl.model.set_parameters(theta)
        meas = Measurement(0.0, P.Q_INIT + rng.uniform(-0.5, 0.5, 4), rng.normal(size=4))
        ref = ReferenceSample(0.0, P.Q_INIT + rng.normal(scale=0.1, size=4), *rng.normal(size=(2, 4)))
        out = ctrl.compute(meas, ref)
        u, u_fb, lyap, theta_next, eps, xi = oracle_law(oracle_model, gains, theta, meas, ref, G)
        close(out.u, u)
        close(out.u_feedback, u_fb)
        close(out.extras["xi"], xi)
        close(out.extras["tracking_error"], eps)
        assert abs(out.extras["lyapunov"] - lyap) <= REL * abs(lyap)
        close(ctrl.theta, theta_next)
        close(ctrl.model.theta, theta_next)


class SeparateArm4D(SeparateTerms):
    """The Arm4D model behind the generic path (separate terms, optional input matrix B):
    exercises the law's own kernels instead of the one-kernel chain tick."""

    def __init__(self, inner, B=None):
        self.inner, self.B = inner, B
        self.parameter_names = inner.parameter_names

    def observe(self, measurement):
        return self.inner.observe(measurement)

    def set_parameters(self, theta):
        self.inner.set_parameters(theta)

    def compensation(self, zeta, zeta_dot):
        return self.inner.compensation(zeta, zeta_dot)

    def regressor(self, zeta, zeta_dot):
        return self.inner.regressor(zeta, zeta_dot)

    def mass_matrix(self):
        return self.inner.mass_matrix()

    def input_matrix(self):
        return self.B


@pytest.mark.parametrize("feedback", ["iorac", "pd", "smc"])
@pytest.mark.parametrize("with_B", [False, True])
def test_generic_law_equals_the_oracle(feedback, with_B):
    """The law's kernels around a model's separate terms, with and without an input
    matrix B (the input solve), against the NumPy law."""
    config = S.Arm4DConfig(scenario="disturbance", fidelity="original")
    gains = S.gains_for(config, feedback)
    rng = np.random.default_rng(5)
    B = np.eye(4) + 0.2 * rng.normal(size=(4, 4)) if with_B else None
    model = SeparateArm4D(T.build_controller_model(T.load(), "link34", "original"), B)
    ctrl = IORACController(model, gains)
    oracle_model = T.build_controller_model(T.load(), "link34", "original")
    G = ctrl.feedback_gain()
    for _ in range(N_STATES):
        theta = rng.normal(size=14)
        ctrl.theta = theta.copy()
        model.set_parameters(theta)
        meas = Measurement(0.0, P.Q_INIT + rng.uniform(-0.5, 0.5, 4), rng.normal(size=4))
        ref = ReferenceSample(0.0, P.Q_INIT, *rng.normal(size=(2, 4)))
        out = ctrl.compute(meas, ref)
        u, u_fb, lyap, theta_next, eps, xi = oracle_law(oracle_model, gains, theta, meas, ref, G, B)
        close(out.u, u)
        close(out.u_feedback, u_fb)
        close(out.extras["xi"], xi)
        assert abs(out.extras["lyapunov"] - lyap) <= REL * abs(lyap)
        close(ctrl.theta, theta_next)


def test_feedback_gain_kernel_equals_the_formula():
    config = S.Arm4DConfig(scenario="disturbance")
    gains = S.gains_for(config, "iorac")
    ctrl = S.build_controller(config, "iorac", T.load())
    Jw = S.DISTURBANCE_JW
    close(ctrl.feedback_gain(), gains.c1 * (Jw.T @ Jw + gains.K2))


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_jacobian_assembly_equals_mj_jac_bit_for_bit(models, name):
    """The chain's Jacobians (one kernel from MuJoCo's cdof and subtree COMs) are exactly
    mj_jac's at every term's and load body's point; in forward-difference mode J̇ is
    exactly (J(q + h q̇) − J(q)) · (1/h) with both Jacobians from mj_jac."""
    chain = models[name].chain
    model = chain.model
    shifted = mujoco.MjData(model)
    points = {(t.body_id, tuple(t.offset)) for t in chain.terms} | {
        (ld.body_id, (0.0, 0.0, 0.0)) for ld in chain.loads
    }
    for q, qd, *_ in random_states(models[name], 6):
        chain.update(q, qd)
        shifted.qpos[:] = q
        mujoco.mj_integratePos(model, shifted.qpos, qd, chain.fd_step)
        mujoco.mj_kinematics(model, shifted)
        mujoco.mj_comPos(model, shifted)
        for body, offset in points:
            try:
                J, Jd = chain.point_jacobian(body, offset)
            except KeyError:  # a load body whose reference point is a term's point
                continue
            expected = point_jacobian(model, chain.data, body, np.array(offset))
            np.testing.assert_array_equal(J, expected)
            if chain.jdot_mode == "forward":
                J_shift = point_jacobian(model, shifted, body, np.array(offset))
                np.testing.assert_array_equal(Jd, (J_shift - expected) * (1.0 / chain.fd_step))
