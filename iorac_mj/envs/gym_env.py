"""The Gymnasium side of a :class:`~iorac_mj.envs.core.TrackingTask`:
:class:`TrackingEnv`, the base of every registered environment (``iorac_mj/<Name>-v0``).

Spaces (float32): the action is the motor torque normalised by the torque limits,
``a ∈ [-1, 1]ⁿ``, torque = ``a ⊙ torque_limit`` [N m] (``residual=True``: the controller's
torque + ``a ⊙ residual_scale ⊙ torque_limit``, clipped to the limits); the observation
is the tracking task's observation flattened in its order (names in
:attr:`TrackingEnv.observation_names`), clipped to its bounds (leaving them ends the
episode). An action entry out of [-1, 1] is clipped; a NaN or infinite entry raises
``ValueError`` naming it, before anything is applied (the same as the dm_control tasks;
the episode goes on with the next finite action).
"""

from __future__ import annotations

import copy
from typing import Any, ClassVar

import gymnasium
import mujoco
import numpy as np
from gymnasium import spaces

from iorac_mj.envs.core import Simulation, TrackingTask, check_finite_action
from iorac_mj.errors import ConfigError, UserError
from iorac_mj.estimation.joint_ekf import JointEKFController
from iorac_mj.interfaces import Controller, Measurement


class TrackingEnv(gymnasium.Env):
    """A :class:`TrackingTask` as a Gymnasium environment.

    ``reset(seed=N)`` starts the episode of episode seed N (the study's ``--seed N``
    reference where the task follows a study); ``reset()`` draws the next episode seed
    from ``np_random``. ``terminated``: the state diverged (:meth:`TrackingTask.diverged`);
    ``truncated``: the episode reached ``time_limit``. ``render()`` (``render_mode=
    "rgb_array"``) draws the robot's scene camera offscreen (set ``MUJOCO_GL=egl`` on a
    headless machine) from a private copy of the pose: rendering never touches the
    simulated state.

    ``info``: ``time`` [s], ``tracking_error`` (true q − r of the tracked coordinates
    [rad]), ``tracking_error_norm``, ``torque`` (the motor torque applied [N m]), the
    task's extras; with ``residual``: ``controller_torque`` [N m],
    ``parameter_estimates`` (the controller's current estimates, names in
    :attr:`parameter_names`) and ``controller_extras`` (its diagnostics of the last tick,
    e.g. IO-RAC's ``lyapunov``, the WAM EKF's ``ekf_angle``). ``reset`` adds ``episode_seed`` and, when randomising,
    ``randomization`` (the values drawn).

    Args:
        task: the tracking task (the registered subclasses build it).
        render_mode: ``None`` or ``"rgb_array"``.
        width, height: image size [pixels] (even).
        residual: add the action to the torque of the project's model-based controller
            (:meth:`TrackingTask.make_controller`), which ticks at every control step.
        residual_scale: the residual's range as a fraction of the torque limits.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 250}

    def __init__(
        self,
        task: TrackingTask,
        *,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
        residual: bool = False,
        residual_scale: float = 0.1,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        fps = 1.0 / task.control_timestep
        if abs(self.metadata["render_fps"] - fps) > 1e-6 * fps:
            raise ConfigError(
                f"metadata render_fps {self.metadata['render_fps']} differs from 1/control step {fps:g}"
            )
        if not (np.isfinite(residual_scale) and residual_scale > 0):
            raise ConfigError(
                f"residual_scale must be a positive fraction of the torque limits, got {residual_scale!r}"
            )
        self.task = task
        self.simulation = Simulation(task)
        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)
        self.residual = bool(residual)
        self.residual_scale = float(residual_scale)
        n = len(task.action_names)
        self.action_space = spaces.Box(-1.0, 1.0, (n,), np.float32)
        bounds = task.observation_bounds()
        low = np.concatenate([b[0] for b in bounds.values()]).astype(np.float32)
        high = np.concatenate([b[1] for b in bounds.values()]).astype(np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._low, self._high = low.astype(float), high.astype(float)
        #: names of the flat observation's entries ("<observation>/<coordinate>")
        self.observation_names: tuple[str, ...] = task.observation_names()
        #: the residual controller (a fresh one every episode) and its parameters' names
        self.controller: Controller | None = None
        self.parameter_names: tuple[str, ...] = ()
        self._steps = 0
        self._done = True
        self._controller_torque = np.zeros(n)
        self._controller_extras: dict[str, Any] = {}
        self._renderer = None
        self._render_data: mujoco.MjData | None = None

    # ---------------------------------------------------------------- Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        episode_seed = int(seed) if seed is not None else int(self.np_random.integers(0, 2**31 - 1))
        episode = self.simulation.reset(episode_seed)
        if self.residual:
            self.controller = self.task.make_controller()
            self.parameter_names = tuple(self.controller.parameter_names)
            self.controller.reset(self.simulation.measurement)
            # a per-sample estimator (the WAM's joint-1 EKF) sees every measurement
            observe = self.controller.observe if isinstance(self.controller, JointEKFController) else None
            self.simulation.observer = observe
            if observe is not None:
                observe(self.simulation.measurement)
        self._controller_extras = {}
        self._steps = 0
        self._done = False
        self._controller_torque = np.zeros(len(self.task.action_names))
        info = self._info()
        info["episode_seed"] = episode_seed
        if episode.randomization:
            info["randomization"] = dict(episode.randomization)
        return self._observation(), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._done:
            raise gymnasium.error.ResetNeeded("the episode is over: call reset() before step()")
        sim, task = self.simulation, self.task
        a = np.asarray(action, float)
        if a.shape != self.action_space.shape:
            raise ValueError(f"expected an action of shape {self.action_space.shape}, got {a.shape}")
        check_finite_action(a, task.action_names)  # before the clip, which would turn ±inf into ±1
        a = np.clip(a, -1.0, 1.0)
        terminated = False
        if self.residual:
            try:
                out = self.controller.compute(sim.measurement, task.reference_sample(sim.k))
            except UserError:  # e.g. no closed TAWE pose for the measured state: diverged
                out, terminated = None, True
            base = np.zeros(a.size) if out is None else np.asarray(out.u, float)[task.action_index]
            self._controller_torque = base
            self._controller_extras = {} if out is None else dict(out.extras)
            torque = base + a * self.residual_scale * task.torque_limit
        else:
            torque = a * task.torque_limit
        sim.hold(torque)
        sim.advance(task.control_every)
        task.after_control_step(sim)
        self._steps += 1
        terminated = terminated or task.diverged(sim)
        truncated = self._steps >= task.n_steps
        self._done = terminated or truncated
        reward = 0.0 if terminated else task.reward(sim)
        return self._observation(), reward, terminated, truncated, self._info()

    def render(self) -> np.ndarray | None:
        """The scene camera's RGB image (uint8, [height, width, 3]) of the current pose."""
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render() without a render_mode: make the environment with render_mode='rgb_array'"
            )
            return None
        if self._renderer is None:
            from iorac_mj.render import OffscreenRenderer

            # the nominal scene (the randomisation changes no geometry), a copy so that
            # the renderer's settings never reach a simulated model
            model = copy.copy(self.task.nominal_plant().model)
            self._renderer = OffscreenRenderer(
                model, width=self.width, height=self.height, camera=self.task.camera, multisampling=0
            )
            self._render_data = mujoco.MjData(model)
        from iorac_mj.render import update_pose_quantities

        d = self._render_data
        d.qpos[:] = self.simulation.plant.data.qpos
        update_pose_quantities(self._renderer.model, d)
        return self._renderer.render(d)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()

    # ---------------------------------------------------------------------- access
    @property
    def measurement(self) -> Measurement:
        """The plant's current :class:`~iorac_mj.interfaces.Measurement` (float64)."""
        return self.simulation.measurement

    # --------------------------------------------------------------------- helpers
    def _observation(self) -> np.ndarray:
        flat = np.concatenate(list(self.task.observation(self.simulation).values()))
        flat = np.where(np.isfinite(flat), flat, 0.0)  # a diverged state: terminated anyway
        return np.clip(flat, self._low, self._high).astype(np.float32)

    def _info(self) -> dict[str, Any]:
        info = self.task.info(self.simulation)
        if self.residual:
            info["controller_torque"] = self._controller_torque.copy()
            info["parameter_estimates"] = np.asarray(self.controller.parameters, float)
            info["controller_extras"] = dict(self._controller_extras)
        return info
