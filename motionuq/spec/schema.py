"""The resolved problem: frozen dataclasses with every default filled in.

Units: lengths [m], masses [kg], inertias [kg m^2] (about the link's centre of mass), angles
[rad], angular velocities [rad/s], time [s], torques [N m], viscous damping [N m s/rad],
gravity [m/s^2] (acting along -y). Joint angles are relative
(see motionuq.models.planar.kinematics). A robot from a URDF (`UrdfSystem`, ``kind: urdf``)
is spatial: z is up, gravity is a 3-vector, its environment holds half-spaces, spheres and
boxes, and what the URDF says (limits, masses, the collision cover) is filled in on load
through the kind's row of motionuq.models.MODEL_KINDS.

Names of choices are tables here (INTEGRATION_METHODS, SYSTEM_KINDS, ...); other modules
implement them. Distribution and collocation rule names (and a distribution's parameters)
are read from the one table of each in motionuq.uq; parameter paths (``links.1.length``)
are those of motionuq.models.planar.paths. ``docs/problem-file.md`` documents every field
(a test keeps the two in step).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from motionuq import models
from motionuq.uq import distributions
from motionuq.uq.collocation import COLLOCATION_RULES as COLLOCATION_RULES

DEFAULT_METHOD = "dop853"
"""Default integration method name."""
INTEGRATION_METHODS = ("rk4", "rk45", "dop853")
"""Integration method names (numerics.method)."""
REFERENCE_ENGINES = ("compiled", "scipy")
"""The true-dynamics reference integrator (numerics.reference): the compiled per-system
DOP853 of a chunk (models that have one; the others use scipy), or scipy's `solve_ivp`."""
DEFAULT_REFERENCE = "compiled"
"""Default reference integrator."""
CLOSED_LOOP_INTEGRATORS = ("explicit", "implicit")
"""numerics.closed_loop_integrator: the closed loop's explicit Runge-Kutta tableau
(numerics.method) at its stable step, or the linearly implicit W-method
(motionuq.models.implicit)."""
DEFAULT_CLOSED_LOOP_INTEGRATOR = "explicit"
"""The closed loop's integrator of a planar arm (the paper's numbers rest on it)."""
DEFAULT_URDF_CLOSED_LOOP_INTEGRATOR = "implicit"
"""The closed loop's integrator of a URDF robot (stiff where an axis pair aligns: the
implicit loop's step is set by accuracy, benchmarks/README.md)."""
DEFAULT_MAX_STEP: float | None = None
"""Default largest integration step [s]; None = one step per task-grid interval (and knot)."""

DISTRIBUTIONS: dict[str, tuple[str, ...]] = {
    name: (*kind.required, *(key for key, _ in kind.defaults))
    for name, kind in distributions.DISTRIBUTIONS.items()
}
"""Distribution name -> its parameters, in order (the optional ones, with defaults, last):
names read off motionuq.uq.distributions.DISTRIBUTIONS, which implements them."""

# COLLOCATION_RULES, imported from motionuq.uq.collocation: rule name -> implementation.
DEFAULT_COLLOCATION_RULE = "auto"
"""Rule name that lets the uq module choose."""

AUTO_START_ORDER = 2
"""``order: auto`` starts here."""
MAX_AUTO_ORDER = 12
"""``order: auto`` goes no higher (nor past the propagation size limit)."""
DEFAULT_TOLERANCE = 1e-3
"""``order: auto`` without ``tolerance``: statistics within 0.1 % of their spread."""
DEFAULT_MAX_LOO_ERROR = 0.1
"""The pooled leave-one-out error (mean squared LOO residual / variance) above which a
surrogate is rejected: 0.1 is an RMS error of about 30 % of the output's spread."""
DEFAULT_SYSTEM_KIND = "planar-serial"
SYSTEM_KINDS = tuple(models.MODEL_KINDS)
"""The kinds of `system.kind`: those motionuq.models implements (one table)."""
URDF_KIND = "urdf"
"""The kind of a spatial robot read from a URDF (`UrdfSystem`)."""
OBSTACLE_SHAPES = ("circle",)
"""Obstacle shapes of a planar problem."""
SPATIAL_OBSTACLE_SHAPES = ("sphere", "box")
"""Obstacle shapes of a spatial (``kind: urdf``) problem."""
DEFAULT_SPATIAL_GRAVITY = (0.0, 0.0, -9.81)
"""Default gravity [m/s^2] of a spatial robot: z is up."""
CONSTRAINT_MODES = ("sigma", "worst-case", "chance")
TERMINAL_MODES = ("mean", "none")
FORMULATIONS = ("forward", "inverse")
"""`formulation`: torque splines propagated forward (the paper), or a planned joint path
whose torques follow by inverse dynamics."""
INVERSE_MIN_CONTROL_POINTS = 5  # four end control points fixed, at least one free
CONTROLLER_KINDS = ("pd",)
"""`controller.kind`: joint PD tracking of the planned path (with `formulation: inverse`)."""
WARM_STARTS = ("deterministic", "none")

MAX_PROPAGATION_ELEMENTS = 200_000_000
"""Largest accepted n_b * n_cp * time_points * (2 * n_joints): the number of floats of one
propagation's state samples and coefficients, about 1.6 GB in float64."""
NONPHYSICAL_PROBABILITY = 1e-9
"""Largest accepted probability that an uncertain parameter takes a non-physical value."""
MAX_MAGNITUDE = 1e12
"""Largest accepted |number| of a problem file (m, kg, s, N m, ...): beyond it products such
as the inertia m l^2 / 12 overflow or lose every digit; no manipulator is that large."""
MIN_LINK_LENGTH = 1e-6
"""Shortest accepted link length [m] (a micron): shorter links make the kinematics 0/0."""


def _zeros(n: int) -> tuple[float, ...]:
    return (0.0,) * n


@dataclass(frozen=True)
class Link:
    """One rigid link: length [m], mass [kg], centre of mass [m] from its proximal joint along
    the link (default length/2), inertia [kg m^2] about the centre of mass (default
    mass*length**2/12, a uniform rod)."""

    length: float
    mass: float
    com: float = None  # type: ignore[assignment]  # filled in __post_init__
    inertia: float = None  # type: ignore[assignment]  # filled in __post_init__

    def __post_init__(self) -> None:
        if self.com is None:
            object.__setattr__(self, "com", self.length / 2.0)
        if self.inertia is None:
            object.__setattr__(self, "inertia", self.mass * self.length**2 / 12.0)


@dataclass(frozen=True, kw_only=True)
class System:
    """A planar serial arm of revolute joints in a vertical plane, gravity [m/s^2] along -y,
    a point payload [kg] at the tip and viscous joint damping [N m s/rad] (default zeros)."""

    kind: str = DEFAULT_SYSTEM_KIND
    gravity: float = 9.81
    links: tuple[Link, ...]
    payload_mass: float = 0.0
    joint_damping: tuple[float, ...] = None  # type: ignore[assignment]  # zeros per joint

    def __post_init__(self) -> None:
        if self.joint_damping is None:
            object.__setattr__(self, "joint_damping", _zeros(len(self.links)))

    @property
    def n_joints(self) -> int:
        """Number of joints (= links)."""
        return len(self.links)

    @property
    def lengths(self) -> tuple[float, ...]:
        """Link lengths [m], shape (n_joints,)."""
        return tuple(link.length for link in self.links)


@dataclass(frozen=True)
class EndEffector:
    """The tip of a URDF robot: the point ``offset`` (3,) [m] in the coordinates of the
    URDF frame ``frame``."""

    frame: str
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Payload:
    """A payload of ``mass`` [kg] whose centre of mass is ``com`` (3,) [m] in the URDF frame
    ``frame`` (default: the end effector's); ``inertia`` (3 x 3) [kg m^2] about the centre of
    mass in that frame's axes, None for a point mass."""

    mass: float = 0.0
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    frame: str | None = None
    inertia: tuple[tuple[float, float, float], ...] | None = None


@dataclass(frozen=True)
class CollisionSphere:
    """One sphere of a URDF robot's collision model: ``center`` (3,) [m] in the coordinates
    of the URDF frame ``frame``, ``radius`` [m] > 0."""

    frame: str
    center: tuple[float, float, float]
    radius: float


@dataclass(frozen=True, kw_only=True)
class UrdfSystem:
    """A fixed-base serial robot from a URDF (``kind: urdf``; z up, gravity a 3-vector).

    ``robot`` names a robot of example-robot-data (None when the file gave ``urdf``);
    ``urdf`` is the absolute path of its URDF. ``joints``: the planned joints, base to tip
    (n_joints); ``locked``: (name, value [rad or m]) of every other non-fixed joint, in the
    URDF's order (0 unless the file says). ``end_effector``: the tip; ``payload``; viscous
    ``joint_damping`` [N m s/rad] per planned joint; ``collision``: the collision spheres
    (the file's, or derived from the URDF's collision geometry). Filled in from the URDF,
    not keys of the file: ``position_limits`` ((lower, upper) [rad]), ``velocity_limits``
    [rad/s] and ``effort_limits`` [N m] (inf: none given) per planned joint, and
    ``link_masses`` ((name, mass [kg]) of every link the planned joints move).
    """

    kind: str = URDF_KIND
    robot: str | None = None
    urdf: str
    joints: tuple[str, ...]
    locked: tuple[tuple[str, float], ...] = ()
    end_effector: EndEffector
    gravity: tuple[float, float, float] = DEFAULT_SPATIAL_GRAVITY
    payload: Payload = field(default_factory=Payload)
    joint_damping: tuple[float, ...] = None  # type: ignore[assignment]  # zeros per joint
    collision: tuple[CollisionSphere, ...] = ()
    position_limits: tuple[tuple[float, float], ...] = ()
    velocity_limits: tuple[float, ...] = ()
    effort_limits: tuple[float, ...] = ()
    link_masses: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        if self.joint_damping is None:
            object.__setattr__(self, "joint_damping", _zeros(len(self.joints)))
        if self.payload.frame is None:
            object.__setattr__(
                self, "payload", dataclasses.replace(self.payload, frame=self.end_effector.frame)
            )

    @property
    def n_joints(self) -> int:
        """Number of planned joints."""
        return len(self.joints)

    def link_mass(self, name: str) -> float:
        """The mass [kg] of a link the planned joints move (KeyError for another name)."""
        for link, mass in self.link_masses:
            if link == name:
                return mass
        raise KeyError(f"{name!r} is not a link the planned joints move")


@dataclass(frozen=True)
class UncertainParameter:
    """One uncertain parameter: its path (``payload_mass``, ``links.1.length``, ``q0.0``), a
    distribution name from DISTRIBUTIONS and all its parameters (defaults filled in).
    ``line`` is where the file gave it (not part of equality)."""

    path: str
    distribution: str
    params: dict[str, float] = field(hash=False)
    line: int | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Collocation:
    """Least-squares collocation: n_cp = ceil(factor * n_b) points chosen by ``rule``."""

    factor: float = 3.0
    rule: str = DEFAULT_COLLOCATION_RULE


@dataclass(frozen=True)
class Truncation:
    """Basis truncation: multi-indices with q-norm <= order (q_norm = 1 is total degree) and
    at most ``max_interaction`` non-zero entries (None = no limit)."""

    q_norm: float = 1.0
    max_interaction: int | None = None


@dataclass(frozen=True, kw_only=True)
class Uncertainty:
    """gPC settings: total polynomial order p_o, collocation, the uncertain parameters (in file
    order) and the basis truncation."""

    order: int = 5
    collocation: Collocation = field(default_factory=Collocation)
    parameters: tuple[UncertainParameter, ...]
    truncation: Truncation = field(default_factory=Truncation)
    auto_order: bool = False
    """``order: auto``: the planner raises the order from AUTO_START_ORDER (``order`` holds
    the order to build) until the error estimate is below ``tolerance``."""
    tolerance: float | None = None
    """Requested accuracy of every statistic relative to its spread (``order: auto`` only)."""
    max_loo_error: float = DEFAULT_MAX_LOO_ERROR
    """Largest pooled leave-one-out error of a converged plan's surrogate."""

    @property
    def n_parameters(self) -> int:
        """Number of uncertain parameters n_p."""
        return len(self.parameters)

    @property
    def paths(self) -> tuple[str, ...]:
        """Paths of the uncertain parameters, in order."""
        return tuple(parameter.path for parameter in self.parameters)


TARGET_POSITION_TOLERANCE = 1e-4
"""Largest distance [m] of a resolved ``task.target``'s point from its position."""
TARGET_ORIENTATION_TOLERANCE = 1e-3
"""Largest rotation angle [rad] between a resolved ``task.target``'s frame and its
orientation."""


@dataclass(frozen=True)
class Target:
    """``task.target`` of a URDF robot: where the planned joints must put a frame at t_f.

    ``position`` (3,) [m] in the world; ``orientation`` (3,) the frame's URDF roll-pitch-yaw
    [rad] in the world (R = Rz(yaw) Ry(pitch) Rx(roll)), None for the position only;
    ``frame`` a URDF frame (filled in on load: the end effector's). The point placed is the
    end-effector point (its offset in its frame) when ``frame`` is the end effector's frame,
    else the frame's origin."""

    position: tuple[float, float, float]
    orientation: tuple[float, float, float] | None = None
    frame: str | None = None


@dataclass(frozen=True)
class TargetResolution:
    """How ``task.qf`` was found from ``task.target``: the residuals of the resolved qf,
    ``position_residual`` [m] and ``orientation_residual`` [rad] (None: no orientation
    asked), and ``seed``, the start of the inverse kinematics that found it (0: q0; k >= 1:
    the k-th random start; None: the file gave ``target.qf``, checked, not searched) of the
    ``seeds`` tried (0 for a given qf)."""

    position_residual: float
    orientation_residual: float | None
    seed: int | None
    seeds: int


@dataclass(frozen=True, kw_only=True)
class Task:
    """Move from (q0 [rad], qd0 [rad/s]) to (qf, qdf) in ``duration`` [s]; objective sums,
    constraints and output live on a grid of ``time_points`` equally spaced instants.

    ``target``: for a URDF robot, a Cartesian target that ``qf`` was resolved from (None:
    the file gave qf); ``resolution``: how (not part of equality: a dumped problem holds
    the resolved qf, which reloads without a search). ``qf`` is None only while a target is
    being read (a loaded problem always has it)."""

    duration: float
    q0: tuple[float, ...]
    qd0: tuple[float, ...] = None  # type: ignore[assignment]  # zeros per joint
    qf: tuple[float, ...] = None  # type: ignore[assignment]  # resolved from the target
    qdf: tuple[float, ...] = None  # type: ignore[assignment]  # zeros per joint
    time_points: int = 101
    target: Target | None = None
    resolution: TargetResolution | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if self.qd0 is None:
            object.__setattr__(self, "qd0", _zeros(len(self.q0)))
        if self.qdf is None:
            object.__setattr__(self, "qdf", _zeros(len(self.q0)))


@dataclass(frozen=True, kw_only=True)
class Controls:
    """Torques [N m] as B-splines of ``degree`` with ``control_points`` per joint;
    ``torque_limits[j] = (low, high)`` for joint j (+-inf = unbounded); ``initial`` optional
    initial control points, shape (control_points, n_joints)."""

    degree: int = 3
    control_points: int = 12
    torque_limits: tuple[tuple[float, float], ...]
    initial: tuple[tuple[float, ...], ...] | None = None


@dataclass(frozen=True)
class Wall:
    """Half-plane {x : (x - point) . normal >= 0} every link must stay in; point [m], normal
    of unit length (normalised on load)."""

    point: tuple[float, float]
    normal: tuple[float, float]


@dataclass(frozen=True)
class Circle:
    """Circular obstacle: center [m], radius [m]."""

    center: tuple[float, float]
    radius: float


@dataclass(frozen=True)
class HalfSpace:
    """Half-space {x : (x - point) . normal >= 0} every collision sphere of a URDF robot must
    stay in; point (3,) [m], normal (3,) of unit length (normalised on load)."""

    point: tuple[float, float, float]
    normal: tuple[float, float, float]


@dataclass(frozen=True)
class Sphere:
    """Spherical obstacle of a spatial problem: center (3,) [m], radius [m]."""

    center: tuple[float, float, float]
    radius: float


@dataclass(frozen=True)
class Box:
    """Box obstacle of a spatial problem: center (3,) [m], edge lengths ``size`` (3,) [m]
    along its axes, which are the world's turned by the URDF roll-pitch-yaw ``rpy`` (3,)
    [rad] (R = Rz(yaw) Ry(pitch) Rx(roll))."""

    center: tuple[float, float, float]
    size: tuple[float, float, float]
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Environment:
    """Optional wall and obstacles the arm must avoid: a planar problem's wall and circles,
    or a spatial problem's half-spaces, spheres and boxes."""

    wall: Wall | None = None
    obstacles: tuple[Circle | Sphere | Box, ...] = ()
    half_spaces: tuple[HalfSpace, ...] = ()


@dataclass(frozen=True)
class Objective:
    """Weights (>= 0, not all zero) of the scalarised objective terms: effort (5) [N^2 m^2],
    terminal variance (20) [m^2], terminal mean error [m^2], power [W^2]."""

    effort: float = 1.0
    terminal_variance: float = 0.0
    terminal_mean_error: float = 0.0
    power: float = 0.0


@dataclass(frozen=True)
class Constraints:
    """How statistical constraints are imposed: mean - sigma_factor*std (mode "sigma"), the
    minimum over the support ("worst-case"; unbounded inputs are cut to the central box
    holding ``coverage`` probability) or the share of systems keeping every constraint at
    least ``probability`` ("chance"); terminal conditions on the mean or none."""

    sigma_factor: float = 1.0
    mode: str = "sigma"
    coverage: float = 0.999
    terminal: str = "mean"
    probability: float = 0.99
    """Mode "chance": the share of realisable systems that must keep every constraint."""


@dataclass(frozen=True)
class Solver:
    """SLSQP settings: iterations, tolerance, deterministic warm start, number of starts."""

    max_iterations: int = 300
    tolerance: float = 1e-8
    warm_start: str = "deterministic"
    starts: int = 1


@dataclass(frozen=True)
class Numerics:
    """Integration method, largest step [s] (None = one step per grid interval and knot),
    the seed of random choices (collocation points, extra starts), the reference integrator
    of the true dynamics (REFERENCE_ENGINES) and the closed loop's integrator
    (`CLOSED_LOOP_INTEGRATORS`)."""

    method: str = DEFAULT_METHOD
    max_step: float | None = DEFAULT_MAX_STEP
    seed: int = 0
    reference: str = DEFAULT_REFERENCE
    closed_loop_integrator: str = DEFAULT_CLOSED_LOOP_INTEGRATOR


@dataclass(frozen=True)
class Controller:
    """`controller`: joint PD tracking of the planned path, tau = tau_ff + kp (q_ref - q) +
    kd (qd_ref - qd); kp [N m/rad] and kd [N m s/rad] per joint, >= 0."""

    kind: str
    kp: tuple[float, ...]
    kd: tuple[float, ...]


@dataclass(frozen=True, kw_only=True)
class Problem:
    """A resolved problem file. ``source`` (file path) and ``overrides`` (``key.path=value``
    texts applied on load) record where it came from and are not part of equality."""

    name: str
    system: System | UrdfSystem
    task: Task
    controls: Controls
    environment: Environment = field(default_factory=Environment)
    objective: Objective = field(default_factory=Objective)
    constraints: Constraints = field(default_factory=Constraints)
    solver: Solver = field(default_factory=Solver)
    numerics: Numerics = field(default_factory=Numerics)
    uncertainty: Uncertainty | None = None
    formulation: str = "forward"
    controller: Controller | None = None
    source: str | None = field(default=None, compare=False)
    overrides: tuple[str, ...] = field(default=(), compare=False)

    @property
    def n_joints(self) -> int:
        """Number of joints (= links)."""
        return self.system.n_joints

    @property
    def is_uncertain(self) -> bool:
        """True when at least one parameter is uncertain."""
        return self.uncertainty is not None and len(self.uncertainty.parameters) > 0

    def nominal_value(self, path: str) -> float:
        """The value the file gives the parameter at ``path`` (``links.1.length``) [its unit].

        KeyError for a path that is not a parameter of this problem.
        """
        if models.is_environment_path(path):
            return _environment_value(self.environment, path)
        try:
            parsed = models.kind(self.system.kind).parse_path(path)
        except ValueError as error:
            raise KeyError(str(error)) from None
        if isinstance(self.system, UrdfSystem):
            return _urdf_value(self.system, self.task, parsed, path)
        key, index = parsed.key, parsed.index
        if index is None:
            return float(getattr(self.system, key))
        if index >= self.n_joints:
            raise KeyError(f"{path!r}: index {index} outside 0..{self.n_joints - 1}")
        if parsed.is_link:
            return float(getattr(self.system.links[index], key))
        if key == "joint_damping":
            return float(self.system.joint_damping[index])
        return float(getattr(self.task, key)[index])

    def with_values(self, values: Mapping[str, float]) -> Problem:
        """A copy with the parameters at the given paths set to the given values (e.g. one
        sample of the uncertain inputs); the resolved com and inertia do not follow a new
        length or mass. KeyError for an unknown path."""
        system, task, environment = self.system, self.task, self.environment
        for path, value in values.items():
            self.nominal_value(path)  # checks the path
            if models.is_environment_path(path):
                environment = environment_with_value(environment, path, float(value))
                continue
            parsed = models.kind(system.kind).parse_path(path)
            key, index = parsed.key, parsed.index
            value = float(value)
            if isinstance(system, UrdfSystem):
                system, task = _urdf_with_value(system, task, parsed, value)
            elif index is None:
                system = dataclasses.replace(system, **{key: value})
            elif parsed.is_link:
                links = list(system.links)
                links[index] = dataclasses.replace(links[index], **{key: value})
                system = dataclasses.replace(system, links=tuple(links))
            elif key == "joint_damping":
                damping = list(system.joint_damping)
                damping[index] = value
                system = dataclasses.replace(system, joint_damping=tuple(damping))
            else:
                vector = list(getattr(task, key))
                vector[index] = value
                task = dataclasses.replace(task, **{key: tuple(vector)})
        return dataclasses.replace(self, system=system, task=task, environment=environment)


def _environment_value(environment: Environment, path: str) -> float:
    """The file's value of an environment path (an offset: 0) [m]; KeyError for an
    obstacle, plane or key the environment lacks."""
    try:
        parsed = models.parse_environment_path(path)
    except ValueError as error:
        raise KeyError(str(error)) from None
    if parsed.key == "offset":
        planes = (environment.half_spaces if parsed.group == "half_spaces"
                  else (environment.wall,) if environment.wall is not None else ())
        if (parsed.index is not None and parsed.index >= len(planes)) or not planes:
            raise KeyError(f"{path!r}: no such plane")
        return 0.0
    if parsed.index >= len(environment.obstacles):
        raise KeyError(f"{path!r}: no obstacle {parsed.index}")
    value = getattr(environment.obstacles[parsed.index], parsed.key, None)
    if value is None:
        raise KeyError(f"{path!r}: obstacle {parsed.index} has no {parsed.key}")
    if parsed.component is None:
        return float(value)
    if parsed.component >= len(value):
        raise KeyError(f"{path!r}: component {parsed.component} out of range")
    return float(value[parsed.component])


def _moved(point: tuple[float, ...], normal: tuple[float, ...], offset: float) -> tuple:
    return tuple(float(p + offset * n) for p, n in zip(point, normal, strict=True))


def environment_with_value(environment: Environment, path: str, value: float) -> Environment:
    """`Problem.with_values` of one checked environment path: an obstacle's centre, radius
    or size set, or a plane's point moved by the offset along its normal."""
    parsed = models.parse_environment_path(path)
    if parsed.group == "wall":
        wall = environment.wall
        return dataclasses.replace(environment, wall=dataclasses.replace(
            wall, point=_moved(wall.point, wall.normal, value)))
    if parsed.group == "half_spaces":
        planes = list(environment.half_spaces)
        plane = planes[parsed.index]
        planes[parsed.index] = dataclasses.replace(
            plane, point=_moved(plane.point, plane.normal, value))
        return dataclasses.replace(environment, half_spaces=tuple(planes))
    obstacles = list(environment.obstacles)
    obstacle = obstacles[parsed.index]
    if parsed.component is None:
        obstacle = dataclasses.replace(obstacle, **{parsed.key: value})
    else:
        vector = list(getattr(obstacle, parsed.key))
        vector[parsed.component] = value
        obstacle = dataclasses.replace(obstacle, **{parsed.key: tuple(vector)})
    obstacles[parsed.index] = obstacle
    return dataclasses.replace(environment, obstacles=tuple(obstacles))


def _urdf_value(system: UrdfSystem, task: Task, parsed: Any, path: str) -> float:
    """The file's value of a URDF robot's parameter (a parsed path of
    motionuq.models.urdf.checks.parse_path); KeyError for one the problem lacks."""
    if parsed.key == "payload_mass":
        return float(system.payload.mass)
    if parsed.key == "payload_com":
        return float(system.payload.com[parsed.axis])
    if parsed.is_link:
        return float(system.link_mass(parsed.link))
    if parsed.index >= system.n_joints:
        raise KeyError(f"{path!r}: index {parsed.index} outside 0..{system.n_joints - 1}")
    if parsed.key == "joint_damping":
        return float(system.joint_damping[parsed.index])
    return float(getattr(task, parsed.key)[parsed.index])


def _urdf_with_value(
    system: UrdfSystem, task: Task, parsed: Any, value: float
) -> tuple[UrdfSystem, Task]:
    """`Problem.with_values` of one checked parameter of a URDF robot."""
    if parsed.key == "payload_mass":
        return dataclasses.replace(
            system, payload=dataclasses.replace(system.payload, mass=value)
        ), task
    if parsed.key == "payload_com":
        com = list(system.payload.com)
        com[parsed.axis] = value
        payload = dataclasses.replace(system.payload, com=tuple(com))
        return dataclasses.replace(system, payload=payload), task
    if parsed.is_link:
        masses = tuple(
            (name, value if name == parsed.link else mass) for name, mass in system.link_masses
        )
        return dataclasses.replace(system, link_masses=masses), task
    if parsed.key == "joint_damping":
        damping = list(system.joint_damping)
        damping[parsed.index] = value
        return dataclasses.replace(system, joint_damping=tuple(damping)), task
    vector = list(getattr(task, parsed.key))
    vector[parsed.index] = value
    return system, dataclasses.replace(task, **{parsed.key: tuple(vector)})


def total_degree_basis_size(n_parameters: int, order: int) -> int:
    """n_b = (n_p + p_o)! / (n_p! p_o!), the size of the total-degree basis; an upper bound of
    the basis size under a q-norm or interaction truncation."""
    return math.comb(n_parameters + order, order)


def collocation_size(n_b: int, factor: float) -> int:
    """n_cp = ceil(factor * n_b), the number of collocation points; the product is rounded to
    9 decimals first so that e.g. 1.1 * 10 gives 11, not 12."""
    return math.ceil(round(factor * n_b, 9))


def propagation_elements(
    n_parameters: int, order: int, factor: float, time_points: int, n_joints: int
) -> int:
    """Values one propagation holds: n_b terms x n_cp points x n_t times x 2n states (the
    quantity MAX_PROPAGATION_ELEMENTS bounds)."""
    n_b = total_degree_basis_size(n_parameters, order)
    return n_b * collocation_size(n_b, factor) * time_points * 2 * n_joints


def propagation_size(problem: Problem) -> tuple[int, int]:
    """(n_b, n_cp) of a problem from the total-degree count: (1, 1) when deterministic."""
    uncertainty = problem.uncertainty
    if uncertainty is None or not uncertainty.parameters:
        return 1, 1
    n_b = total_degree_basis_size(uncertainty.n_parameters, uncertainty.order)
    return n_b, collocation_size(n_b, uncertainty.collocation.factor)
