"""IMU measurement noise of the TAWE wrist-identification runs (spec tawe.md §12.1, §14.2).

Both noise signals are sums of sines with random amplitudes, like every other signal of
the protocol: per channel ``Σ_i a_i sin(2π f_i t) + b_i cos(2π f_i t)``, ``a_i, b_i`` uniform
on ``[−A/2, A/2]``, ``f = linspace(20, 20√5, 20)`` Hz:

* position noise on ``d_meas``: 3 channels, A = 5e-4 m (in IMU1 axes);
* Euler-angle noise on the YPR triple of ``Q_meas``: 3 channels, A = 2e-3 rad.

Draw order (as the original fills its tables): for each channel one block of ``n_freq``
sine amplitudes then ``n_freq`` cosine amplitudes; position channels first, then angle
channels. Every draw comes from the numpy Generator passed in.

Noise models (what happens during the 120-s control runs):

* ``"advancing"`` (default): the noise is evaluated at the current time (plus an offset),
  i.e. it keeps changing, as real sensor noise does;
* ``"original"``: frozen at one sample (the original's noise index stops at the last table
  sample, t = 150 s), so the "noise" is a constant offset (spec §14.2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from iorac_mj.errors import ConfigError

__all__ = [
    "NOISE_FREQUENCIES_HZ",
    "POSITION_NOISE_AMPLITUDE",
    "ANGLE_NOISE_AMPLITUDE",
    "NOISE_MODELS",
    "ORIGINAL_FROZEN_TIME",
    "ORIGINAL_IDENTIFICATION_OFFSET",
    "SumOfSines",
    "ImuNoise",
]

#: the noise frequencies [Hz]
NOISE_FREQUENCIES_HZ = np.linspace(20.0, 20.0 * math.sqrt(5.0), 20)
#: peak-to-peak range of each amplitude: position [m], Euler angles [rad]
POSITION_NOISE_AMPLITUDE = 5e-4
ANGLE_NOISE_AMPLITUDE = 2e-3
NOISE_MODELS = ("advancing", "original")
#: time of the original's last table sample (t = (75001 − 1) · 0.002 s), where its noise
#: index stays during the 120-s runs
ORIGINAL_FROZEN_TIME = 150.0
#: the original's identification phase reads the noise table from sample k + 60000,
#: i.e. at t + 120 s
ORIGINAL_IDENTIFICATION_OFFSET = 120.0


@dataclass(frozen=True)
class SumOfSines:
    """``value(t)[c] = Σ_i S[c, i] sin(2π f_i t) + C[c, i] cos(2π f_i t)``.

    Attributes:
        frequencies_hz: ``[n_freq]`` [Hz].
        sin_amplitudes, cos_amplitudes: ``[n_channels, n_freq]`` (units of the signal).
    """

    frequencies_hz: np.ndarray
    sin_amplitudes: np.ndarray
    cos_amplitudes: np.ndarray

    def __post_init__(self) -> None:
        nf = np.asarray(self.frequencies_hz).shape
        if len(nf) != 1:
            raise ConfigError(f"SumOfSines: frequencies_hz must be 1-D, got shape {nf}")
        for name in ("sin_amplitudes", "cos_amplitudes"):
            shape = np.asarray(getattr(self, name)).shape
            if len(shape) != 2 or shape[1] != nf[0]:
                raise ConfigError(
                    f"SumOfSines: {name} must have shape [n_channels, {nf[0]}], got {shape}"
                )

    @classmethod
    def draw(
        cls,
        rng: np.random.Generator,
        n_channels: int,
        amplitude: float,
        frequencies_hz: np.ndarray,
    ) -> "SumOfSines":
        """Random amplitudes uniform on ``[−A/2, A/2]``; per channel the sine block first."""
        if not isinstance(rng, np.random.Generator):
            raise ConfigError(f"SumOfSines.draw needs a numpy Generator, got {type(rng).__name__}")
        freqs = np.asarray(frequencies_hz, dtype=float)
        n_f = freqs.size
        blocks = np.stack(
            [rng.uniform(-0.5 * amplitude, 0.5 * amplitude, 2 * n_f) for _ in range(n_channels)]
        )
        return cls(freqs, blocks[:, :n_f].copy(), blocks[:, n_f:].copy())

    @property
    def n_channels(self) -> int:
        return self.sin_amplitudes.shape[0]

    def value(self, t: float) -> np.ndarray:
        """Signal ``[n_channels]`` at time ``t`` [s]."""
        phase = (2.0 * math.pi * t) * self.frequencies_hz
        return self.sin_amplitudes @ np.sin(phase) + self.cos_amplitudes @ np.cos(phase)

    def values(self, t: np.ndarray) -> np.ndarray:
        """Signal ``[len(t), n_channels]`` at the times ``t`` [s]."""
        phase = 2.0 * math.pi * np.outer(np.asarray(t, dtype=float), self.frequencies_hz)
        return np.sin(phase) @ self.sin_amplitudes.T + np.cos(phase) @ self.cos_amplitudes.T


@dataclass(frozen=True)
class ImuNoise:
    """Position and Euler-angle noise of the IMU pair, with a noise model.

    Attributes:
        position: 3-channel noise on ``d_meas`` [m].
        angle: 3-channel noise on the YPR triple of ``Q_meas`` [rad].
        model: "advancing" (evaluate at ``t + time_offset``) or "original" (always at
            ``frozen_time``).
        time_offset: added to the run time in the advancing model [s].
        frozen_time: the one time at which the original model evaluates the noise [s].
    """

    position: SumOfSines
    angle: SumOfSines
    model: str = "advancing"
    time_offset: float = 0.0
    frozen_time: float = ORIGINAL_FROZEN_TIME

    def __post_init__(self) -> None:
        if self.model not in NOISE_MODELS:
            raise ConfigError(f"IMU noise: model must be one of {NOISE_MODELS}, got {self.model!r}")
        if self.position.n_channels != 3 or self.angle.n_channels != 3:
            raise ConfigError("IMU noise: position and angle noise need 3 channels each")
        for name in ("time_offset", "frozen_time"):
            if not math.isfinite(getattr(self, name)):
                raise ConfigError(f"IMU noise: {name} must be finite, got {getattr(self, name)}")

    @classmethod
    def draw(
        cls,
        rng: np.random.Generator,
        model: str = "advancing",
        time_offset: float = 0.0,
        frozen_time: float = ORIGINAL_FROZEN_TIME,
        position_amplitude: float = POSITION_NOISE_AMPLITUDE,
        angle_amplitude: float = ANGLE_NOISE_AMPLITUDE,
        frequencies_hz: np.ndarray = NOISE_FREQUENCIES_HZ,
    ) -> "ImuNoise":
        """Draw the spec's noise (position channels first, then angle channels)."""
        position = SumOfSines.draw(rng, 3, position_amplitude, frequencies_hz)
        angle = SumOfSines.draw(rng, 3, angle_amplitude, frequencies_hz)
        return cls(position, angle, model, time_offset, frozen_time)

    def with_model(
        self, model: str, time_offset: float | None = None, frozen_time: float | None = None
    ) -> "ImuNoise":
        """The same noise signals under another model / offset (e.g. identification phase
        advancing at ``t + 120``, control runs frozen at 150 s or advancing)."""
        return ImuNoise(
            self.position,
            self.angle,
            model,
            self.time_offset if time_offset is None else time_offset,
            self.frozen_time if frozen_time is None else frozen_time,
        )

    def noise_time(self, t: float) -> float:
        """The time [s] at which the noise signals are evaluated for run time ``t``."""
        return self.frozen_time if self.model == "original" else t + self.time_offset

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``(n_d [3] m, n_θ [3] rad)`` for run time ``t`` [s]."""
        tn = self.noise_time(t)
        return self.position.value(tn), self.angle.value(tn)
