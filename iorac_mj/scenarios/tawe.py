"""The TAWE scenarios' options shared by every surface: the human–exoskeleton attachment
(docs/tawe.md T16) as the experiments, the benchmark and the sweep spell it."""

from __future__ import annotations

import argparse

from iorac_mj.robots import tawe


def add_attachment_options(parser: argparse.ArgumentParser) -> None:
    """The attachment options of every TAWE experiment (docs/tawe.md T16)."""
    g = parser.add_argument_group("human–exoskeleton attachment (docs/tawe.md T16)")
    g.add_argument(
        "--strap",
        choices=tawe.STRAP_KINDS,
        default="rigid",
        help="rigid: the study's weld (default); compliant: a 6-DOF spring-damper strap",
    )
    k, b = tawe.DEFAULT_STRAP_STIFFNESS, tawe.DEFAULT_STRAP_DAMPING
    g.add_argument(
        "--strap-stiffness",
        metavar="KT,KR",
        default=None,
        help=f"compliant strap stiffness per translation [N/m] and rotation [N·m/rad] axis (default {k[0]:g},{k[1]:g})",
    )
    g.add_argument(
        "--strap-damping",
        metavar="BT,BR",
        default=None,
        help=f"compliant strap damping [N·s/m, N·m·s/rad] (default {b[0]:g},{b[1]:g})",
    )
    g.add_argument(
        "--misalignment",
        metavar="DX,DY,DZ,RX,RY,RZ",
        default=None,
        help="exoskeleton attachment frame at rest in the hand's IMU2 frame: offset [mm], rotation "
        "R_x R_y R_z [deg] (default 0; write --misalignment=-5,0,0,0,0,0 for a leading minus)",
    )


def add_interaction_robust_option(parser: argparse.ArgumentParser) -> None:
    """``--interaction-robust`` of every TAWE experiment (docs/tawe.md T24)."""
    parser.add_argument(
        "--interaction-robust",
        action="store_true",
        help="an update that stays stable on a compliant strap: the damping compensator on the rigid "
        "chain's rates, the gradient on 5-Hz low-pass filtered regressor and xi, projected onto a "
        "realisable hand and 0 <= b <= 0.2 (docs/tawe.md T24; default off: the study's law)",
    )


def attachment_from_args(args: argparse.Namespace) -> tawe.Attachment:
    """The :class:`~iorac_mj.robots.tawe.params.Attachment` of the parsed options (one-line
    ConfigError on bad values)."""
    return tawe.Attachment.from_options(
        args.strap, args.strap_stiffness, args.strap_damping, args.misalignment
    )
