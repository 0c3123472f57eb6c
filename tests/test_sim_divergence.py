"""The runner stops a diverging run at the first bad sample, naming the quantity
(iorac_mj.sim, module docstring "Divergence"): MuJoCo's warnings are checked after every
step, the measured state in blocks that report their first offending sample.

The plant is a 1-DOF slide (mass 2 kg, no gravity, Euler) written here; the faults are
injected at known samples, so the expected time of each report is known exactly.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from iorac_mj.errors import SimulationError
from iorac_mj.sim import ArrayRecorder, ControlOutput, Measurement, Reference, simulate

H = 0.01
SLIDE_XML = f"""
<mujoco model="slide">
  <option timestep="{H}" integrator="Euler" gravity="0 0 0"/>
  <worldbody>
    <body name="cart">
      <joint name="x" type="slide" axis="1 0 0"/>
      <inertial pos="0 0 0" mass="2" diaginertia="1 1 1"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="x_motor" joint="x" gear="1"/>
  </actuator>
</mujoco>
"""


class FaultySlide:
    """The Plant protocol on the slide, with faults injected at given samples: a force
    on the joint that makes MuJoCo's qacc bad (``bad_force_at``), a non-finite measured
    position (``nan_at``) or an out-of-range measured rate (``fast_at``)."""

    n_inputs = 1
    coordinate_names = ("x",)

    def __init__(self, bad_force_at=None, nan_at=None, fast_at=None):
        self.model = mujoco.MjModel.from_xml_string(SLIDE_XML)
        self.data = mujoco.MjData(self.model)
        self.bad_force_at, self.nan_at, self.fast_at = bad_force_at, nan_at, fast_at
        self.k = 0
        self.stepped = 0

    def reset(self) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.k = 0

    def measure(self, t: float) -> Measurement:
        q, qd = self.data.qpos.copy(), self.data.qvel.copy()
        if self.k == self.nan_at:
            q[0] = np.nan
        if self.k == self.fast_at:
            qd[0] = 2e3
        return Measurement(t, q, qd)

    def apply(self, u: np.ndarray) -> None:
        self.data.ctrl[:] = u
        self.data.qfrc_applied[0] = 1e12 if self.k == self.bad_force_at else 0.0

    def step(self) -> None:
        mujoco.mj_step(self.model, self.data)
        self.stepped += 1
        self.k += 1


class Constant:
    """u = ``value`` from tick ``from_call`` on (0 before)."""

    parameter_names = ()

    def __init__(self, value: float, from_call: int = 0):
        self.value, self.from_call, self.calls = value, from_call, 0

    def reset(self, measurement) -> None:
        self.calls = 0

    @property
    def parameters(self) -> np.ndarray:
        return np.zeros(0)

    def compute(self, measurement, ref) -> ControlOutput:
        u = np.array([self.value if self.calls >= self.from_call else 0.0])
        self.calls += 1
        return ControlOutput(u=u, u_feedback=u)


def reference(n: int) -> Reference:
    t = np.arange(n) * H
    z = np.zeros((n, 1))
    return Reference(t, z, z, z)


def run(plant, controller, n=300, **kw):
    rec = ArrayRecorder()
    with pytest.raises(SimulationError) as info:
        simulate(plant, controller, reference(n), control_every=1, recorders=[rec], progress=False, **kw)
    return info.value, rec


def test_bad_qacc_is_reported_at_its_sample_not_later():
    """MuJoCo resets the state after a bad qacc (so the state itself looks fine again);
    the run stops at the sample whose step raised the warning, with the joint's name."""
    err, rec = run(FaultySlide(bad_force_at=7), Constant(0.0), check_every=1000)
    assert err.quantity == "qacc[x]"
    assert err.time == pytest.approx(7 * H, abs=1e-12)
    assert rec.ok is False and "qacc[x]" in rec.reason and rec.count == 8


def test_bad_ctrl_names_the_actuator():
    err, _ = run(FaultySlide(), Constant(1e12, from_call=4))
    assert err.quantity == "ctrl[x_motor]"
    assert err.time == pytest.approx(4 * H, abs=1e-12)


@pytest.mark.parametrize("check_every", [1, 5, 1000])
def test_non_finite_measurement_is_reported_at_its_sample(check_every):
    """Whatever the block size, the first non-finite measured value is the one named; the
    controller's non-finite input on that tick is not reported instead."""

    class Echo(Constant):
        def compute(self, measurement, ref):
            return ControlOutput(u=measurement.q.copy(), u_feedback=measurement.q.copy())

    err, rec = run(FaultySlide(nan_at=12), Echo(0.0), check_every=check_every)
    assert err.quantity == "qpos[x]" and "not finite" in err.reason
    assert err.time == pytest.approx(12 * H, abs=1e-12)


def test_speed_range_is_reported_at_the_first_fast_sample_even_in_an_open_block():
    """The last, incomplete block is checked when the run ends."""
    err, _ = run(FaultySlide(fast_at=21), Constant(0.0), n=40, check_every=1000)
    assert err.quantity == "qvel[x]" and "exceeds the sane range" in err.reason
    assert err.time == pytest.approx(21 * H, abs=1e-12)


def test_a_clean_run_passes_every_check():
    plant = FaultySlide()
    rec = ArrayRecorder()
    simulate(
        plant, Constant(1.0), reference(50), control_every=1, recorders=[rec], progress=False, check_every=7
    )
    assert rec.ok is True and rec.count == 50 and plant.stepped == 49


@pytest.mark.parametrize(
    "error", [FloatingPointError("no feasible point"), np.linalg.LinAlgError("singular")]
)
def test_a_controller_broken_by_its_numerics_ends_the_run_as_a_simulation_error(error):
    """A projection or a solve that fails inside the controller (e.g. on a diverging loop's
    estimates) stops the run like a divergence, at its tick and naming the controller,
    instead of ending in a traceback; the state check runs first, so a state that already
    left the sane range is named instead."""

    class Breaks(Constant):
        def compute(self, measurement, ref):
            if self.calls == 9:
                raise error
            return super().compute(measurement, ref)

    err, rec = run(FaultySlide(), Breaks(0.0))
    assert err.quantity == "controller" and str(error) in err.reason
    assert err.time == pytest.approx(9 * H, abs=1e-12)
    assert rec.ok is False and rec.count == 9  # the samples before the failed tick
    err, _ = run(FaultySlide(fast_at=5), Breaks(0.0), check_every=1000)
    assert err.quantity == "qvel[x]" and err.time == pytest.approx(5 * H, abs=1e-12)
