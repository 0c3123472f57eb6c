"""Arm4D parameter sets and uncertain-body definitions (docs/arm4d.md A2, docs/arm4d.md A3, docs/arm4d.md A5).

Where each number lives (one source each):

* the robot itself -- the true ("simulation") inertials, the joint damping, gravity, the
  time step and the initial pose -- is ``assets/mjcf/arm4d.xml``; this module reads it once
  at import into :data:`DEFAULT_PARAMETERS`, :data:`JOINT_DAMPING`, :data:`GRAVITY`,
  :data:`TIMESTEP` and :data:`Q_INIT` (the ``home`` keyframe);
* the controller's side -- the estimated links 3 and 4, the load tetrahedron, θ* -- is
  written here (MuJoCo never simulates it).

All values are SI (m, kg, kg·m²). Inertia tensors are (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) in the
link-frame axes (MuJoCo's ``fullinertia`` order) and enter the symmetric matrix
[[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]] without sign flips. The link-3/4
tensors carry one digit more than the spec's table (the exact CAD/4 values; the fixture
agrees only with these).

In the original model (plant ``"original"``) a link's mass and rotational inertia sit at
its frame origin (the joint point), while its weight acts at the COM. The physically
consistent variant (plant ``"rigid"``) puts mass and inertia at the COM.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from iorac_mj.dynamics.consistent import STANDARD_PARAMETER_SUFFIXES, standard_parameters
from iorac_mj.errors import ConfigError
from iorac_mj.paths import MJCF_DIR
from iorac_mj.robots.inertial import LinkInertial

#: plant variants: the study's ``"original"`` equations or a consistent ``"rigid"`` arm
PLANTS = ("original", "rigid")
#: uncertain-body models of the controller: the study's tetrahedron body (7 parameters per
#: body, mass and diagonal inertia at the frame origin) or a rigid body in its 10 standard
#: parameters (``"consistent"``, docs/arm4d.md A13; for the rigid plant only)
UNCERTAIN_BODIES = ("study", "consistent")
#: joint names in qpos order
JOINT_NAMES = ("j1", "j2", "j3", "j4")
#: link body names
LINK_NAMES = ("link1", "link2", "link3", "link4")
#: actuator names, one motor (joint torque [N m], gear 1) per joint
ACTUATOR_NAMES = tuple(f"{joint}_motor" for joint in JOINT_NAMES)
#: name of the keyframe holding the initial pose of every experiment
HOME_KEY = "home"
#: the MJCF this module reads the robot's numbers from
ROBOT_MJCF = MJCF_DIR / "arm4d.xml"


# --- the robot's numbers, from assets/mjcf/arm4d.xml ---------------------------------
_SPEC = mujoco.MjSpec.from_file(str(ROBOT_MJCF))
#: gravity [m/s²] along −z_world (the file reverses MuJoCo's gravity on purpose, see its header)
GRAVITY = float(_SPEC.option.gravity[2])
#: plant time step [s] (RK4)
TIMESTEP = float(_SPEC.option.timestep)
#: initial pose of every experiment [rad]: the ``home`` keyframe, (π/6, −π/3, −π/4, π/3)
Q_INIT = np.array(_SPEC.key(HOME_KEY).qpos, dtype=float)
Q_INIT.flags.writeable = False


def _joint_damping(spec: mujoco.MjSpec) -> float:
    values = {float(spec.joint(name).damping[0]) for name in JOINT_NAMES}
    if len(values) != 1:
        raise ConfigError(f"{ROBOT_MJCF}: the four joints must share one damping, got {sorted(values)}")
    return values.pop()


#: viscous joint damping [N·m·s/rad], every joint, plant and controller model
JOINT_DAMPING = _joint_damping(_SPEC)


@dataclass(frozen=True)
class Arm4DParameters:
    """A full Arm4D parameter set (four links).

    Attributes:
        links: link1..link4; COM in the link frame [m], inertia about the point where the
            plant puts the mass (see the module docstring) [kg·m²].
        damping: viscous damping of every joint [N·m·s/rad].
        gravity: magnitude g [m/s²] along −z_world.
        name: label written into outputs.
    """

    links: tuple[LinkInertial, LinkInertial, LinkInertial, LinkInertial]
    damping: float = JOINT_DAMPING
    gravity: float = GRAVITY
    name: str = "true"

    def validate(
        self, *, require_physical: bool = True, physical_links: tuple[int, ...] = (0, 1, 2, 3)
    ) -> None:
        """Raise :class:`ConfigError` naming the first invalid field."""
        if len(self.links) != 4:
            raise ConfigError(f"arm4d parameters '{self.name}': expected 4 links, got {len(self.links)}")
        for k, link in enumerate(self.links):
            link.validate(
                f"{self.name}.link{k + 1}", require_physical=require_physical and k in physical_links
            )
        for field_name in ("damping", "gravity"):
            value = getattr(self, field_name)
            if not math.isfinite(value) or value < 0:
                raise ConfigError(
                    f"{self.name}.{field_name}: must be a finite non-negative number, got {value}"
                )


def _link(spec: mujoco.MjSpec, name: str) -> LinkInertial:
    """A link as the original plant's file writes it: mass and tensor on the link body (at
    the joint point), the COM at the body ``<name>_weight`` that carries the link's weight."""
    body = spec.body(name)
    return LinkInertial(
        float(body.mass),
        tuple(float(c) for c in spec.body(f"{name}_weight").pos),
        tuple(float(v) for v in body.fullinertia),
    )


# --- docs/arm4d.md A3: the true ("simulation") set ---------------------------------------------------
#: the set the plant simulates by default (the study's true parameters)
DEFAULT_PARAMETERS = Arm4DParameters(links=tuple(_link(_SPEC, name) for name in LINK_NAMES), name="true")
DEFAULT_PARAMETERS.validate()
del _SPEC

# --- docs/arm4d.md A5.1: controller-side estimates of links 3 and 4 ---------------------------------
# The estimates keep the true off-diagonal products: only mass, COM and the diagonal moments
# are uncertain.
_TRUE_LINK3, _TRUE_LINK4 = DEFAULT_PARAMETERS.links[2], DEFAULT_PARAMETERS.links[3]
LINK3_ESTIMATE = LinkInertial(
    2.52375, (-0.0783155, 0.116225, 0.007857), (0.2148715, 0.08824175, 0.28579375) + _TRUE_LINK3.inertia[3:]
)
LINK4_ESTIMATE = LinkInertial(
    0.671, (0.007676, 0.077478, 0.0), (0.03027525, 0.0005335, 0.030162) + _TRUE_LINK4.inertia[3:]
)

#: controller model when the unknown body is on link 4 only (Fig. 2)
ESTIMATED_LINK4 = Arm4DParameters(
    name="estimated_link4",
    links=(*DEFAULT_PARAMETERS.links[:3], LINK4_ESTIMATE),
    damping=JOINT_DAMPING,
    gravity=GRAVITY,
)
#: controller model when the unknown bodies are on links 3 and 4 (Figs. 3, 4)
ESTIMATED_LINK34 = Arm4DParameters(
    name="estimated_link34",
    links=(*DEFAULT_PARAMETERS.links[:2], LINK3_ESTIMATE, LINK4_ESTIMATE),
    damping=JOINT_DAMPING,
    gravity=GRAVITY,
)

# --- docs/arm4d.md A5.2: the load tetrahedron -------------------------------------------------------
#: circumradius-derived half edge r = 0.25·√6/3 [m]
TETRA_R = 0.25 * math.sqrt(6.0) / 3.0
#: vertex offsets from the centroid (the estimated COM), link frame [m]
TETRA_OFFSETS = TETRA_R * np.array(
    [
        [-1.0, -1.0 / math.sqrt(6.0), -1.0 / math.sqrt(3.0)],
        [1.0, -1.0 / math.sqrt(6.0), -1.0 / math.sqrt(3.0)],
        [0.0, -1.0 / math.sqrt(6.0), 2.0 / math.sqrt(3.0)],
        [0.0, 3.0 / math.sqrt(6.0), 0.0],
    ]
)


@dataclass(frozen=True)
class UncertainBody:
    """An unknown body rigidly attached to link ``link`` (1-based).

    Its inertia is a mass at the link-frame origin plus a diagonal tensor in link axes;
    its weight is carried by four vertex masses p_1..p_4 (p_4 = m - p_1 - p_2 - p_3) at
    the tetrahedron vertices centred on the link's *estimated* COM.

    Parameter order (7): (m, Ixx, Iyy, Izz, p1, p2, p3).
    """

    link: int
    centroid: tuple[float, float, float]
    vertices: np.ndarray = field(repr=False)  # (4, 3) in the link frame [m]

    @property
    def parameter_names(self) -> tuple[str, ...]:
        k = self.link
        return (f"m{k}", f"I{k}xx", f"I{k}yy", f"I{k}zz", f"p{k}_1", f"p{k}_2", f"p{k}_3")


def uncertain_body(link: int, estimate: LinkInertial) -> UncertainBody:
    """The uncertain body on ``link`` whose tetrahedron is centred on ``estimate.com``."""
    centroid = np.asarray(estimate.com, float)
    return UncertainBody(link=link, centroid=tuple(centroid), vertices=centroid + TETRA_OFFSETS)


UNCERTAIN_LINK3 = uncertain_body(3, LINK3_ESTIMATE)
UNCERTAIN_LINK4 = uncertain_body(4, LINK4_ESTIMATE)

#: names of the 14 adaptive parameters, spec order
#: (m3, I3xx, I3yy, I3zz, m4, I4xx, I4yy, I4zz, p3_1, p3_2, p3_3, p4_1, p4_2, p4_3)
PARAMETER_NAMES_14 = (
    UNCERTAIN_LINK3.parameter_names[:4]
    + UNCERTAIN_LINK4.parameter_names[:4]
    + UNCERTAIN_LINK3.parameter_names[4:]
    + UNCERTAIN_LINK4.parameter_names[4:]
)
#: 0-based positions of the link-4-only parameters inside the 14-vector
LINK4_ONLY_INDEX = np.array([4, 5, 6, 7, 11, 12, 13])


def true_uncertain_parameters(true: LinkInertial, estimate: LinkInertial, body: UncertainBody) -> np.ndarray:
    """θ* (7) of one uncertain body: the mass and diagonal-moment differences and the
    vertex masses that put the difference's weight at its true COM (docs/arm4d.md A5.2)."""
    dm = true.mass - estimate.mass
    d_inertia = np.array(true.inertia[:3]) - np.array(estimate.inertia[:3])
    first_moment = true.mass * np.array(true.com) - estimate.mass * np.array(estimate.com)
    # Solve sum p_i = dm and sum p_i v_i = first_moment for the 4 vertex masses.
    a = np.vstack([np.ones(4), body.vertices.T])
    p = np.linalg.solve(a, np.concatenate([[dm], first_moment]))
    return np.concatenate([[dm], d_inertia, p[:3]])


THETA_STAR_LINK3 = true_uncertain_parameters(_TRUE_LINK3, LINK3_ESTIMATE, UNCERTAIN_LINK3)
THETA_STAR_LINK4 = true_uncertain_parameters(_TRUE_LINK4, LINK4_ESTIMATE, UNCERTAIN_LINK4)
#: θ* (14) in spec order
THETA_STAR_14 = np.concatenate(
    [THETA_STAR_LINK3[:4], THETA_STAR_LINK4[:4], THETA_STAR_LINK3[4:], THETA_STAR_LINK4[4:]]
)


# --- docs/arm4d.md A13: the consistent uncertain bodies (rigid plant) -------------------
def consistent_parameter_names(link: int) -> tuple[str, ...]:
    """Names of the 10 standard parameters of the consistent body on ``link``: mass, first
    moment h = m·c [kg·m] and inertia about the link-frame origin [kg·m²], link axes
    (``m4``, ``h4x``, ..., ``I4yz``)."""
    return tuple(f"{s[0]}{link}{s[1:]}" for s in STANDARD_PARAMETER_SUFFIXES)


def link_standard_parameters(link: LinkInertial) -> np.ndarray:
    """(m, m·c, I_O) of a link in the rigid convention (tensor about its COM)."""
    return standard_parameters(link.mass, link.com, link.tensor())


#: θ* (10) of the consistent body on link 3 / link 4: true rigid link − estimated rigid link
THETA_STAR_CONSISTENT_LINK3 = link_standard_parameters(_TRUE_LINK3) - link_standard_parameters(LINK3_ESTIMATE)
THETA_STAR_CONSISTENT_LINK4 = link_standard_parameters(_TRUE_LINK4) - link_standard_parameters(LINK4_ESTIMATE)
