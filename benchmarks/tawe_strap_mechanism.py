"""The runs behind docs/tawe.md T24.1 and T24.4: why IO-RAC diverges on TAWE's compliant strap
and what each part of ``--interaction-robust`` contributes (short tawe_no_wki runs, seed 0,
no outputs; about 1 minute on one core).

    python benchmarks/tawe_strap_mechanism.py [freeze|path|ablation|all]

* ``freeze``: the study's gradient step with subsets of Γ⁻¹ set to zero (the damping
  compensator p̂₂, the hand p̂₁, all) on three straps, 2-s runs.
* ``path``: the study's run on the default strap misaligned 2 mm / 3°; θ̂ along its path,
  and the loop with θ̂ frozen at points of that path (2-s runs from the start).
* ``ablation``: the parts of the option alone and together (rigid-chain rates, filtered
  gradient, projection), 4-s runs, RMS error over 2–4 s.
* ``cutoff``: the option with its filter's cutoff at 2, 5 and 10 Hz: four soft straps (10-s
  runs, RMS over 5–10 s) and the weld (60-s runs, seeds 0 and 1, RMS after 10 s; about 3 min).
"""

from __future__ import annotations

import math
import sys

import numpy as np

from iorac_mj.control.adaptation import FilteredGradientAdaptation, FilteredGradientConfig
from iorac_mj.control.iorac import IORACController
from iorac_mj.errors import SimulationError
from iorac_mj.robots import tawe
from iorac_mj.scenarios import tawe as study
from iorac_mj.sim import ArrayRecorder, sample_count, simulate

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent))
from tawe_stability_map import strap  # noqa: E402

MISALIGNED = (0.002, 0.0, 0.0, 0.0, math.radians(3.0), 0.0)
HAND, DAMPING = slice(0, 10), slice(10, 19)


class MaskedGradient:
    """The study's step θ ← θ − Δt (m ∘ Γ⁻¹) Φ ξ with a 0/1 mask m (an AdaptationLaw)."""

    def __init__(self, gamma_inv: np.ndarray, dt: float, mask: np.ndarray):
        self.gain = dt * np.asarray(gamma_inv, float) * mask

    def reset(self, theta0: np.ndarray) -> np.ndarray:
        return np.asarray(theta0, float).copy()

    def update(self, theta, Phi, xi, qd, force):
        return theta - self.gain * (Phi @ xi)


def run(att: tawe.Attachment, duration: float, law=None, *, rigid_rates=False, theta0=None, seed=0):
    """(diverged_at or None, arrays) of one run; ``law(gains)`` builds the update (None: the
    study's), ``theta0`` and a law returning it unchanged freeze θ̂."""
    config = study.TaweConfig(duration=duration, attachment=att, seed=seed)
    reference = study.reference_for(config, sample_count(duration, tawe.TIMESTEP))
    plant = tawe.TawePlant(attachment=att)
    model = tawe.TaweIORACModel(tawe.CONTROLLER_NO_WKI, tawe.load(), rigid_chain_rates=rigid_rates)
    gains = study.gains_for(config)
    theta0 = np.zeros(19) if theta0 is None else theta0
    inner = IORACController(model, gains, theta0=theta0, adaptation=None if law is None else law(gains))
    rec = ArrayRecorder(extras=("xi",))
    try:
        simulate(
            plant,
            study.TaweTorqueController(inner),
            reference,
            control_every=2,
            recorders=[rec],
            name="mechanism",
            progress=False,
        )
    except SimulationError as exc:
        return exc.time, rec.result()
    return None, rec.result()


def describe(diverged, arrays, since: float) -> str:
    if diverged is not None:
        return f"diverged at {diverged:.3f} s"
    err = arrays["q"][:, :2] - arrays["ref"]
    rms = 1e3 * np.sqrt(np.mean(err[arrays["t"] >= since] ** 2, axis=0))
    return f"tracks, RMS {rms[0]:.2f}, {rms[1]:.2f} mrad (t >= {since:g} s)"


def masked(mask_off: slice | None):
    def law(gains):
        mask = np.ones(19)
        if mask_off is not None:
            mask[mask_off] = 0.0
        return MaskedGradient(gains.gamma_inv, gains.dt, mask)

    return law


def freeze() -> None:
    for kt, zeta in ((1000, 1.0), (3000, 0.5), (3000, 1.0)):
        att = strap(kt, zeta, MISALIGNED)
        for label, off in (
            ("study", None),
            ("p2 frozen", DAMPING),
            ("p1 frozen", HAND),
            ("all frozen", slice(0, 19)),
        ):
            print(f"KT {kt} zeta {zeta} 2 mm/3 deg, {label}: {describe(*run(att, 2.0, masked(off)), 1.0)}")
    att = strap(300, 0.2, (0.005, -0.005, 0.005, 0.08, -0.08, 0.08))
    print(
        f"KT 300 zeta 0.2 5 mm/4.6 deg, theta frozen at 0: {describe(*run(att, 3.0, masked(slice(0, 19))), 1.5)}"
    )


def path() -> None:
    att = strap(3000, 1.0, MISALIGNED)
    diverged, a = run(att, 0.4, masked(None))
    print(f"study on KT 3000 zeta 1, 2 mm/3 deg: diverged at {diverged}")
    names = list(a["p_names"][DAMPING])
    print("t [s]  " + "  ".join(names))
    for k in range(0, len(a["t"]), 20):
        print(f"{a['t'][k]:.3f}  " + "  ".join(f"{v:+.3f}" for v in a["p_hat"][k, DAMPING]))
    for k in (10, 50, 100, 130, 140):
        theta = a["p_hat"][k]
        res = run(att, 2.0, masked(slice(0, 19)), theta0=theta)
        print(f"theta frozen at its value at t = {a['t'][k]:.3f} s: {describe(*res, 1.0)}")
    _, rigid = run(tawe.Attachment(), 2.0, masked(None))
    res = run(att, 2.0, masked(slice(0, 19)), theta0=rigid["p_hat"][-1])
    print(f"theta frozen at the rigid weld's estimate after 2 s: {describe(*res, 1.0)}")


def ablation() -> None:
    proj = study.interaction_robust_projection()
    cases = {
        "500/0.3, 5 mm/5 deg": strap(500, 0.3, (0.005, 0.005, 0.005, 0.087, 0.087, 0.087)),
        "300/0.2, 5 mm/4.6 deg": strap(300, 0.2, (0.005, -0.005, 0.005, 0.08, -0.08, 0.08)),
        "3000/1, 2 mm/3 deg": strap(3000, 1.0, MISALIGNED),
        "rigid": tawe.Attachment(),
    }

    def filtered(cutoff=None, order=1, projection=None):
        def law(gains):
            if cutoff is None:  # the unfiltered gradient, optionally projected
                return FilteredGradientAdaptation(
                    gains.gamma_inv, gains.dt, FilteredGradientConfig(cutoff_hz=1e6), projection=projection
                )
            config = FilteredGradientConfig(cutoff_hz=cutoff, order=order)
            return FilteredGradientAdaptation(gains.gamma_inv, gains.dt, config, projection=projection)

        return law

    variants = {
        "study": (None, False),
        "rigid-chain rates": (masked(None), True),
        "filtered 2 Hz (measured rates)": (filtered(2.0), False),
        "rigid-chain rates + projection": (filtered(None, projection=proj), True),
        "rigid-chain rates + filtered 2 Hz": (filtered(2.0), True),
        "rigid-chain rates + filtered 5 Hz": (filtered(5.0), True),
        "rigid-chain rates + filtered 2 Hz 2nd order": (filtered(2.0, order=2), True),
        "all three (--interaction-robust)": (lambda g: study.interaction_robust_law(g.gamma_inv, g.dt), True),
    }
    for name, (law, rates) in variants.items():
        for case, att in cases.items():
            print(
                f"{name:45s} {case:22s} {describe(*run(att, 4.0, law, rigid_rates=rates), 2.0)}", flush=True
            )


def cutoff() -> None:
    straps = {
        "300/0.2, 5 mm/4.6 deg": strap(300, 0.2, (0.005, -0.005, 0.005, 0.08, -0.08, 0.08)),
        "500/0.3, 5 mm/5 deg": strap(500, 0.3, (0.005, 0.005, 0.005, 0.087, 0.087, 0.087)),
        "300/0.2, 10 mm/9.7 deg": strap(300, 0.2, (0.01, -0.01, 0.01, 0.17, -0.17, 0.17)),
        "1000/0.2, 10 mm/9.7 deg": strap(1000, 0.2, (-0.01, 0.01, 0.01, -0.17, 0.17, 0.17)),
    }
    for hz in (2.0, 5.0, 10.0):
        config = FilteredGradientConfig(cutoff_hz=hz)

        def law(gains, config=config):
            return FilteredGradientAdaptation(
                gains.gamma_inv,
                gains.dt,
                config,
                identified=np.arange(19),
                projection=study.interaction_robust_projection(),
            )

        for name, att in straps.items():
            print(f"{hz:g} Hz {name:24s} {describe(*run(att, 10.0, law, rigid_rates=True), 5.0)}", flush=True)
        for seed in (0, 1):
            res = run(tawe.Attachment(), 60.0, law, rigid_rates=True, seed=seed)
            print(f"{hz:g} Hz rigid weld, seed {seed}     {describe(*res, 10.0)}", flush=True)
    for seed in (0, 1):
        print(
            f"study    rigid weld, seed {seed}     {describe(*run(tawe.Attachment(), 60.0, seed=seed), 10.0)}"
        )


def main(argv: list[str]) -> int:
    which = argv[0] if argv else "all"
    parts = {"freeze": freeze, "path": path, "ablation": ablation, "cutoff": cutoff}
    if which not in (*parts, "all"):
        print(f"tawe_strap_mechanism: error: choose one of {', '.join(parts)}, all", file=sys.stderr)
        return 2
    for name, fn in parts.items():
        if which in (name, "all"):
            print(f"== {name}")
            fn()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
