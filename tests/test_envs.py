"""The dm_control environments: one parameterised test over every (domain, task), as the
dm_control suite does."""

from __future__ import annotations

import numpy as np
import pytest
from dm_env import StepType

from iorac_mj import envs


@pytest.mark.parametrize("domain, task", envs.ALL_TASKS)
def test_environment_runs_and_is_deterministic(domain, task):
    def rollout(seed):
        env = envs.load(domain, task, task_kwargs={"random": seed, "time_limit": 0.2})
        spec = env.action_spec()
        rng = np.random.default_rng(0)
        ts = env.reset()
        assert ts.step_type == StepType.FIRST
        obs_spec = env.observation_spec()
        assert set(ts.observation) == set(obs_spec)
        for name, value in ts.observation.items():
            assert value.shape == obs_spec[name].shape, name
        rewards, angles = [], []
        while not ts.last():
            action = np.clip(rng.normal(size=spec.shape), spec.minimum, spec.maximum)  # ~1 N m
            ts = env.step(action)
            assert 0.0 <= ts.reward <= 1.0
            rewards.append(ts.reward)
            angles.append(ts.observation["joint_angles"])
        assert len(rewards) > 10
        return np.array(rewards), np.array(angles), ts.observation["reference_angles"]

    r1, q1, ref1 = rollout(3)
    r2, q2, ref2 = rollout(3)
    assert np.array_equal(q1, q2) and np.array_equal(r1, r2) and np.array_equal(ref1, ref2)
    _, _, ref3 = rollout(4)
    assert not np.array_equal(ref1, ref3)  # another seed, another reference


def test_arm4d_physics_is_the_study_plant():
    """The environment steps the same model as the studies: one env step of 4 ms with zero
    torque equals two mj_step calls of the Arm4D plant."""
    import mujoco

    from iorac_mj.robots import arm4d

    env = envs.load("arm4d", "track", task_kwargs={"random": 0})
    env.reset()
    q0 = env.physics.joint_angles()
    env.step(np.zeros(4))
    model = arm4d.load(scene=True)
    data = mujoco.MjData(model)
    data.qpos[:] = q0
    for _ in range(2):
        mujoco.mj_step(model, data)
    assert np.allclose(env.physics.joint_angles(), data.qpos, atol=1e-12)


def test_unknown_names():
    with pytest.raises(ValueError, match="unknown domain"):
        envs.load("hand", "track")
    with pytest.raises(ValueError, match="unknown task"):
        envs.load("arm4d", "juggle")


@pytest.mark.parametrize("name, nq", [("arm4d", 4), ("wam", 7), ("tawe", None)])
def test_robot_registry(name, nq):
    from iorac_mj import robots

    model = robots.load(name)
    assert model.opt.timestep > 0
    if nq is not None:
        assert model.nq == nq
    with pytest.raises(ValueError, match="unknown robot"):
        robots.load("hand")


@pytest.mark.parametrize("domain, task", envs.ALL_TASKS)
def test_episodes_start_in_the_domains_keyframe(domain, task):
    """Arm4D episodes start in the ``home`` keyframe (the study's q0), WAM episodes in
    ``path_start`` (the study's path start), TAWE episodes in the closed pose the plant
    finds from its ``home`` keyframe (q_p = 0), at rest, with the reference about that pose."""
    import mujoco

    from iorac_mj.robots import tawe

    env = envs.load(domain, task, task_kwargs={"random": 1})
    for _ in range(2):
        ts = env.reset()
        model = env.physics.model.ptr
        if domain == "tawe":
            qpos = tawe.TawePlant(model=tawe.load(scene=True)).measure(0.0).q
            reference_about = np.zeros(2)
        else:
            key = {"arm4d": "home", "wam": "path_start"}[domain]
            qpos = model.key_qpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, key)]
            reference_about = qpos
        if task == "track_noisy":  # joint 1 is measured with the study's noise (σ = 0.0226 rad)
            np.testing.assert_array_equal(env.physics.joint_angles(), qpos)
            assert np.all(np.abs(ts.observation["joint_angles"] - qpos) <= 5 * 0.0226)
            np.testing.assert_array_equal(ts.observation["joint_angles"][1:], qpos[1:])
        else:
            np.testing.assert_array_equal(ts.observation["joint_angles"], qpos)
        np.testing.assert_array_equal(ts.observation["joint_velocities"], np.zeros_like(qpos))
        assert env.physics.data.time == 0.0
        ref = ts.observation["reference_angles"]
        assert np.all(np.abs(ref - reference_about) < 1.0)  # reference amplitudes are below 1 rad
        env.step(np.zeros(env.action_spec().shape))


def test_robots_load_every_robot_package_by_name():
    """robots.ROBOTS names every robot module under iorac_mj/robots (no table to keep in
    sync) and robots.load(name, **kw) is that module's load(**kw)."""
    import importlib
    import pkgutil

    from iorac_mj import robots

    found = {m.name for m in pkgutil.iter_modules(robots.__path__)} - {"inertial"}
    assert set(robots.ROBOTS) == found
    for name in robots.ROBOTS:
        direct = importlib.import_module(f"iorac_mj.robots.{name}").load()
        by_name = robots.load(name)
        assert by_name is not direct and by_name.nbody == direct.nbody and by_name.nq == direct.nq
        np.testing.assert_array_equal(by_name.body_mass, direct.body_mass)
    rigid = robots.load("arm4d", plant="rigid")
    assert rigid.nbody == 6 and rigid.opt.gravity[2] < 0  # keyword arguments reach arm4d.load
    with pytest.raises(ValueError, match="choose from arm4d, tawe, wam"):
        robots.load("hand")


def test_tawe_domain_steps_the_tawe_plant():
    """The dm_control TAWE domain (its physics stepped by the simulation, the damping
    refreshed in every plant step) reproduces a TawePlant driven by the same motor
    torques, held over the 4 ms control step, to 1e-12 over 0.4 s; the named accessors
    read the plant's state."""
    from iorac_mj.robots import tawe

    env = envs.load("tawe", "track", task_kwargs={"random": 2, "time_limit": 0.4})
    plant = tawe.TawePlant(model=tawe.load(scene=True))
    plant.reset()
    ts = env.reset()
    rng = np.random.default_rng(7)
    worst = 0.0
    while not ts.last():
        torque = rng.uniform(-1.0, 1.0, 2) * env.action_spec().maximum
        ts = env.step(torque)
        for _ in range(2):
            plant.apply(np.r_[0.0, 0.0, torque])
            plant.step()
        expected = plant.measure(0.0)
        worst = max(worst, float(np.max(np.abs(ts.observation["joint_angles"] - expected.q))))
        worst = max(worst, float(np.max(np.abs(ts.observation["joint_velocities"] - expected.qd))))
        np.testing.assert_array_equal(env.physics.joint_angles(), ts.observation["joint_angles"][3:])
        np.testing.assert_array_equal(env.physics.wrist_angles(), ts.observation["joint_angles"][:3])
    assert worst < 1e-12
    # the physics' poses are those of the current state (after mj_step the plant's lag one step)
    from iorac_mj.render import update_pose_quantities

    update_pose_quantities(plant.model, plant.data)
    np.testing.assert_allclose(env.physics.hand_position(), plant.data.site("imu2").xpos, atol=1e-12)


@pytest.mark.parametrize("domain, task", envs.ALL_TASKS)
def test_action_specs_are_the_torque_limits(domain, task):
    """Actions are motor torques bounded by the task's torque limits: the WAM's motor
    ctrlrange, the documented bounds of the Arm4D and TAWE motors."""
    from iorac_mj.envs import arm4d, tawe
    from iorac_mj.robots import wam

    env = envs.load(domain, task, task_kwargs={"random": 0, "time_limit": 0.1})
    spec = env.action_spec()
    limit = {"arm4d": arm4d.TORQUE_LIMIT, "tawe": tawe.TORQUE_LIMIT, "wam": wam.TORQUE_LIMITS}[domain]
    np.testing.assert_array_equal(spec.maximum, limit)
    np.testing.assert_array_equal(spec.minimum, -limit)
    if domain == "wam":
        np.testing.assert_array_equal(spec.maximum, env.physics.model.actuator_ctrlrange[:, 1])


def test_dm_control_refuses_randomisation():
    from iorac_mj.envs import arm4d, dm_task
    from iorac_mj.errors import ConfigError

    with pytest.raises(ConfigError, match="Gymnasium"):
        dm_task.environment(arm4d.Arm4DTrack(randomize=True), arm4d.Physics)


def test_tawe_domain_with_a_compliant_strap():
    """The dm_control TAWE domain takes ``attachment=``: it steps the TawePlant of that
    attachment (to 1e-12 over 0.1 s, the same motor torques held over 4 ms, deterministic
    per seed) and ``physics.interaction()`` is that plant's interaction."""
    from iorac_mj.robots import tawe

    att = tawe.Attachment(strap="compliant", misalignment=(0.001, 0.0, 0.0, 0.0, 0.0, 0.01))

    def run():
        env = envs.load("tawe", "track", task_kwargs={"random": 2, "time_limit": 0.1, "attachment": att})
        assert tawe.has_strap(env.physics.model.ptr)
        plant = tawe.TawePlant(model=tawe.load(scene=True, attachment=att), attachment=att)
        plant.reset()
        ts = env.reset()
        rng = np.random.default_rng(7)
        worst, wrenches = 0.0, []
        while not ts.last():
            torque = rng.uniform(-1.0, 1.0, 2) * env.action_spec().maximum
            ts = env.step(torque)
            for _ in range(2):
                plant.apply(np.r_[0.0, 0.0, torque])
                plant.step()
            worst = max(worst, float(np.max(np.abs(ts.observation["joint_angles"] - plant.measure(0.0).q))))
            wrench = env.physics.interaction().wrench
            np.testing.assert_array_equal(wrench, plant.interaction().wrench)
            wrenches.append(wrench)
        assert worst < 1e-12
        return np.array(wrenches)

    first = run()
    assert np.max(np.abs(first)) > 0.01
    np.testing.assert_array_equal(first, run())


def test_environment_steps_are_the_runners_steps():
    """One runner: a Gymnasium episode with a fixed action sequence steps the plant exactly
    as :func:`iorac_mj.sim.simulate` does with a controller returning the same torques on
    the same control ticks (t = 0, 4 ms, …) and the episode's reference and disturbance."""
    import gymnasium

    from iorac_mj.interfaces import ControlOutput, Reference
    from iorac_mj.sim import ArrayRecorder, simulate

    env = gymnasium.make("iorac_mj/Arm4DTrack-v0", time_limit=0.2, disturbance=True)
    env.reset(seed=4)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (20, 4))
    angles = []
    for a in actions:
        env.step(a.astype(np.float32))
        angles.append(env.unwrapped.measurement.q.copy())
    task = env.unwrapped.task
    torques = np.clip(actions.astype(np.float32).astype(float), -1, 1) * task.torque_limit

    class Replay:
        parameter_names = ()
        parameters = np.zeros(0)

        def reset(self, measurement):
            self.i = 0

        def compute(self, measurement, ref):
            u = torques[min(self.i, len(torques) - 1)]  # the last sample's tick holds over no step
            self.i += 1
            return ControlOutput(u, np.zeros(4))

    episode = task.episode
    ref = episode.reference
    n = 2 * len(actions) + 1
    arrays = ArrayRecorder()
    simulate(
        episode.plant,
        Replay(),
        Reference(ref.t[:n], ref.r[:n], ref.rd[:n], ref.rdd[:n], ref.disturbance[:n]),
        control_every=2,
        first_tick=0,
        recorders=[arrays],
        progress=False,
    )
    np.testing.assert_array_equal(np.array(angles), arrays.result()["q"][2::2])
