"""The runner's timing contract (iorac_mj.sim.simulate, see its module docstring).

Samples k = 0 … N−1 at t_k = k h (the spec's i = k + 1); on each: measure, tick the
controller on control ticks, record, then apply input + disturbance over one plant step
(none after the last sample). Checked on a 1-DOF slide written here (mass 2 kg, no gravity
or damping, Euler), whose velocity increment over step k is exactly h (u_k + w_k) / m, with
a controller whose input is a new value on every tick and whose one "estimate" counts its
updates — nothing of the robots.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from iorac_mj.errors import SimulationError, UserError
from iorac_mj.sim import ArrayRecorder, ControlOutput, Measurement, Reference, simulate

H = 0.01  # plant step [s]
MASS = 2.0  # [kg]

SLIDE_XML = f"""
<mujoco model="slide">
  <option timestep="{H}" integrator="Euler" gravity="0 0 0"/>
  <worldbody>
    <body name="cart">
      <joint name="x" type="slide" axis="1 0 0"/>
      <inertial pos="0 0 0" mass="{MASS}" diaginertia="1 1 1"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="x_motor" joint="x" gear="1"/>
  </actuator>
</mujoco>
"""


class SlidePlant:
    """The Plant protocol on the slide; logs the input in force over each step."""

    def __init__(self, x0: float = 0.25):
        self.model = mujoco.MjModel.from_xml_string(SLIDE_XML)
        self.data = mujoco.MjData(self.model)
        self.n_inputs = 1
        self.coordinate_names = ["x"]
        self.x0 = x0
        self.resets = 0
        self.stepped: list[np.ndarray] = []  # ctrl at the start of each mj_step

    def reset(self) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[0] = self.x0
        mujoco.mj_forward(self.model, self.data)
        self.resets += 1

    def measure(self, t: float) -> Measurement:
        return Measurement(t, self.data.qpos.copy(), self.data.qvel.copy(), self.data.sensordata.copy())

    def apply(self, u: np.ndarray) -> None:
        self.data.ctrl[:] = u

    def step(self) -> None:
        self.stepped.append(self.data.ctrl.copy())
        mujoco.mj_step(self.model, self.data)


class CountingController:
    """u = 1 + (number of earlier ticks): a new input on every tick; its one estimate
    ``calls`` counts the ticks and is updated *after* the input is computed."""

    parameter_names = ("calls",)

    def __init__(self, events: list | None = None, fail_at_call: int | None = None):
        self.calls = 0
        self.seen: list[tuple[float, np.ndarray, float]] = []  # (meas.t, meas.q, ref.t) per tick
        self.reset_with: Measurement | None = None
        self.events = events if events is not None else []
        self.fail_at_call = fail_at_call

    def reset(self, measurement: Measurement) -> None:
        self.calls = 0
        self.seen = []
        self.reset_with = measurement

    @property
    def parameters(self) -> np.ndarray:
        return np.array([float(self.calls)])

    def compute(self, measurement: Measurement, ref) -> ControlOutput:
        self.events.append(("compute", measurement.t))
        self.seen.append((measurement.t, measurement.q.copy(), ref.t))
        u = np.array([1.0 + self.calls])
        if self.fail_at_call is not None and self.calls == self.fail_at_call:
            u = u * np.nan
        self.calls += 1
        return ControlOutput(u=u, u_feedback=-u, extras={"calls_after": float(self.calls)})


class ListRecorder:
    """Keeps a copy of every sample."""

    def start(self, info) -> None:
        self.info = info
        self.samples: list[dict] = []
        self.finished: tuple[bool, str | None] | None = None

    def record(self, s) -> None:
        self.samples.append(
            {
                "index": s.index,
                "t": s.t,
                "q": s.q.copy(),
                "qd": s.qd.copy(),
                "u": s.u.copy(),
                "u_feedback": s.u_feedback.copy(),
                "w": s.disturbance.copy(),
                "p": s.p_hat.copy(),
                "extras": dict(s.extras),
                "tick": s.control_tick,
                "ref_t": s.ref.t,
            }
        )

    def finish(self, ok: bool, reason: str | None) -> None:
        self.finished = (ok, reason)

    def column(self, key: str) -> np.ndarray:
        return np.array([s[key] for s in self.samples])


def reference(n: int, h: float = H, disturbance: np.ndarray | None = None) -> Reference:
    t = np.arange(n) * h
    r = np.sin(t)[:, None]
    return Reference(t, r, np.cos(t)[:, None], -np.sin(t)[:, None], disturbance)


def run(n: int = 12, *, control_every: int = 2, first_tick: int | None = None, disturbance=None, **kw):
    plant, ctrl, rec = SlidePlant(), CountingController(), ListRecorder()
    simulate(
        plant,
        ctrl,
        reference(n, disturbance=disturbance),
        control_every=control_every,
        first_tick=first_tick,
        recorders=[rec],
        progress=False,
        **kw,
    )
    return plant, ctrl, rec


def expected_ticks(n: int, control_every: int, first_tick: int) -> list[int]:
    return list(range(first_tick, n, control_every))


# ------------------------------------------------------------------------------ samples
def test_samples_times_and_steps():
    n = 9
    plant, ctrl, rec = run(n)
    assert rec.info.n_samples == n and rec.info.timestep == H and rec.info.control_every == 2
    assert list(rec.column("index")) == list(range(n))
    np.testing.assert_allclose(rec.column("t"), np.arange(n) * H, rtol=0, atol=1e-15)
    np.testing.assert_allclose(rec.column("ref_t"), rec.column("t"), rtol=0, atol=0)
    assert len(plant.stepped) == n - 1, "the last sample is recorded, not stepped past"
    assert rec.finished == (True, None)
    assert plant.resets == 1
    # the controller is reset with the initial state (t = 0, after the plant's reset)
    assert ctrl.reset_with.t == 0.0 and ctrl.reset_with.q[0] == plant.x0
    assert rec.samples[0]["q"][0] == plant.x0


# --------------------------------------------------------------------------- first tick
@pytest.mark.parametrize("control_every", [1, 2, 3, 5])
def test_default_first_tick_is_the_spec_even_sample(control_every):
    """Default first tick: 0-based k = control_every − 1, i.e. 1-based i a multiple of
    control_every (i = 2, 4, … for 250 Hz control on a 500 Hz plant, t = h, 3h, …)."""
    n = 17
    plant, ctrl, rec = run(n, control_every=control_every)
    ticks = expected_ticks(n, control_every, control_every - 1)
    assert [k for k, s in enumerate(rec.samples) if s["tick"]] == ticks
    assert [i + 1 for i in ticks] == [i for i in range(1, n + 1) if i % control_every == 0]
    assert ctrl.calls == len(ticks)
    # each tick sees the sample's own measurement and reference (no delay)
    np.testing.assert_allclose([t for t, _, _ in ctrl.seen], np.array(ticks) * H, rtol=0, atol=1e-15)
    np.testing.assert_allclose([rt for _, _, rt in ctrl.seen], np.array(ticks) * H, rtol=0, atol=1e-15)
    for (_, q, _), k in zip(ctrl.seen, ticks, strict=True):
        assert q[0] == rec.samples[k]["q"][0]


@pytest.mark.parametrize(("control_every", "first_tick"), [(3, 0), (3, 4), (2, 0), (1, 5)])
def test_explicit_first_tick(control_every, first_tick):
    n = 14
    _, ctrl, rec = run(n, control_every=control_every, first_tick=first_tick)
    ticks = expected_ticks(n, control_every, first_tick)
    assert [k for k, s in enumerate(rec.samples) if s["tick"]] == ticks
    assert ctrl.calls == len(ticks)


def test_input_is_zero_before_the_first_tick():
    n, control_every, first = 12, 2, 5
    plant, _, rec = run(n, control_every=control_every, first_tick=first)
    for k in range(first):
        assert rec.samples[k]["u"][0] == 0.0 and rec.samples[k]["u_feedback"][0] == 0.0
        assert plant.stepped[k][0] == 0.0
        assert rec.samples[k]["extras"] == {}
    # the slide has not moved before the first input acts
    np.testing.assert_array_equal(rec.column("qd")[: first + 1, 0], 0.0)
    assert rec.samples[first + 1]["qd"][0] != 0.0


# ---------------------------------------------------------------------- zero-order hold
@pytest.mark.parametrize("control_every", [2, 3])
def test_zero_order_hold(control_every):
    """The input changes only on ticks and is held, unchanged, over every step until the
    next tick; the plant's velocity increments show that it acted over those steps."""
    n = 16
    first = control_every - 1
    plant, _, rec = run(n, control_every=control_every)
    ticks = set(expected_ticks(n, control_every, first))
    u = rec.column("u")[:, 0]
    for k in range(n):
        # the value of the last tick j <= k: 1 + (ticks before j) = (ticks up to k); 0 before the first
        assert u[k] == sum(1 for j in ticks if j <= k), k
        if k not in ticks and k > 0:
            assert u[k] == u[k - 1], f"input changed between ticks at sample {k}"
        if k in ticks and k > first:
            assert u[k] != u[k - 1], f"tick at sample {k} did not change the input"
    # what the plant integrated over step k is the recorded (held) input of sample k
    np.testing.assert_array_equal(np.array(plant.stepped)[:, 0], u[:-1])
    dv = np.diff(rec.column("qd")[:, 0])
    np.testing.assert_allclose(dv, H * u[:-1] / MASS, rtol=0, atol=1e-13)
    # the extras are those of the last tick, held like the input
    extras = [s["extras"].get("calls_after", 0.0) for s in rec.samples]
    assert extras == [sum(1 for j in ticks if j <= k) for k in range(n)]


# ----------------------------------------------------------------- estimates in the log
def test_recorded_estimates_are_those_before_the_ticks_update():
    n, control_every = 15, 3
    _, ctrl, rec = run(n, control_every=control_every)
    ticks = expected_ticks(n, control_every, control_every - 1)
    p = rec.column("p")[:, 0]
    # p̂ logged at sample k = number of updates made before sample k
    assert list(p) == [sum(1 for j in ticks if j < k) for k in range(n)]
    # the input of a tick was computed with that (pre-update) estimate
    for k in ticks:
        assert rec.samples[k]["u"][0] == 1.0 + p[k]
    # a tick on the last sample still updates the controller; no later sample shows it
    assert ticks[-1] == n - 1 and ctrl.parameters[0] == len(ticks) == p[-1] + 1


def test_array_recorder_logs_the_same_timing():
    n = 13
    w = 0.05 * (1 + np.arange(n))[:, None]
    plant, ctrl, rec, arrays = SlidePlant(), CountingController(), ListRecorder(), ArrayRecorder()
    simulate(plant, ctrl, reference(n, disturbance=w), recorders=[rec, arrays], progress=False)
    out = arrays.result()
    np.testing.assert_array_equal(out["t"], rec.column("t"))
    np.testing.assert_array_equal(out["u"], rec.column("u"))
    np.testing.assert_array_equal(out["p_hat"], rec.column("p"))
    np.testing.assert_array_equal(out["disturbance"], w)
    np.testing.assert_array_equal(out["q"], rec.column("q"))
    assert list(out["p_names"]) == ["calls"]


# -------------------------------------------------------------------- disturbance timing
def test_disturbance_of_sample_k_acts_over_step_k():
    n = 11
    w = (0.1 * (1 + np.arange(n)) ** 2)[:, None]  # a different value on every sample
    plant, _, rec = run(n, control_every=2, disturbance=w)
    u = rec.column("u")[:, 0]
    np.testing.assert_array_equal(rec.column("w")[:, 0], w[:, 0])
    # the recorded u excludes the disturbance; the plant got u_k + w_k over step k
    assert u[0] == 0.0 and u[1] == 1.0
    np.testing.assert_array_equal(np.array(plant.stepped)[:, 0], u[:-1] + w[:-1, 0])
    dv = np.diff(rec.column("qd")[:, 0])
    np.testing.assert_allclose(dv, H * (u[:-1] + w[:-1, 0]) / MASS, rtol=0, atol=1e-13)
    # before the first tick only the disturbance moves the plant
    assert dv[0] == pytest.approx(H * w[0, 0] / MASS, abs=1e-15)


# ---------------------------------------------------------------------- other contracts
def test_observe_sees_every_sample_before_the_tick():
    n = 7
    events: list = []
    plant, ctrl, rec = SlidePlant(), CountingController(events), ListRecorder()
    simulate(
        plant,
        ctrl,
        reference(n),
        recorders=[rec],
        progress=False,
        observe=lambda m: events.append(("observe", m.t)),
    )
    observed = [t for kind, t in events if kind == "observe"]
    np.testing.assert_allclose(observed, np.arange(n) * H, rtol=0, atol=1e-15)
    for i, (kind, t) in enumerate(events):
        if kind == "compute":
            assert events[i - 1] == ("observe", t)


def test_reset_false_continues_from_the_current_state():
    n = 6
    plant, ctrl, rec = SlidePlant(), CountingController(), ListRecorder()
    simulate(plant, ctrl, reference(n), recorders=[rec], progress=False)
    q_end, calls = plant.data.qpos.copy(), ctrl.calls
    rec2 = ListRecorder()
    simulate(plant, ctrl, reference(n), recorders=[rec2], progress=False, reset=False)
    assert plant.resets == 1
    assert rec2.samples[0]["q"][0] == q_end[0]
    assert rec2.samples[0]["p"][0] == calls  # the estimate was not reset either


def test_reference_step_must_equal_the_plant_step():
    with pytest.raises(UserError, match="reference time step"):
        simulate(SlidePlant(), CountingController(), reference(5, h=2 * H), progress=False)


def test_recorders_learn_why_a_run_failed():
    plant, ctrl, rec = SlidePlant(), CountingController(fail_at_call=2), ListRecorder()
    with pytest.raises(SimulationError, match="not finite"):
        simulate(plant, ctrl, reference(12), recorders=[rec], progress=False)
    ok, reason = rec.finished
    assert ok is False and "u[0]" in reason
    # the failing tick (the third, k = 5) is not recorded; the samples before it are
    assert [s["index"] for s in rec.samples] == [0, 1, 2, 3, 4]


# ------------------------------------------------------------------- the stepping API
@pytest.mark.parametrize("chunks", [(1,) * 18, (5, 7, 6), (18,), (3, 15)])
def test_a_run_stepped_in_chunks_is_the_whole_run(chunks):
    """The environments' stepping API (:class:`iorac_mj.sim.Run`): a run advanced in any
    chunks, then run to its end, gives every recorded row, tick and plant input of the
    same run done by :func:`simulate` in one go."""
    from iorac_mj.sim import Run

    n, w = 19, np.linspace(-1.0, 1.0, 19)[:, None]
    _, whole_ctrl, whole = run(n, control_every=3, first_tick=1, disturbance=w)
    plant, ctrl, rec = SlidePlant(), CountingController(), ListRecorder()
    arrays = ArrayRecorder(extras=("calls_after",))
    stepped = Run(
        plant,
        ctrl,
        reference(n, disturbance=w),
        control_every=3,
        first_tick=1,
        recorders=[arrays, rec],
        progress=False,
    )
    for count in chunks:
        stepped.advance(count)
        assert stepped.measurement.t == pytest.approx(stepped.k * H)
    assert stepped.k == n - 1
    with pytest.raises(RuntimeError, match="past its last"):
        stepped.advance(1)  # the last sample is recorded, never stepped past
    stepped.run_to_end()
    for key in ("index", "t", "q", "qd", "u", "u_feedback", "w", "p", "tick", "ref_t"):
        np.testing.assert_array_equal(rec.column(key), whole.column(key), err_msg=key)
    assert [s["extras"] for s in rec.samples] == [s["extras"] for s in whole.samples]
    assert ctrl.seen[-1][0] == whole_ctrl.seen[-1][0] and len(ctrl.seen) == len(whole_ctrl.seen)
    assert rec.finished == (True, None)
    a = arrays.result()
    np.testing.assert_array_equal(a["q"][:, 0], rec.column("q")[:, 0])
    with pytest.raises(RuntimeError, match="finished"):
        stepped.advance(1)


def test_a_stopped_or_failing_run_finishes_its_recorders_once():
    """``close`` ends a run stopped early (``interrupted``-style reason); an error inside
    ``advance`` finishes the recorders with the runner's reason, and nothing after it
    finishes them again."""
    from iorac_mj.sim import Run

    rec = ListRecorder()
    stopped = Run(SlidePlant(), CountingController(), reference(10), recorders=[rec], progress=False)
    stopped.advance(4)
    stopped.close()
    assert rec.finished == (False, "stopped at t = 0.040 s")
    stopped.close()
    assert rec.finished == (False, "stopped at t = 0.040 s")
    rec = ListRecorder()
    failing = Run(
        SlidePlant(), CountingController(fail_at_call=2), reference(10), recorders=[rec], progress=False
    )
    with pytest.raises(SimulationError, match="not finite"):
        failing.advance(9)
    ok, reason = rec.finished
    assert not ok and "u[0]" in reason and "t = 0.05" in reason  # the third tick, sample 5
    failing.close()
    assert rec.finished == (ok, reason)


def test_harmonic_signal_all_derivatives_at_once_equal_each_alone():
    """``evaluate_all`` (one sin/cos evaluation for r, ṙ, r̈) gives the same numbers, to the
    bit, as ``evaluate`` of each derivative, and ṙ is the derivative of r (central
    difference)."""
    from iorac_mj.trajectories import random_harmonic

    signal = random_harmonic(np.random.default_rng(3), 4, 0.4, np.linspace(0.2, 0.4, 10))
    t = np.arange(2001) * 0.002
    y, yd, ydd = signal.evaluate_all(t)
    for k, value in enumerate((y, yd, ydd)):
        np.testing.assert_array_equal(value, signal.evaluate(t, k))
    h = 1e-5
    np.testing.assert_allclose((signal.evaluate(t + h) - signal.evaluate(t - h)) / (2 * h), yd, atol=1e-8)
    np.testing.assert_allclose(
        (signal.evaluate(t + h, 1) - signal.evaluate(t - h, 1)) / (2 * h), ydd, atol=1e-8
    )
    with pytest.raises(ValueError, match="derivative"):
        signal.evaluate(t, 3)
