"""The one simulation runner used by every experiment.

Timing (the IO-RAC study's protocol, docs/arm4d.md A7 and docs/tawe.md T12):

* the plant is stepped by MuJoCo with its own integrator and time step ``h``;
* samples are numbered ``i = 1, 2, ..., N`` with ``t_i = (i - 1) h``;
* on every sample the runner (1) measures the plant, (2) on control ticks (``i`` a
  multiple of ``control_every``, i.e. even ``i`` for 250 Hz control on a 500 Hz plant)
  asks the controller for a new input, which is then held (zero-order hold; the input is
  zero before the first tick), (3) hands the sample to every recorder, and (4) applies
  input + disturbance over one plant step.

Recorded parameter estimates are the ones the controller used *before* its update on
that tick (the original logs theta before updating it). The runner reads the estimates
at the start and after every tick: a controller changes them only in ``compute`` (and
``reset``).

A controller never sees the plant's ``MjData``: it gets a :class:`Measurement`.
Recorders do see the plant (read-only) for poses and rendering.

Per-sample cost. The loop does little more than ``measure``, two row writes, ``apply`` and
``step``: the run's arrays are preallocated (:class:`ArrayRecorder` views them), values that
are known in advance (t, the reference, the disturbance) are filled in bulk, and the
held input, estimates and extras are written once per tick for the samples they hold over.
A :class:`Sample` is built only when a recorder other than an ArrayRecorder listens.

Recorder contract. ArrayRecorders are started first and finished first; on every sample
their ``arrays`` hold the rows of all samples so far (``count`` of them; rows past
``count`` may already hold the held input, but only the first ``count`` are final) before
any other recorder's ``record`` is called, so a recorder may encode in bulk from them
(e.g. every few simulated seconds). After ``finish`` the arrays are copies holding
exactly ``count`` rows.

Divergence. After every plant step the runner compares MuJoCo's warning counters (one
byte-string comparison): a bad ``qpos``/``qvel``/``qacc`` (MuJoCo then resets the state) or
``ctrl`` stops the run at the sample whose state or input was bad, naming the joint or
actuator. The measured state is checked for non-finite values and speeds above
``max_speed`` in blocks of ``check_every`` samples, reporting the first offending sample
and coordinate; every other stop (a non-finite input, a failing controller) first checks
the samples not yet checked, so the earliest problem is the one reported.
"""

from __future__ import annotations

import contextlib
import math
import sys
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import mujoco
import numpy as np

from iorac_mj.errors import SimulationError, UserError
from iorac_mj.interfaces import (
    Controller,
    ControlOutput,
    Measurement,
    Plant,
    Recorder,
    Reference,
    ReferenceSample,
    RunInfo,
    Sample,
)

__all__ = [
    "ArrayRecorder",
    "ControlOutput",
    "Controller",
    "Measurement",
    "Plant",
    "Recorder",
    "Reference",
    "ReferenceSample",
    "Run",
    "RunInfo",
    "Sample",
    "check_finite_state",
    "sample_count",
    "simulate",
]


# ---------------------------------------------------------------------------------------
# The run's arrays and the in-memory recorder used by every experiment
# ---------------------------------------------------------------------------------------
class _RunLog:
    """Preallocated per-sample arrays of one run (sample k in row k), written by
    :func:`simulate`; :class:`ArrayRecorder` instances view them."""

    def __init__(
        self,
        n: int,
        h: float,
        meas: Measurement,
        n_u: int,
        n_p: int,
        reference: Reference,
        recorders: Sequence[ArrayRecorder],
    ):
        self.n = n
        self.count = 0
        q = np.asarray(meas.q, dtype=float)
        qd = np.asarray(meas.qd, dtype=float)
        self.q = np.full((n,) + q.shape, np.nan)
        self.qd = np.full((n,) + qd.shape, np.nan)
        self.recorders = list(recorders)
        self.full = bool(self.recorders)
        self.arrays: dict[str, np.ndarray] = {}
        self.extras: dict[str, np.ndarray] = {}
        self.extra_names = tuple(dict.fromkeys(name for r in self.recorders for name in r.extra_names))
        if not self.full:
            return
        disturbance = reference.disturbance
        self.u = np.zeros((n, n_u))  # the input is zero before the first tick
        self.u_feedback = np.zeros((n, n_u))
        self.p_hat = np.full((n, n_p), np.nan)
        self.arrays = {
            "t": np.arange(n) * h,
            "q": self.q,
            "qd": self.qd,
            "u": self.u,
            "u_feedback": self.u_feedback,
            "disturbance": np.zeros((n, n_u)) if disturbance is None else np.asarray(disturbance, float),
            "ref": np.asarray(reference.r, float),
            "ref_d": np.asarray(reference.rd, float),
            "ref_dd": np.asarray(reference.rdd, float),
            "p_hat": self.p_hat,
        }
        for rec in self.recorders:
            rec.arrays = {name: arr[:: rec.every] for name, arr in self.arrays.items()}

    def hold(self, k: int, stop: int, out: ControlOutput, u: np.ndarray, u_fb: np.ndarray) -> None:
        """Rows k … stop − 1 of the input, its feedback part and the extras: the values of
        the tick at sample k, held until the next tick at ``stop`` (or the run's end)."""
        self.u[k:stop] = u
        self.u_feedback[k:stop] = u_fb
        if not self.extra_names:
            return
        extras = out.extras
        for name in self.extra_names:
            if name in extras:
                value = extras[name]
                arr = self.extras.get(name)
                if arr is None:
                    arr = self._add_extra(name, value)
                arr[k:stop] = value

    def _add_extra(self, name: str, value: Any) -> np.ndarray:
        arr = np.full((self.n,) + np.shape(np.asarray(value, dtype=float)), np.nan)
        self.extras[name] = arr
        for rec in self.recorders:
            if name in rec.extra_names:
                rec.arrays[name] = arr[:: rec.every]
        return arr


class ArrayRecorder:
    """Collects t, q, qd, u, u_feedback, disturbance, ref, ref_d, ref_dd, p_hat and the
    scalar/vector ``extras`` into preallocated arrays (every ``every``-th sample).

    Under :func:`simulate` the runner fills the arrays itself (see the module docstring's
    recorder contract); :meth:`record` is the general path for a recorder fed samples one
    by one by another driver.

    Attributes:
        arrays: name → array with one row per recorded sample (during a run: ``count``
            rows are final).
        count: number of samples recorded so far.
        ok, reason: how the run ended (after :meth:`finish`).
    """

    def __init__(self, every: int = 1, extras: Sequence[str] = ()):
        self.every = int(every)
        self.extra_names = tuple(extras)
        self.arrays: dict[str, np.ndarray] = {}
        self._count = 0
        self._log: _RunLog | None = None
        self.ok: bool | None = None
        self.reason: str | None = None

    @property
    def count(self) -> int:
        if self._log is not None:
            return (self._log.count + self.every - 1) // self.every
        return self._count

    def bind(self, log: _RunLog) -> None:
        """Let the runner's preallocated run log fill this recorder's arrays (the runner
        calls this after :meth:`start`; a recorder fed sample by sample is never bound)."""
        self._log = log

    def start(self, info: RunInfo) -> None:
        self._info = info
        self._n = (info.n_samples + self.every - 1) // self.every
        self._count = 0
        self._log = None
        self.arrays = {}

    def _alloc(self, name: str, value: Any) -> np.ndarray:
        value = np.asarray(value, dtype=float)
        arr = np.full((self._n,) + value.shape, np.nan)
        self.arrays[name] = arr
        return arr

    def record(self, sample: Sample) -> None:
        if sample.index % self.every:
            return
        k = self._count
        fields = {
            "t": sample.t,
            "q": sample.q,
            "qd": sample.qd,
            "u": sample.u,
            "u_feedback": sample.u_feedback,
            "disturbance": sample.disturbance,
            "ref": sample.ref.r,
            "ref_d": sample.ref.rd,
            "ref_dd": sample.ref.rdd,
            "p_hat": sample.p_hat,
        }
        for name in self.extra_names:
            if name in sample.extras:
                fields[name] = sample.extras[name]
        for name, value in fields.items():
            arr = self.arrays.get(name)
            if arr is None:
                arr = self._alloc(name, value)
            arr[k] = value
        self._count = k + 1

    def finish(self, ok: bool, reason: str | None) -> None:
        self.ok, self.reason = ok, reason
        count = self.count
        self._log = None
        self._count = count
        self.arrays = {name: np.array(arr[:count]) for name, arr in self.arrays.items()}

    def result(self) -> dict[str, np.ndarray]:
        out = dict(self.arrays)
        out["p_names"] = np.array(list(self._info.parameter_names), dtype=str)
        return out


# ---------------------------------------------------------------------------------------
# Divergence checks
# ---------------------------------------------------------------------------------------
def _progress_bar(total: int, enabled: bool | None, desc: str):
    if enabled is None:  # by default only on a terminal: in a log file a bar is noise
        try:
            enabled = sys.stderr.isatty()
        except (AttributeError, ValueError):  # closed or replaced stderr
            enabled = False
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="step", unit_scale=True, mininterval=0.5, leave=False)


def _dof_name(model: mujoco.MjModel, dof: int) -> str:
    """Name of the joint owning degree of freedom ``dof`` (its index when unnamed)."""
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, int(model.dof_jntid[dof]))
    return name or str(dof)


def _qpos_name(model: mujoco.MjModel, index: int) -> str:
    """Name of the joint owning ``qpos[index]`` (the index when unnamed)."""
    joint = int(np.searchsorted(model.jnt_qposadr, index, side="right")) - 1
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, max(joint, 0))
    return name or str(index)


def check_finite_state(plant: Plant, t: float, max_speed: float) -> None:
    """Raise :class:`SimulationError` naming the quantity when the plant state is not
    finite or a joint speed exceeds ``max_speed`` [rad/s or m/s]."""
    data = plant.data
    for label, vec in (("qpos", data.qpos), ("qvel", data.qvel)):
        bad = ~np.isfinite(vec)
        if bad.any():
            j = int(np.flatnonzero(bad)[0])
            raise SimulationError(t, f"{label}[{j}]", "is not finite (the run diverged)")
    fast = np.abs(data.qvel) > max_speed
    if fast.any():
        j = int(np.flatnonzero(fast)[0])
        raise SimulationError(
            t,
            f"qvel[{_dof_name(plant.model, j)}]",
            f"= {data.qvel[j]:.3g} exceeds the sane range |qvel| <= {max_speed:g}",
        )
    _check_warnings(plant, t, np.zeros_like(data.warning.number))


#: MuJoCo's warnings that mean the run diverged: (label, reason, what lastinfo indexes)
_DIVERGENCE_WARNINGS = (
    (
        mujoco.mjtWarning.mjWARN_BADQPOS,
        "qpos",
        "is not finite or too large (MuJoCo reset the state: the run diverged)",
    ),
    (
        mujoco.mjtWarning.mjWARN_BADQVEL,
        "qvel",
        "is not finite or too large (MuJoCo reset the state: the run diverged)",
    ),
    (mujoco.mjtWarning.mjWARN_BADQACC, "qacc", "is not finite (MuJoCo reset the state: the run diverged)"),
    (
        mujoco.mjtWarning.mjWARN_BADCTRL,
        "ctrl",
        "is not finite or too large (MuJoCo zeroed it: the controller diverged)",
    ),
)


def _check_warnings(plant: Plant, t: float, seen: np.ndarray) -> None:
    """Raise :class:`SimulationError` for a divergence warning counted since ``seen``."""
    model, data = plant.model, plant.data
    for warning, label, reason in _DIVERGENCE_WARNINGS:
        stat = data.warning[warning]
        if stat.number > seen[int(warning)]:
            i = int(stat.lastinfo)
            if label == "qpos":
                name = _qpos_name(model, i)
            elif label == "ctrl":
                name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) or str(i)
            else:
                name = _dof_name(model, i) if 0 <= i < model.nv else str(i)
            raise SimulationError(t, f"{label}[{name}]", reason)


def _check_rows(
    log: _RunLog, start: int, stop: int, h: float, names: Sequence[str], max_speed: float
) -> None:
    """Raise :class:`SimulationError` at the first of samples start … stop − 1 whose measured
    state is not finite or whose measured rate exceeds ``max_speed``."""
    if stop <= start:
        return
    q, qd = log.q[start:stop], log.qd[start:stop]
    # one reduction each; NaN and inf fail both comparisons
    if np.abs(q).max(initial=0.0) < np.inf and np.abs(qd).max(initial=0.0) <= max_speed:
        return
    bad_q = ~np.isfinite(q.reshape(len(q), -1))
    bad_qd = ~(np.abs(qd.reshape(len(qd), -1)) <= max_speed)
    rows_q = np.flatnonzero(bad_q.any(axis=1))
    rows_qd = np.flatnonzero(bad_qd.any(axis=1))
    first_q = rows_q[0] if len(rows_q) else len(q)
    first_qd = rows_qd[0] if len(rows_qd) else len(q)

    def label(j: int) -> str:
        return names[j] if j < len(names) else str(j)

    if first_q <= first_qd:
        j = int(np.flatnonzero(bad_q[first_q])[0])
        raise SimulationError((start + first_q) * h, f"qpos[{label(j)}]", "is not finite (the run diverged)")
    j = int(np.flatnonzero(bad_qd[first_qd])[0])
    value = qd.reshape(len(qd), -1)[first_qd, j]
    if not np.isfinite(value):
        raise SimulationError((start + first_qd) * h, f"qvel[{label(j)}]", "is not finite (the run diverged)")
    raise SimulationError(
        (start + first_qd) * h,
        f"qvel[{label(j)}]",
        f"= {value:.3g} exceeds the sane range |qvel| <= {max_speed:g}",
    )


# ---------------------------------------------------------------------------------------
# The runner
# ---------------------------------------------------------------------------------------
class Run:
    """One run of the runner, stepped from outside (the environments: :meth:`advance`) or
    to its end (:func:`simulate`: :meth:`run_to_end`).

    The run is always at a *current sample* ``k``: the plant measured at t = k h
    (:attr:`measurement`, given to ``observe``), not yet processed. The first sample is
    measured twice, as the study's runs always were (once for the controller's ``reset``,
    once as the loop's first sample; a plant with measurement noise draws twice), unless
    ``measure_first_again`` is off (the environments: an episode starts with one
    measurement). :meth:`advance`
    processes the current sample — on a control tick the controller's new input, then
    the recorders — applies the held input plus the disturbance of that sample over one
    plant step, checks the step (MuJoCo's warnings, the measured state in blocks) and
    measures the next sample. The arguments are :func:`simulate`'s.

    Recorders are finished exactly once: by :meth:`run_to_end` (``ok``), by the first
    error (with its reason) or by :meth:`close` (``interrupted``, a run stopped early).
    """

    def __init__(
        self,
        plant: Plant,
        controller: Controller,
        reference: Reference,
        *,
        control_every: int = 2,
        first_tick: int | None = None,
        recorders: Sequence[Recorder] = (),
        name: str = "run",
        true_parameters: np.ndarray | None = None,
        options: dict[str, Any] | None = None,
        progress: bool | None = None,
        max_speed: float = 1e3,
        check_every: int = 100,
        observe: Callable[[Measurement], None] | None = None,
        reset: bool = True,
        measure_first_again: bool = True,
    ):
        n = reference.n_samples
        h = float(plant.model.opt.timestep)
        if n > 1 and abs((reference.t[1] - reference.t[0]) - h) > 1e-9 * max(1.0, h):
            raise UserError(
                f"reference time step {reference.t[1] - reference.t[0]:g} s differs from the plant step {h:g} s"
            )
        if first_tick is None:
            first_tick = control_every - 1
        self.plant, self.controller, self.reference = plant, controller, reference
        self.n, self.h = n, h
        self.control_every = control_every
        self.max_speed, self.check_every = max_speed, check_every
        self.observe = observe
        if reset:
            plant.reset()
        meas = plant.measure(0.0)
        if reset:
            controller.reset(meas)
        n_u = plant.n_inputs
        self._zero_u = np.zeros(n_u)
        self.u = self._zero_u.copy()
        self.u_fb = self._zero_u.copy()
        self.extras: dict[str, Any] = {}
        info = RunInfo(
            name=name,
            n_samples=n,
            timestep=h,
            control_every=control_every,
            coordinate_names=list(plant.coordinate_names),
            parameter_names=list(controller.parameter_names),
            true_parameters=None if true_parameters is None else np.asarray(true_parameters, float),
            options=dict(options or {}),
            plant=plant,
        )
        arrays = [rec for rec in recorders if isinstance(rec, ArrayRecorder)]
        self._others = [rec for rec in recorders if not isinstance(rec, ArrayRecorder)]
        self._names = list(plant.coordinate_names)
        self._p_now = controller.parameters
        self._started: list[Recorder] = []
        self._bar = _progress_bar(n, progress, name)
        self._finished = False
        #: current sample, its time [s] and measurement
        self.k = 0
        self.t = 0.0
        self.measurement = meas
        self._warnings = plant.data.warning.number  # a live view of MuJoCo's counters
        self._warnings_seen = self._warnings.copy()
        self._warnings_bytes = self._warnings.tobytes()
        self._checked = 0  # samples 0 … checked − 1 passed the measured-state check
        self._next_tick = first_tick
        self._p_before = self._p_now
        self._ref: ReferenceSample | None = None
        with self._finishing_on_error():
            for rec in arrays:
                rec.start(info)
                self._started.append(rec)
            self._log = _RunLog(n, h, meas, n_u, len(self._p_now), reference, arrays)
            for rec in arrays:
                rec.bind(self._log)
            for rec in self._others:
                rec.start(info)
                self._started.append(rec)
            if self._log.full:  # the estimates up to the first tick (which uses them)
                self._log.p_hat[: min(first_tick + 1, n)] = self._p_now
            if measure_first_again:
                self._measure(0)
            else:
                self._log.q[0], self._log.qd[0] = meas.q, meas.qd
                if observe is not None:
                    observe(meas)

    # --------------------------------------------------------------------- stepping
    def advance(self, count: int) -> None:
        """Process ``count`` samples (the current one and the ``count − 1`` after it), a
        plant step past each; the sample after them becomes current.

        Raises:
            SimulationError: the run diverged or the controller failed (recorders
                finished with the reason).
            RuntimeError: the run has not that many samples left, or has finished.
        """
        if self._finished:
            raise RuntimeError("the run has finished")
        if self.k + count > self.n - 1:
            raise RuntimeError(f"the run has {self.n} samples: sample {self.k} + {count} is past its last")
        with self._finishing_on_error():
            self._samples(count, last=False)

    def run_to_end(self) -> None:
        """Process every remaining sample (the last one is recorded, not stepped past),
        check the final state and finish the recorders (``ok``)."""
        if self._finished:
            raise RuntimeError("the run has finished")
        with self._finishing_on_error():
            self._samples(self.n - self.k, last=True)
            _check_rows(self._log, self._checked, self._log.count, self.h, self._names, self.max_speed)
            check_finite_state(self.plant, self.t, self.max_speed)
            self._finish(True, None)

    def close(self) -> None:
        """Finish the recorders of a run stopped before its end (``interrupted``); a
        finished run is left as it is."""
        if not self._finished:
            self._finish(False, f"stopped at t = {self.t:.3f} s")

    # --------------------------------------------------------------------- internals
    def _measure(self, k: int) -> None:
        meas = self.plant.measure(k * self.h)
        self.measurement = meas
        self._log.q[k] = meas.q
        self._log.qd[k] = meas.qd
        if self.observe is not None:
            self.observe(meas)

    def _samples(self, count: int, last: bool) -> None:
        """The loop: samples k … k + count − 1; ``last``: the final one is not stepped past."""
        plant, controller, log, h, n = self.plant, self.controller, self._log, self.h, self.n
        control_every, max_speed, check_every = self.control_every, self.max_speed, self.check_every
        names, others, observe = self._names, self._others, self.observe
        full = log.full
        Q, QD = log.q, log.qd
        R, RD, RDD = self.reference.r, self.reference.rd, self.reference.rdd
        disturbance = self.reference.disturbance
        zero_u = self._zero_u
        warnings, warnings_bytes = self._warnings, self._warnings_bytes
        u, u_fb, extras = self.u, self.u_fb, self.extras
        p_now, p_before, ref = self._p_now, self._p_before, self._ref
        next_tick, checked = self._next_tick, self._checked
        bar = self._bar
        k = self.k
        stop = k + count
        try:
            while True:
                t = k * h
                self.t = t
                tick = k == next_tick
                if tick:
                    next_tick += control_every
                    ref = ReferenceSample(t, R[k], RD[k], RDD[k])
                    p_before = p_now
                    meas = self.measurement
                    try:
                        out = controller.compute(meas, ref)
                    except SimulationError:
                        raise
                    except (UserError, FloatingPointError, np.linalg.LinAlgError) as exc:
                        # e.g. no closed pose for the measured state, or a projection or solve
                        # that a diverging loop broke: the state check names the divergence first
                        _check_rows(log, checked, k + 1, h, names, max_speed)
                        raise SimulationError(t, "controller", f"failed: {exc}") from exc
                    u = np.asarray(out.u, dtype=float)
                    u_fb = np.asarray(out.u_feedback, dtype=float)
                    extras = out.extras
                    # one reduction; only a non-finite (or overflowing) sum needs the elementwise check
                    if not math.isfinite(u.sum()) and not np.isfinite(u).all():
                        _check_rows(log, checked, k + 1, h, names, max_speed)
                        j = int(np.flatnonzero(~np.isfinite(u))[0])
                        raise SimulationError(t, f"controller input u[{j}]", "is not finite")
                    p_now = controller.parameters
                    if full:
                        held = min(next_tick, n)
                        log.hold(k, held, out, u, u_fb)
                        # the new estimates, up to and including the next tick (which uses them)
                        log.p_hat[k + 1 : held + 1] = p_now
                log.count = k + 1
                if others:
                    meas = self.measurement
                    w = disturbance[k] if disturbance is not None else zero_u
                    if not tick:
                        ref = ReferenceSample(t, R[k], RD[k], RDD[k])
                        p_before = p_now
                    sample = Sample(k, t, meas.q, meas.qd, u, u_fb, w, ref, p_before, extras, tick, plant)
                    for rec in others:
                        rec.record(sample)
                if last and k + 1 == stop:
                    break
                plant.apply(u if disturbance is None else u + disturbance[k])
                plant.step()
                if warnings.tobytes() != warnings_bytes:
                    _check_rows(log, checked, k + 1, h, names, max_speed)
                    _check_warnings(plant, t, self._warnings_seen)
                    self._warnings_seen = warnings.copy()  # not a divergence (e.g. contact buffer full)
                    warnings_bytes = warnings.tobytes()
                if k + 1 - checked >= check_every:
                    _check_rows(log, checked, k + 1, h, names, max_speed)
                    checked = k + 1
                if bar is not None and k % 2000 == 0 and k:
                    bar.update(2000)
                k += 1
                # the next sample's measurement
                meas = plant.measure(k * h)
                self.measurement = meas
                Q[k] = meas.q
                QD[k] = meas.qd
                if observe is not None:
                    observe(meas)
                if k == stop:
                    break
            self.t = k * h  # the current sample's time
        finally:
            self.k = k
            self.u, self.u_fb, self.extras = u, u_fb, extras
            self._p_now, self._p_before, self._ref = p_now, p_before, ref
            self._next_tick, self._checked = next_tick, checked
            self._warnings_bytes = warnings_bytes

    def _finish(self, ok: bool, reason: str | None) -> None:
        self._finished = True
        if self._bar is not None:
            self._bar.close()
        for rec in self._started:
            rec.finish(ok, reason)

    @contextlib.contextmanager
    def _finishing_on_error(self) -> Iterator[None]:
        """Finish the recorders with the reason of an error that ends the run."""
        try:
            yield
        except SimulationError as exc:
            self._fail(str(exc))
            raise
        except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM/SIGHUP (errors.Interrupted says which)
            self._fail(f"{str(exc) or 'interrupted by the user'} at t = {self.t:.3f} s")
            raise
        except Exception as exc:  # recorders must still learn why the run ended
            self._fail(f"{type(exc).__name__}: {exc} (at t = {self.t:.3f} s)")
            raise
        except BaseException:
            self._fail("interrupted")
            raise

    def _fail(self, reason: str) -> None:
        if not self._finished:
            self._finish(False, reason)


def simulate(
    plant: Plant,
    controller: Controller,
    reference: Reference,
    *,
    control_every: int = 2,
    first_tick: int | None = None,
    recorders: Sequence[Recorder] = (),
    name: str = "run",
    true_parameters: np.ndarray | None = None,
    options: dict[str, Any] | None = None,
    progress: bool | None = None,
    max_speed: float = 1e3,
    check_every: int = 100,
    observe: Callable[[Measurement], None] | None = None,
    reset: bool = True,
) -> None:
    """Run ``controller`` on ``plant`` along ``reference``: ``reference.n_samples`` samples
    with a plant step between consecutive ones (the last sample is recorded, not stepped
    past). A :class:`Run` taken to its end.

    Args:
        control_every: controller period in plant steps (2 -> 250 Hz on a 500 Hz plant).
        first_tick: 0-based sample index of the first control tick; default
            ``control_every - 1`` (the spec's even 1-based index, t = h).
        observe: optional callback given every sample's measurement (fast estimators).
        max_speed: sane range of the measured rates [rad/s or m/s].
        check_every: block size, in samples, of the measured-state check (every sample is
            checked; a block once it is complete). MuJoCo's warnings are checked after
            every step.
        reset: reset plant and controller first (off to continue from a given state).
        progress: draw a progress bar on stderr (``None``, the default: only when stderr
            is a terminal).

    Raises:
        SimulationError: the state became non-finite or left the sane range, MuJoCo
            reported a bad state or input, or the controller failed; recorders are
            finished with ``ok=False`` and the reason first.
    """
    Run(
        plant,
        controller,
        reference,
        control_every=control_every,
        first_tick=first_tick,
        recorders=recorders,
        name=name,
        true_parameters=true_parameters,
        options=options,
        progress=progress,
        max_speed=max_speed,
        check_every=check_every,
        observe=observe,
        reset=reset,
    ).run_to_end()


def sample_count(duration: float, timestep: float) -> int:
    """Number of samples of a run of ``duration`` seconds: t = 0, h, ..., duration."""
    if not math.isfinite(duration) or duration <= 0:
        raise ValueError(f"duration must be a positive number of seconds, got {duration}")
    return int(round(duration / timestep)) + 1
