"""What every scenario is made of: a :class:`Scenario` (one seed's run, assembled: plant,
reference with its disturbance, timing, θ*, the options the logs carry) and the
:class:`CaseResult` a run ends in.

A scenario module (:mod:`iorac_mj.scenarios.arm4d`, ...) builds these from its
configuration; the experiments (:mod:`iorac_mj.studies`), the benchmark
(:mod:`iorac_mj.bench`) and the environments (:mod:`iorac_mj.envs`) all take their
runs from there and run them through the one runner, :func:`iorac_mj.sim.simulate`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from iorac_mj.interfaces import Controller, Measurement, Plant, Reference, share_arrays
from iorac_mj.sim import ArrayRecorder, Recorder, simulate

#: ``dataclasses.field(metadata=NOT_RECORDED)`` marks a config field that changes no number
#: (e.g. a folder of display meshes): :func:`recorded_fields` leaves it out of metrics.json
#: and the run logs.
NOT_RECORDED: Mapping[str, Any] = {"recorded": False}


def recorded_fields(config: Any) -> dict[str, Any]:
    """``dataclasses.asdict(config)`` without the fields marked :data:`NOT_RECORDED`: the
    config as written into metrics.json and the run logs."""
    skip = {f.name for f in dataclasses.fields(config) if not f.metadata.get("recorded", True)}
    return {k: v for k, v in dataclasses.asdict(config).items() if k not in skip}


@dataclass
class CaseResult:
    """The result of one case; the same record for every study.

    Attributes:
        name: the case's name (a controller, ``controller/setting``, ``identification``).
        arrays: the case's arrays; the pipeline writes them, in this order, to
            ``<case>.npz`` (keys are the npz keys).
        metrics: the case's entry in metrics.json.
        wall_time: wall-clock time of the case's simulation [s].
        info: anything else the study's metrics, figures or summary use (e.g. TAWE's
            loop-closure errors).
    """

    name: str
    arrays: dict[str, np.ndarray]
    metrics: dict[str, Any] = field(default_factory=dict)
    wall_time: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)


@dataclass
class Scenario:
    """One seed of a scenario, assembled for the runner.

    Attributes:
        name: the run's label (progress bar, the logs' run name).
        plant: the simulated plant (with its attachment).
        reference: reference r, ṙ, r̈ at every plant sample and the disturbance [N m]
            added to the plant inputs (``None``: none).
        control_every: controller period in plant steps.
        first_tick: 0-based sample of the first control tick (``None``: the runner's
            default, ``control_every − 1``).
        true_parameters: θ* written into the run's info (recorders, logs).
        extras: controller extras the arrays keep.
        options: the run's options as the logs carry them.
        context: the scenario's own objects (its configuration, drawn signals).
    """

    name: str
    plant: Plant
    reference: Reference
    control_every: int
    first_tick: int | None = None
    true_parameters: np.ndarray | None = None
    extras: tuple[str, ...] = ()
    options: dict[str, Any] = field(default_factory=dict)
    context: Any = None

    @property
    def ticks(self) -> np.ndarray:
        """Sample indices of the control ticks."""
        every = self.control_every
        first = every - 1 if self.first_tick is None else self.first_tick
        return np.arange(first, self.reference.n_samples, every)

    def run(
        self,
        controller: Controller,
        *,
        recorders: Sequence[Recorder] = (),
        progress: bool = False,
        observe: Callable[[Measurement], None] | None = None,
        name: str | None = None,
    ) -> dict[str, np.ndarray]:
        """Simulate ``controller`` on this scenario with :func:`iorac_mj.sim.simulate`;
        the runner's arrays (``recorders`` run beside them, array readers sharing them).

        Raises:
            SimulationError: the run diverged or the controller failed.
        """
        arrays = ArrayRecorder(extras=self.extras)
        simulate(
            self.plant,
            controller,
            self.reference,
            control_every=self.control_every,
            first_tick=self.first_tick,
            recorders=share_arrays(arrays, recorders),
            name=self.name if name is None else name,
            true_parameters=self.true_parameters,
            options=self.options,
            progress=progress,
            observe=observe,
        )
        return arrays.result()
