"""The Gymnasium environments: every registered ID passes Gymnasium's checker without a
warning, renders, is deterministic per seed and vectorises; TAWE steps exactly as the
TAWE plant; a residual environment with zero action is the model-based controller's run
of the project's runner; the randomisation is seeded and lands in the models."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import iorac_mj.envs
from iorac_mj.envs import ENV_IDS

IDS = tuple(ENV_IDS)
SHORT = 0.1  # [s] episode length of most tests (25 Arm4D/TAWE steps, 40 WAM steps)


def make(env_id: str, **kwargs):
    kwargs.setdefault("time_limit", SHORT)
    return gymnasium.make(env_id, **kwargs)


def rollout(env, seed: int, actions: np.ndarray):
    obs, info = env.reset(seed=seed)
    out, rewards = [obs], []
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        out.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    return np.array(out), np.array(rewards)


def test_every_id_is_registered_under_the_namespace():
    gymnasium.register_envs(iorac_mj.envs)
    registered = {env_id for env_id in gymnasium.registry if env_id.startswith("iorac_mj/")}
    assert registered == set(IDS)
    assert all(re.fullmatch(r"iorac_mj/[A-Z]\w+-v0", env_id) for env_id in IDS)
    for robot in ("Arm4D", "Tawe", "Wam"):
        assert any(env_id.startswith(f"iorac_mj/{robot}") for env_id in IDS)


@pytest.mark.parametrize("env_id", IDS)
def test_env_checker_passes_without_warnings_and_renders(env_id):
    """Gymnasium's checker (with its render checks) raises no warning; the rgb_array image
    has the requested size, shows a scene and changes when the robot moves."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = make(env_id, render_mode="rgb_array", width=64, height=48)
        check_env(env.unwrapped)
        env.reset(seed=0)
        first = env.render()
        assert first.shape == (48, 64, 3) and first.dtype == np.uint8
        colours = np.unique(first.reshape(-1, 3), axis=0)
        assert len(colours) > 20 and first.std() > 10  # a scene, not a blank frame
        for _ in range(25):
            if any(env.step(np.ones(env.action_space.shape, np.float32))[2:4]):
                break
        assert not np.array_equal(env.render(), first)  # the robot moved
        env.close()


@pytest.mark.parametrize(
    "env_id", ["iorac_mj/Arm4DTrack-v0", "iorac_mj/TaweTremor-v0", "iorac_mj/WamTrackNoisy-v0"]
)
def test_env_checker_passes_residual_and_randomised(env_id):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = make(env_id, residual=True, randomize=True)
        check_env(env.unwrapped, skip_render_check=True)
        env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_spaces_are_float32_with_finite_bounds(env_id):
    env = make(env_id).unwrapped
    for space in (env.action_space, env.observation_space):
        assert (
            space.dtype == np.float32 and np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))
        )
    np.testing.assert_array_equal(env.action_space.low, -1.0)
    np.testing.assert_array_equal(env.action_space.high, 1.0)
    assert len(env.observation_names) == env.observation_space.shape[0]
    assert env.metadata["render_fps"] == pytest.approx(1.0 / env.task.control_timestep)
    obs, _ = env.reset(seed=0)
    # the first entries are the measured coordinates as the plant measures them
    np.testing.assert_allclose(obs[: len(env.task.coordinate_names)], env.measurement.q, atol=1e-6)


def test_render_modes():
    from iorac_mj.envs.arm4d import Arm4DEnv

    env = Arm4DEnv(time_limit=SHORT)
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None  # no render mode: nothing is drawn
    with pytest.raises(ValueError, match="render_mode"):
        Arm4DEnv(render_mode="human")


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_and_actions_give_the_same_observations(env_id):
    rng = np.random.default_rng(3)
    n = 20
    actions = rng.uniform(-0.3, 0.3, (n, make(env_id).action_space.shape[0])).astype(np.float32)
    o1, r1 = rollout(make(env_id), 11, actions)
    o2, r2 = rollout(make(env_id), 11, actions)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)
    o3, _ = rollout(make(env_id), 12, actions)
    assert not np.array_equal(o1, o3)  # another seed, another episode
    # reset() continues from the seeded stream: the same episode seeds again
    env_a, env_b = make(env_id), make(env_id)
    seeds = []
    for env in (env_a, env_b):
        env.reset(seed=11)
        seeds.append([env.reset()[1]["episode_seed"] for _ in range(2)])
    assert seeds[0] == seeds[1] and seeds[0][0] != seeds[0][1]


@pytest.mark.parametrize("mode", ["sync", "async"])
@pytest.mark.parametrize("env_id", IDS)
def test_vectorised_envs_are_the_single_envs(env_id, mode):
    """make_vec with 2 environments: sub-environment i seeded ``seed + i`` gives the
    observations of a single environment with that seed."""
    n_steps = 6
    vec = gymnasium.make_vec(env_id, num_envs=2, vectorization_mode=mode, time_limit=SHORT)
    try:
        actions = np.random.default_rng(0).uniform(-0.5, 0.5, (n_steps,) + vec.action_space.shape)
        obs, _ = vec.reset(seed=5)
        seen = [obs]
        for a in actions:
            obs, reward, terminated, truncated, _ = vec.step(a.astype(np.float32))
            seen.append(obs)
            assert reward.shape == (2,) and terminated.shape == (2,)
    finally:
        vec.close()
    seen = np.array(seen)
    assert seen.shape == (n_steps + 1, 2) + vec.single_observation_space.shape
    for i in range(2):
        single, _ = rollout(make(env_id), 5 + i, actions[:, i].astype(np.float32))
        np.testing.assert_array_equal(seen[:, i], single)


# ------------------------------------------------------------------------------ TAWE
@pytest.mark.parametrize("task", ["track", "tremor"])
def test_tawe_env_steps_the_tawe_plant(task):
    """The TAWE environment (rendering at every step) reproduces a TawePlant driven by
    the same motor torques held over the 4 ms control step, plus, in the tremor task, the
    study's tremor on the human inputs and the motor disturbance of the episode seed
    (drawn here by the study's own draw_signals), to 1e-12 over 0.2 s."""
    from iorac_mj.robots import tawe
    from iorac_mj.scenarios import tawe_wki
    from iorac_mj.trajectories import sample_times

    env = make(
        f"iorac_mj/Tawe{task.capitalize()}-v0", time_limit=0.2, render_mode="rgb_array", width=32, height=32
    )
    seed = 4
    env.reset(seed=seed)
    limit = env.unwrapped.task.torque_limit
    plant = tawe.TawePlant(model=tawe.load(scene=True))
    plant.reset()
    n = env.unwrapped.task.n_steps * 2 + 1
    disturbance = np.zeros((n, 4))
    if task == "tremor":
        signals = tawe_wki.draw_signals(seed)
        t = sample_times(n, tawe.TIMESTEP)
        disturbance[:, :2] = signals.tremor.evaluate(t)
        disturbance[:, 2:] = signals.disturbance.evaluate(t)
    rng = np.random.default_rng(1)
    worst, k, done = 0.0, 0, False
    while not done:
        a = rng.uniform(-1, 1, 2)
        _, _, terminated, truncated, info = env.step(a.astype(np.float32))
        env.render()
        done = terminated or truncated
        for _ in range(2):
            plant.apply(np.r_[0.0, 0.0, a.astype(np.float32).astype(float) * limit] + disturbance[k])
            plant.step()
            k += 1
        m, expected = env.unwrapped.measurement, plant.measure(k * tawe.TIMESTEP)
        worst = max(worst, np.max(np.abs(m.q - expected.q)), np.max(np.abs(m.qd - expected.qd)))
        if task == "tremor":
            np.testing.assert_array_equal(info["tremor_torque"], disturbance[k, :2])
    assert not terminated and k == n - 1
    assert worst < 1e-12


def test_tawe_tremor_band_error_is_observed_and_rewarded():
    env = make("iorac_mj/TaweTremor-v0", time_limit=0.4, residual=True)
    obs, info = env.reset(seed=0)
    names = env.unwrapped.observation_names
    band = [i for i, name in enumerate(names) if name.startswith("tremor_band_error/")]
    assert len(band) == 2
    for _ in range(env.unwrapped.task.n_steps):
        obs, reward, terminated, truncated, info = env.step(np.zeros(2, np.float32))
    assert truncated and not terminated
    np.testing.assert_allclose(obs[band], info["tremor_band_error"], rtol=1e-6)
    assert np.all(info["tremor_band_power"] > 0) and 0.0 <= reward <= 1.0
    # the band error is a band-pass of the tracking error: far below the error itself
    # for this slow reference (0.2–0.4 Hz) and a tremor of ~0.1 N m
    assert np.linalg.norm(info["tremor_band_error"]) < np.linalg.norm(info["tracking_error"]) + 0.01


# -------------------------------------------------------------------------- residual
def _study_run(robot: str, seed: int, n_samples: int, env):
    """The model-based controller's run through iorac_mj.sim.simulate, ticking at t = 0."""
    from iorac_mj.robots import arm4d, tawe, wam
    from iorac_mj.scenarios import arm4d as arm4d_study
    from iorac_mj.scenarios import tawe as tawe_study
    from iorac_mj.scenarios import wam as wam_study
    from iorac_mj.sim import ArrayRecorder, Reference, simulate

    observe = None
    if robot == "arm4d":
        config = arm4d_study.Arm4DConfig(scenario="link34", seed=seed)
        plant = arm4d.Arm4DPlant(scene=True)
        controller = arm4d_study.build_controller(config, "iorac", arm4d.load(plant="original"))
        reference = arm4d_study.reference_for(config, n_samples)
        every = 2
    elif robot == "tawe":
        config = tawe_study.TaweConfig(seed=seed)
        plant = tawe.TawePlant(model=tawe.load(scene=True))
        controller = tawe_study.build_controller(config, tawe.load())
        reference = tawe_study.reference_for(config, n_samples)
        every = 2
    else:
        config = wam_study.WamConfig()
        plant = wam.WamPlant(wam.TEST, q0=np.array(config.path_start_q), scene=True)
        controller = wam_study.make_controller("computed_torque", config, wam_study.tune(config))
        observe = controller.observe
        # the WAM task's own reference (not a study's): taken from the environment
        r = env.unwrapped.task.episode.reference
        reference = Reference(r.t[:n_samples], r.r[:n_samples], r.rd[:n_samples], r.rdd[:n_samples])
        every = 5
    arrays = ArrayRecorder()
    simulate(
        plant,
        controller,
        reference,
        control_every=every,
        first_tick=0,
        recorders=[arrays],
        progress=False,
        observe=observe,
    )
    return arrays.result(), every


@pytest.mark.parametrize(
    "robot, env_id",
    [("arm4d", "iorac_mj/Arm4DTrack-v0"), ("tawe", "iorac_mj/TaweTrack-v0"), ("wam", "iorac_mj/WamTrack-v0")],
)
def test_residual_with_zero_action_is_the_model_based_run(robot, env_id):
    """IO-RAC (Arm4D, TAWE) and computed torque with the joint-1 EKF (WAM) built by the
    studies, run by the project's runner on the study's reference of the same seed,
    ticking at t = 0: the residual environment with zero action follows the same
    trajectory, applies the same torques and reports the same estimates."""
    seed = 6
    env = make(env_id, time_limit=0.2, residual=True)
    env.reset(seed=seed)
    qs, torques, estimates = [env.unwrapped.measurement.q], [], []
    for _ in range(env.unwrapped.task.n_steps):
        _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape, np.float32))
        qs.append(env.unwrapped.measurement.q)
        torques.append(info["torque"])
        estimates.append(info["parameter_estimates"])
        np.testing.assert_array_equal(info["torque"], info["controller_torque"])
    assert truncated and not terminated
    every = env.unwrapped.task.control_every
    arrays, _ = _study_run(robot, seed, len(qs) * every - every + 1, env)
    np.testing.assert_allclose(np.array(qs), arrays["q"][::every], rtol=0, atol=1e-12)
    index = env.unwrapped.task.action_index
    np.testing.assert_allclose(np.array(torques), arrays["u"][:-1:every, index], rtol=0, atol=1e-12)
    if robot != "wam":
        assert np.abs(estimates[-1]).max() > 0  # adapting
        np.testing.assert_allclose(estimates[-1], arrays["p_hat"][-1], rtol=0, atol=1e-12)


def test_residual_action_is_added_to_the_controller_torque():
    env = make("iorac_mj/Arm4DHold-v0", residual=True, residual_scale=0.05)
    env.reset(seed=0)
    limit = env.unwrapped.task.torque_limit
    a = np.array([1.0, -1.0, 0.5, 0.0], np.float32)
    _, _, _, _, info = env.step(a)
    np.testing.assert_allclose(
        info["torque"], np.clip(info["controller_torque"] + 0.05 * a * limit, -limit, limit)
    )
    assert set(info["controller_extras"]) >= {"lyapunov"}
    assert len(env.unwrapped.parameter_names) == info["parameter_estimates"].size == 14


def test_actions_are_normalised_torques():
    env = make("iorac_mj/WamTrack-v0")
    env.reset(seed=0)
    from iorac_mj.robots import wam

    _, _, _, _, info = env.step(np.full(7, 0.5, np.float32))
    np.testing.assert_allclose(info["torque"], 0.5 * wam.TORQUE_LIMITS, rtol=1e-7)
    _, _, _, _, info = env.step(np.full(7, 3.0, np.float32))  # clipped to the limits
    np.testing.assert_allclose(info["torque"], wam.TORQUE_LIMITS)


# ----------------------------------------------------------------- episodes, seeds
def test_episode_seed_is_the_study_seed():
    """Episode seed N draws the study's ``--seed N`` reference (and disturbance)."""
    from iorac_mj.scenarios import arm4d as study

    env = make("iorac_mj/Arm4DTrack-v0", disturbance=True)
    _, info = env.reset(seed=9)
    assert info["episode_seed"] == 9
    episode = env.unwrapped.task.episode
    expected = study.reference_for(
        study.Arm4DConfig(scenario="disturbance", seed=9), episode.reference.n_samples
    )
    np.testing.assert_array_equal(episode.reference.r, expected.r)
    np.testing.assert_array_equal(episode.reference.disturbance, expected.disturbance)


def test_divergence_terminates_and_the_time_limit_truncates():
    env = make("iorac_mj/Arm4DTrack-v0", time_limit=0.04)  # 10 control steps
    env.reset(seed=0)
    flags = [env.step(np.zeros(4, np.float32))[2:4] for _ in range(10)]
    assert flags == [(False, False)] * 9 + [(False, True)]
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.step(np.zeros(4, np.float32))
    env.reset(seed=0)
    env.unwrapped.simulation.plant.data.qvel[:] = 150.0  # beyond the 100 rad/s bound
    obs, reward, terminated, truncated, _ = env.step(np.zeros(4, np.float32))
    assert terminated and not truncated and reward == 0.0
    assert obs in env.observation_space  # clipped to the bounds


# ------------------------------------------------------------------ randomisation
def test_randomisation_is_off_by_default():
    env = make("iorac_mj/Arm4DTrack-v0")
    _, info = env.reset(seed=0)
    assert "randomization" not in info
    plant = env.unwrapped.simulation.plant
    env.reset(seed=1)
    assert env.unwrapped.simulation.plant is plant  # one nominal plant


def test_arm4d_randomisation_is_seeded_and_lands_in_the_model():
    from iorac_mj.envs.core import Randomization
    from iorac_mj.robots import arm4d

    ranges = Randomization()
    env = make("iorac_mj/Arm4DTrack-v0", randomize=True)
    _, info = env.reset(seed=3)
    drawn = info["randomization"]
    low, high = ranges.link_mass
    assert np.all((drawn["link_mass"] >= low) & (drawn["link_mass"] <= high))
    model = env.unwrapped.simulation.plant.model
    for k, name in enumerate(arm4d.LINK_NAMES):
        nominal = arm4d.DEFAULT_PARAMETERS.links[k]
        assert model.body(name).mass[0] == pytest.approx(nominal.mass * drawn["link_mass"][k], rel=1e-12)
        np.testing.assert_allclose(
            model.body(f"{name}_weight").pos, np.asarray(nominal.com) * drawn["link_com"][k], rtol=1e-12
        )
    damping = arm4d.DEFAULT_PARAMETERS.damping * drawn["joint_damping"]
    np.testing.assert_allclose(model.dof_damping, damping, rtol=1e-12)
    _, again = make("iorac_mj/Arm4DTrack-v0", randomize=True).reset(seed=3)
    for key, value in drawn.items():
        np.testing.assert_array_equal(again["randomization"][key], value)
    _, other = env.reset(seed=4)
    assert not np.array_equal(other["randomization"]["link_mass"], drawn["link_mass"])
    # ranges given as a mapping: the others keep their defaults
    env = make("iorac_mj/Arm4DHold-v0", randomize={"link_mass": (2.0, 2.0)})
    _, info = env.reset(seed=0)
    np.testing.assert_array_equal(info["randomization"]["link_mass"], 2.0)
    from iorac_mj.errors import ConfigError

    with pytest.raises(ConfigError, match="unknown entries"):
        make("iorac_mj/Arm4DTrack-v0", randomize={"gravity": (0.9, 1.1)})
    with pytest.raises(ConfigError, match="link_mass"):
        make("iorac_mj/Arm4DTrack-v0", randomize={"link_mass": (1.2, 0.8)})


def test_tawe_randomisation_of_the_human_and_the_tremor():
    from iorac_mj.robots import tawe
    from iorac_mj.scenarios import tawe_wki
    from iorac_mj.trajectories import HarmonicSignal

    env = make("iorac_mj/TaweTremor-v0", randomize=True)
    _, info = env.reset(seed=2)
    drawn = info["randomization"]
    model = env.unwrapped.simulation.plant.model
    nominal = tawe.DEFAULT_PARAMETERS
    assert model.body("hand_adjust").mass[0] == pytest.approx(
        nominal.hand.mass * drawn["hand_mass"], rel=1e-12
    )
    assert model.tendon_damping[model.tendon("rud_rate").id] == pytest.approx(
        nominal.b_hand * drawn["hand_damping"], rel=1e-12
    )
    assert -1.0 <= drawn["tremor_frequency"] <= 1.0 and 0.5 <= drawn["tremor_amplitude"] <= 1.5
    tremor = tawe_wki.draw_signals(2).tremor
    a = drawn["tremor_amplitude"]
    moved = HarmonicSignal(
        tremor.frequencies + drawn["tremor_frequency"], a * tremor.sin_amplitudes, a * tremor.cos_amplitudes
    )
    t = np.arange(env.unwrapped.task.n_samples) * tawe.TIMESTEP
    np.testing.assert_allclose(
        env.unwrapped.task.episode.reference.disturbance[:, :2], moved.evaluate(t), rtol=1e-12
    )


def test_wam_randomisation_scales_the_joint1_noise():
    from iorac_mj.envs import wam as wam_env

    env = make("iorac_mj/WamTrackNoisy-v0", randomize={"sensor_noise": (0.5, 0.5)})
    env.reset(seed=0)
    assert env.unwrapped.simulation.plant.noise_std == pytest.approx(0.5 * wam_env.NOISE_STD)
    clean = make("iorac_mj/WamTrack-v0", randomize=True)
    clean.reset(seed=0)
    assert clean.unwrapped.simulation.plant.noise_std == 0.0  # no noise model: nothing to scale


# ------------------------------------------------------------- TAWE attachment
COMPLIANT = {"strap": "compliant"}  # the documented defaults: 3000 N/m, 10 N·m/rad


def test_env_checker_passes_with_a_compliant_misaligned_strap():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        att = {**COMPLIANT, "misalignment": (0.002, 0.0, -0.001, 0.0, 0.02, 0.0)}
        env = make("iorac_mj/TaweTremor-v0", attachment=att, residual=True)
        check_env(env.unwrapped, skip_render_check=True)
        env.close()


def test_tawe_info_carries_the_strap_wrench():
    """With the compliant strap, info's force is the strap's spring–damper law, KT·x + BT·ẋ
    on the slides (the slides run along the hand's IMU2 axes: zero misalignment), its
    displacement the slides' travel (the weld holds the exoskeleton on the strap); the
    environment steps the TawePlant of that attachment (driven here by the same inputs) and
    reports its interaction with the input of the last plant step."""
    from iorac_mj.robots import tawe

    att = tawe.Attachment(strap="compliant")
    env = make("iorac_mj/TaweTrack-v0", time_limit=0.1, attachment=att)
    _, info = env.reset(seed=0)
    np.testing.assert_allclose(info["interaction_wrench"], np.zeros(6), rtol=0, atol=1e-20)  # strap at rest
    plant = tawe.TawePlant(model=tawe.load(scene=True, attachment=att), attachment=att)
    plant.reset()
    m, d = plant.model, plant.data
    qpos = [int(m.jnt_qposadr[m.joint(j).id]) for j in tawe.STRAP_JOINTS[:3]]
    dofs = [int(m.jnt_dofadr[m.joint(j).id]) for j in tawe.STRAP_JOINTS[:3]]
    (kt, _), (bt, _) = att.stiffness, att.damping
    limit = env.unwrapped.task.torque_limit
    rng = np.random.default_rng(2)
    done, worst, moved = False, 0.0, 0.0
    while not done:
        a = rng.uniform(-1, 1, 2).astype(np.float32)
        _, _, terminated, truncated, info = env.step(a)
        done = terminated or truncated
        for _ in range(2):
            plant.apply(np.r_[0.0, 0.0, a.astype(float) * limit])
            plant.step()
        np.testing.assert_array_equal(env.unwrapped.simulation.plant.data.qpos, d.qpos)
        expected = plant.interaction()
        np.testing.assert_array_equal(info["interaction_wrench"], expected.wrench)
        np.testing.assert_array_equal(info["interaction_displacement"], expected.displacement)
        assert info["interaction_power"] == expected.power
        spring = kt * d.qpos[qpos] + bt * d.qvel[dofs]
        worst = max(worst, float(np.max(np.abs(info["interaction_wrench"][:3] - spring))))
        np.testing.assert_allclose(info["interaction_displacement"][:3], d.qpos[qpos], rtol=0, atol=1e-8)
        moved = max(moved, float(np.max(np.abs(d.qpos[qpos]))))
    assert not terminated
    assert moved > 1e-5  # the strap stretched (so the comparison tests something)
    assert worst < 1e-9 * kt * moved


def test_tawe_rigid_default_is_unchanged_and_reports_the_weld_wrench():
    """No attachment, None and the study's rigid weld given explicitly are the same
    environment (the MJCF's model, no strap joints); its info carries the weld's wrench
    (about the hand's weight at rest: 0.656 kg · g on the exoskeleton's share, nonzero),
    with no displacement beyond the closure tolerance."""
    from iorac_mj.robots import tawe

    actions = np.random.default_rng(4).uniform(-0.5, 0.5, (10, 2)).astype(np.float32)
    runs = []
    for kwargs in ({}, {"attachment": None}, {"attachment": tawe.RIGID_ATTACHMENT}, {"attachment": {}}):
        env = make("iorac_mj/TaweTrack-v0", **kwargs)
        assert env.unwrapped.simulation.plant.model.nq == tawe.load().nq
        assert not tawe.has_strap(env.unwrapped.simulation.plant.model)
        runs.append(rollout(env, 3, actions))
        _, _, _, _, info = env.step(actions[0])
        assert np.linalg.norm(info["interaction_wrench"][:3]) > 0.1
        assert np.max(np.abs(info["interaction_displacement"])) < 1e-6
    for obs, rewards in runs[1:]:
        np.testing.assert_array_equal(obs, runs[0][0])
        np.testing.assert_array_equal(rewards, runs[0][1])


def test_tawe_strap_runs_are_deterministic():
    actions = np.random.default_rng(5).uniform(-0.5, 0.5, (8, 2)).astype(np.float32)

    def run(seed):
        env = make("iorac_mj/TaweTremor-v0", attachment=COMPLIANT)
        env.reset(seed=seed)
        out = [env.step(a)[4]["interaction_wrench"] for a in actions]
        return np.array(out)

    first = run(1)
    np.testing.assert_array_equal(first, run(1))
    assert not np.array_equal(first, run(2))  # another tremor, another wrench


def test_tawe_randomisation_draws_the_strap_stiffness_and_misalignment():
    """The attachment's entries are off by default (rigid weld kept, nothing drawn); when
    on they are seeded, land in the model (strap joint stiffness and damping, the damping
    scaled by √factor) and in the plant's attachment; the stiffness is not drawn for the
    rigid weld."""
    import math

    from iorac_mj.envs import tawe as tawe_env
    from iorac_mj.robots import tawe

    _, info = make("iorac_mj/TaweTrack-v0", randomize=True).reset(seed=2)
    assert not set(info["randomization"]) & set(tawe_env.STRAP_RANDOMIZATION)
    ranges = tawe_env.STRAP_RANDOMIZATION
    env = make("iorac_mj/TaweTrack-v0", randomize=ranges, attachment=COMPLIANT)
    _, info = env.reset(seed=2)
    drawn = info["randomization"]
    f = drawn["strap_stiffness"]
    assert 0.7 <= f <= 1.5 and f != 1.0
    assert drawn["misalignment_mm"].shape == (3,) and np.all(np.abs(drawn["misalignment_mm"]) <= 5.0)
    plant = env.unwrapped.simulation.plant
    att = plant.attachment
    np.testing.assert_allclose(att.stiffness, np.multiply(tawe.DEFAULT_STRAP_STIFFNESS, f), rtol=1e-15)
    np.testing.assert_allclose(att.damping, np.multiply(tawe.DEFAULT_STRAP_DAMPING, math.sqrt(f)), rtol=1e-15)
    np.testing.assert_allclose(att.misalignment[:3], 1e-3 * drawn["misalignment_mm"], rtol=1e-15)
    np.testing.assert_allclose(att.misalignment[3:], np.radians(drawn["misalignment_deg"]), rtol=1e-15)
    m = plant.model
    assert m.jnt_stiffness[m.joint("strap_x").id] == pytest.approx(att.stiffness[0], rel=1e-15)
    assert m.jnt_stiffness[m.joint("strap_rz").id] == pytest.approx(att.stiffness[1], rel=1e-15)
    assert m.dof_damping[m.jnt_dofadr[m.joint("strap_y").id]] == pytest.approx(att.damping[0], rel=1e-15)
    # seeded: the same seed draws the same, another seed another
    _, again = make("iorac_mj/TaweTrack-v0", randomize=ranges, attachment=COMPLIANT).reset(seed=2)
    for key in ranges:
        np.testing.assert_array_equal(again["randomization"][key], drawn[key])
    _, other = env.reset(seed=3)
    assert other["randomization"]["strap_stiffness"] != f
    # the rigid weld: the misalignment drawn, no stiffness
    _, rigid = make("iorac_mj/TaweTrack-v0", randomize=ranges).reset(seed=2)
    assert "strap_stiffness" not in rigid["randomization"] and "misalignment_deg" in rigid["randomization"]


def test_tawe_attachment_bad_values_are_one_line_errors():
    from iorac_mj.envs.core import Randomization
    from iorac_mj.errors import ConfigError

    cases = [
        ({"attachment": {"strap": "soft"}}, "strap must be one of rigid, compliant"),
        ({"attachment": {"strap": "compliant", "stiffness": (-1.0, 10.0)}}, "must be > 0"),
        ({"attachment": {"stiffnes": (1.0, 1.0)}}, "unknown fields"),
        ({"attachment": "compliant"}, "expected a tawe.Attachment"),
        ({"plant_kwargs": {"attachment": None}}, "attachment="),
    ]
    for kwargs, message in cases:
        with pytest.raises(ConfigError, match=message) as err:
            make("iorac_mj/TaweTrack-v0", **kwargs)
        assert "\n" not in str(err.value)
    with pytest.raises(ConfigError, match="within ±90"):
        Randomization(misalignment_deg=(-90.0, 5.0))
    assert Randomization(misalignment_mm=(-5.0, 5.0)).misalignment_mm == (-5.0, 5.0)  # offsets may be < 0


# -------------------------------------------------------------------------- README
def _readme_section(title: str) -> str:
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    start = text.index(f"\n## {title}\n")
    end = text.find("\n## ", start + 1)
    return text[start : end if end > 0 else None]


def test_readme_environment_snippets_run():
    section = _readme_section("Environments")
    snippets = re.findall(r"```python\n(.*?)```", section, re.S)
    assert len(snippets) >= 2
    for code in snippets:
        exec(compile(code, "README.md (Environments)", "exec"), {})
    # the table names every registered ID
    for env_id in IDS:
        assert f"`{env_id}`" in section


def test_arm4d_iorac_options_reach_the_residual_controller():
    """``iorac_options``: the rigid plant with the consistent bodies and the robust update
    gives the 20-parameter controller the study builds for the same options (same torques
    and estimates over the first steps, zero action); unknown or inconsistent options are
    one ConfigError at construction."""
    from iorac_mj.errors import ConfigError
    from iorac_mj.robots import arm4d
    from iorac_mj.scenarios import arm4d as arm4d_study
    from iorac_mj.sim import ArrayRecorder, simulate

    options = {"uncertain_body": "consistent", "adaptation": "robust"}
    env = make("iorac_mj/Arm4DTrack-v0", time_limit=0.04, residual=True, plant="rigid", iorac_options=options)
    env.reset(seed=3)
    assert len(env.unwrapped.parameter_names) == 20
    torques = []
    for _ in range(env.unwrapped.task.n_steps):
        _, _, _, _, info = env.step(np.zeros(4, np.float32))
        torques.append(info["torque"])
    config = arm4d_study.Arm4DConfig(scenario="link34", seed=3, plant="rigid", **options)
    n = 2 * len(torques) + 1
    arrays = ArrayRecorder()
    simulate(
        arm4d.Arm4DPlant(plant="rigid", scene=True),
        arm4d_study.build_controller(config, "iorac", arm4d.load(plant="original")),
        arm4d_study.reference_for(config, n),
        control_every=2,
        first_tick=0,
        recorders=[arrays],
        progress=False,
    )
    a = arrays.result()
    np.testing.assert_allclose(np.array(torques), a["u"][:-1:2], rtol=0, atol=1e-12)
    np.testing.assert_allclose(info["parameter_estimates"], a["p_hat"][-1], rtol=0, atol=1e-12)
    with pytest.raises(ConfigError, match="unknown"):
        make("iorac_mj/Arm4DTrack-v0", iorac_options={"gains": "study"})
    with pytest.raises(ConfigError, match="rigid plant"):
        make("iorac_mj/Arm4DTrack-v0", iorac_options={"uncertain_body": "consistent"})


def test_arm4d_controller_options_as_keywords_equal_iorac_options():
    """The scenario's controller options as keywords, named as the experiments name them
    (``gymnasium.make(..., adaptation="robust")``, and the dm_control suite's task
    functions), build the same controller as ``iorac_options``; unknown names list the
    valid ones, and one option given two ways must agree."""
    from iorac_mj import envs
    from iorac_mj.errors import ConfigError

    by_keyword = make("iorac_mj/Arm4DTrack-v0", time_limit=0.04, residual=True, adaptation="robust")
    by_mapping = make(
        "iorac_mj/Arm4DTrack-v0", time_limit=0.04, residual=True, iorac_options={"adaptation": "robust"}
    )
    study_law = make("iorac_mj/Arm4DTrack-v0", time_limit=0.04, residual=True)
    runs = []
    for env in (by_keyword, by_mapping, study_law):
        env.reset(seed=1)
        runs.append(
            [env.step(np.zeros(4, np.float32))[4]["torque"] for _ in range(env.unwrapped.task.n_steps)]
        )
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])  # the option reached the controller
    assert by_keyword.unwrapped.task.iorac_options == {"adaptation": "robust"}
    with pytest.raises(ConfigError, match="unknown option.*gains.*takes fidelity, uncertain_body"):
        make("iorac_mj/Arm4DTrack-v0", gains="study")
    with pytest.raises(ConfigError, match="given twice"):
        make("iorac_mj/Arm4DTrack-v0", adaptation="robust", iorac_options={"adaptation": "study"})
    with pytest.raises(ConfigError, match="adaptation"):
        make("iorac_mj/Arm4DTrack-v0", adaptation="fast")  # the scenario's own validation
    dm_env = envs.load("arm4d", "track", task_kwargs={"adaptation": "robust", "time_limit": 0.04})
    assert dm_env.task.logic.iorac_options == {"adaptation": "robust"}
    with pytest.raises(ConfigError, match="unknown option"):
        envs.load("arm4d", "hold", task_kwargs={"gains": "study"})


def test_tawe_scenario_options_as_keywords():
    """The TAWE environments take the scenario's options under the experiments' names:
    ``strap="compliant", misalignment=(...)`` builds the same attachment as
    ``tawe_no_wki --strap compliant --misalignment=...``, the controller options as
    keywords equal ``iorac_options``; unknown names list both sets; two ways at once refused."""
    from iorac_mj import envs
    from iorac_mj.errors import ConfigError
    from iorac_mj.scenarios.tawe import attachment_from_options

    env = make("iorac_mj/TaweTrack-v0", time_limit=0.02, strap="compliant", misalignment=(2, 2, 2, 2, 2, 2))
    expected = attachment_from_options("compliant", None, None, "2,2,2,2,2,2")
    assert env.unwrapped.task.attachment == expected and expected.strap == "compliant"
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(2, np.float32))
    assert np.all(np.isfinite(info["interaction_wrench"]))  # the strap's wrench is recorded
    robust = make("iorac_mj/TaweTrack-v0", time_limit=0.02, interaction_robust=True)
    assert robust.unwrapped.task.iorac_options == {"interaction_robust": True}
    with pytest.raises(ConfigError, match="unknown option.*stiffness_kt.*attachment: strap"):
        make("iorac_mj/TaweTrack-v0", stiffness_kt=3000)
    with pytest.raises(ConfigError, match="either as attachment= or as strap"):
        make("iorac_mj/TaweTrack-v0", strap="compliant", attachment={"kind": "compliant"})
    with pytest.raises(ConfigError, match="--misalignment"):
        make("iorac_mj/TaweTrack-v0", misalignment=(1, 2))
    dm_env = envs.load("tawe", "tremor", task_kwargs={"strap": "compliant", "time_limit": 0.02})
    assert dm_env.task.logic.attachment.strap == "compliant"
