"""Certification: the solved plan replayed through the true (not surrogate) dynamics.

Systems: `n_samples` draws from the input distribution (seeded) plus, for bounded inputs,
an even grid over the support that includes its corners (unbounded inputs: the grid spans
the central `coverage` box). Each is integrated by the adaptive reference integrator and
checked on a time grid `FINE_FACTOR` times finer than the task grid, so a violation
between task-grid points is reported, not hidden. The plan runs as the robot would run it
(`motionuq.checks.replay`: open loop, ideal tracking of a planned path, or PD tracking
saturated at the limits). Constraints checked: every link's signed distance to every
obstacle and every moving joint's distance to the wall must be >= 0, the torque each
system needs must respect the limits, and its joint angles and rates must stay within the
joint limits (a URDF's position and velocity limits; none for a planar arm) at every time
of the check grid. Reported: the share of systems that break
any constraint (and by more than `TOLERANCE`), the worst violation and where, and the
spread of the terminal tip error.

A system breaks a constraint when it passes it by more than certify resolves: RESOLUTION
[m, rad or rad/s] for a distance or a joint limit, `torque_rounding` for a torque. Both lie
far above rounding (~1e-15 of the operands) and far below TOLERANCE, so a plan that sits
exactly on a constraint (an active row of a shared joint path: every system at the same
distance, 0 up to the last bits of the CPU and SLSQP's last iterate) is counted the same on
every machine.

Coverage box: worst-case constraints cover bounded inputs over their support but unbounded
ones only over the central box holding probability `constraints.coverage` (as a whole: each
of the k unbounded inputs gets coverage**(1/k)). Random systems outside that box are
certified but not guaranteed, so the summary also gives the share of random systems
outside the box (0 when every input is bounded), its expectation 1 - P(box) (= 1 - coverage
when k >= 1, else 0), and the share of violating random systems inside and outside the box
(NaN when no random system is there). With p = share_random_outside:
share_violating_random_inside * (1 - p) + share_violating_random_outside * p =
share_violating_random (a term of weight 0 dropped).
"""

from __future__ import annotations

import dataclasses
import itertools
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from motionuq.checks.binomial import clopper_pearson
from motionuq.checks.montecarlo import sample_parameters
from motionuq.checks.replay import TrueStates, placed, shares_one_geometry, true_states
from motionuq.dual import Dual
from motionuq.models.base import Environment, JointLimits
from motionuq.models.world import environment_of, take_rows
from motionuq.nlp.assemble import Built
from motionuq.nlp.formulation import FINE_FACTOR
from motionuq.parallel import Runner

TOLERANCE = 1e-4  # [m] a violation beyond this counts as "broken by more than 0.1 mm"
TORQUE_TOLERANCE = 1e-5  # of the largest finite torque limit: the torque counterpart
JOINT_TOLERANCE = 1e-4  # [rad or rad/s] the joint-limit counterpart of TOLERANCE
RESOLUTION = 1e-9  # [m, rad or rad/s] the smallest violation that counts (module docstring)
SUPPORT_GRID_TOTAL = 400  # about this many support-grid systems in all
CHUNK = 250  # systems integrated together; fixed, so results do not depend on workers


@dataclass(frozen=True, eq=False)
class CertifyResult:
    """What `certify` found (see the module docstring), one field per number.

    n_r random systems, n_g support-grid systems, n_s = n_r + n_g; a deterministic problem
    has the nominal system only (n_r = 1, n_g = 0). Shares are fractions in [0, 1];
    violations are > 0 where a constraint is broken. In field order:

    systems, random_systems, support_grid_systems : int
        n_s, n_r, n_g.
    seed : int
        Seed of the random draw.
    fine_grid_points : int
        Times of the check grid, FINE_FACTOR * (n_t - 1) + 1.
    share_violating, share_violating_random : float
        Share of all systems, and of the random ones (0 if none), breaking any constraint
        (by more than RESOLUTION, or `torque_rounding` for a torque).
    share_violating_beyond_tolerance : float
        Share of all systems breaking one by more than `tolerance` (a torque limit: by more
        than `torque_tolerance`; a joint limit: by more than JOINT_TOLERANCE).
    tolerance : float
        TOLERANCE [m].
    worst_violation : float
        The largest violation over all systems and times [m, or N m for the torque, rad or
        rad/s for a joint limit]; 0 when nothing is constrained.
    worst_parameters : dict[str, float]
        Parameter path -> physical value of the system with the worst violation ({} for a
        deterministic problem).
    torque_violation : float
        Largest excess over the limits [N m] (<= 0: within) of the torque the systems need:
        the plan's (open loop), each system's inverse dynamics along the path (inverse),
        or what the PD law asks of the drives before they saturate (closed loop).
    geometric_violation : float
        The largest signed-distance violation alone [m] (-inf when nothing geometric is
        constrained).
    share_geometric_violating : float
        Share of all systems breaking an obstacle or wall constraint (by > RESOLUTION).
    share_torque_exceeding : float
        Share of all systems whose torque exceeds a limit (closed loop: that saturate).
    joint_limit_violation : float
        Largest excess over the joint limits [rad for a position, rad/s for a rate] (<= 0:
        within) over all systems and check-grid times: max of lower - q, q - upper and
        |qd| - v_max; -inf when the arm has no joint limits.
    share_joint_limit_exceeding : float
        Share of all systems whose joint angle or rate leaves its limits somewhere (by more
        than RESOLUTION).
    terminal_error_mean, terminal_error_std : ndarray (n_dim,)
        Mean and std (ddof 1; zeros for fewer than two) of e = tip_ref - tip(t_f) [m] over
        the random systems.
    terminal_error_max_norm, terminal_error_p95_norm : float
        Largest |e| over all systems and 95th percentile of |e| over the random ones [m].
    constraints_mode : str
        The design's `constraints.mode` ("none" for a deterministic problem).
    coverage : float
        `constraints.coverage`, the probability the central box holds.
    unbounded_inputs : int
        k, the uncertain inputs with an unbounded support.
    random_systems_outside : int
        Random systems outside the coverage box.
    share_random_outside, expected_share_random_outside : float
        Their share (0 if no random system), and its expectation 1 - P(box).
    share_violating_random_inside, share_violating_random_outside : float
        Share breaking a constraint among the random systems inside / outside the box (NaN
        when none is there).
    share_violating_random_low, share_violating_random_high : float
        The 95 % Clopper-Pearson interval of the share of random systems breaking a
        constraint (`motionuq.checks.binomial`).
    probability, probability_holds : float, bool
        Chance mode: `constraints.probability` p, and whether the interval's upper end is at
        most 1 - p (the true share of systems keeping every constraint is at least p with
        95 % confidence). NaN and False in the other modes.
    covered_geometric_violation, covered_torque_violation, covered_joint_limit_violation :
        float
        `geometric_violation`, `torque_violation` and `joint_limit_violation` over the
        systems inside the coverage box only (the support grid and the random systems
        inside): what worst-case mode promises and its verdict reads (the same numbers
        when every input is bounded; NaN in files certified before they existed).
    stopped_early : bool
        The check stopped after the first chunk (in draw order) holding a system beyond a
        joint limit (`certify(..., stop_at_hard_limit=True)`, the planner's hard-limit
        check: the verdict is then decided); every count and share above is of the
        `systems` checked, the first of the draw. False: every system drawn was checked.

    `as_section()` is the flat dict stored in a result file's `certify` group (the field
    names, in this order, as keys): what `motionuq show` reads back.
    """

    systems: int
    random_systems: int
    support_grid_systems: int
    seed: int
    fine_grid_points: int
    share_violating: float
    share_violating_random: float
    share_violating_beyond_tolerance: float
    tolerance: float
    worst_violation: float
    worst_parameters: dict[str, float]
    torque_violation: float
    geometric_violation: float
    share_geometric_violating: float
    share_torque_exceeding: float
    joint_limit_violation: float
    share_joint_limit_exceeding: float
    terminal_error_mean: NDArray
    terminal_error_std: NDArray
    terminal_error_max_norm: float
    terminal_error_p95_norm: float
    constraints_mode: str
    coverage: float
    unbounded_inputs: int
    random_systems_outside: int
    share_random_outside: float
    expected_share_random_outside: float
    share_violating_random_inside: float
    share_violating_random_outside: float
    share_violating_random_low: float = float("nan")
    share_violating_random_high: float = float("nan")
    probability: float = float("nan")
    probability_holds: bool = False
    covered_geometric_violation: float = float("nan")
    covered_torque_violation: float = float("nan")
    covered_joint_limit_violation: float = float("nan")
    stopped_early: bool = False

    def as_section(self) -> dict:
        """The result as a result file's `certify` group: field name -> value, in order."""
        section = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        section["worst_parameters"] = dict(self.worst_parameters)
        return section


@dataclass(frozen=True, eq=False)
class CertifyChunk:
    """One chunk of systems to check (a picklable task): the plan's control points
    (n_ctrl, n) [N m], the physical parameters theta (m, n_p) and the check grid (n_f,) [s]."""

    built: Built
    control_points: NDArray
    theta: NDArray
    fine: NDArray


def torque_rounding(low: NDArray, high: NDArray) -> float:
    """Torque excess [N m] below which a torque respects its limits: RESOLUTION of the
    largest finite limit (at least RESOLUTION N m). An open-loop plan's control points are
    clipped to the limits, so its spline (a convex combination of them) passes a limit by
    rounding only (~1e-14 N m on the paper's +-10 N m); a joint path's torque sits on a
    limit where its statistical row is active."""
    limits = np.abs(np.concatenate([np.ravel(low), np.ravel(high)]))
    finite = limits[np.isfinite(limits)]
    return RESOLUTION * max(1.0, float(np.max(finite)) if finite.size else 1.0)


def torque_tolerance(low: NDArray, high: NDArray) -> float:
    """Torque excess [N m] beyond which a system counts as "broken by more than the
    tolerance": TORQUE_TOLERANCE of the largest finite limit (1e-4 N m on +-10 N m)."""
    limits = np.abs(np.concatenate([np.ravel(low), np.ravel(high)]))
    finite = limits[np.isfinite(limits)]
    return TORQUE_TOLERANCE * max(1.0, float(np.max(finite)) if finite.size else 1.0)


def support_grid(built: Built) -> NDArray:
    """Physical parameter samples (m, n_p): an even grid over the support (corners included)."""
    joint = built.joint
    low, high = joint.standard_box(built.constraints.coverage)
    n_p = joint.n_p
    per_dim = max(2, round(SUPPORT_GRID_TOTAL ** (1.0 / n_p)))
    axes = [np.linspace(lo, hi, per_dim) for lo, hi in zip(low, high, strict=True)]
    grid = np.array(list(itertools.product(*axes)))
    return joint.to_physical(grid)


def outside_coverage(built: Built, theta: NDArray) -> NDArray:
    """Mask (n_s,) of the physical samples theta (n_s, n_p) outside the central coverage box
    (only unbounded inputs can be outside; all False for a deterministic problem)."""
    if not built.is_uncertain or theta.shape[1] == 0:
        return np.zeros(len(theta), dtype=bool)
    joint = built.joint
    low, high = joint.standard_box(built.constraints.coverage)
    xi = joint.to_standard(theta)
    unbounded = np.array([not d.is_bounded for d in joint.marginals])
    out = (xi < low) | (xi > high)
    return np.any(out[:, unbounded], axis=1)


def unbounded_inputs(built: Built) -> int:
    """Number of uncertain inputs with an unbounded (or half-bounded) support."""
    if not built.is_uncertain:
        return 0
    return sum(not d.is_bounded for d in built.joint.marginals)


def expected_share_outside(built: Built) -> float:
    """Probability [-] that a random system falls outside the central coverage box:
    1 - prod over unbounded inputs of P(box side) (= 1 - coverage if any is unbounded)."""
    if not built.is_uncertain:
        return 0.0
    joint = built.joint
    low, high = joint.standard_box(built.constraints.coverage)
    inside = 1.0
    for d, lo, hi in zip(joint.marginals, low, high, strict=True):
        if not d.is_bounded:
            inside *= float(d.cdf(hi) - d.cdf(lo))
    return float(1.0 - inside)


def _share(mask: NDArray) -> float:
    """Mean of a boolean mask, NaN when it is empty."""
    return float(np.mean(mask)) if mask.size else float("nan")


def torque_excess(torque: NDArray, low: NDArray, high: NDArray) -> NDArray:
    """Largest excess [N m] of torques (m, n_t, n) over the limits (n,), per system (m,)."""
    return np.max(np.maximum(torque - high, low - torque), axis=(1, 2))


def joint_limit_excess(states: NDArray, limits: JointLimits | None) -> NDArray:
    """Largest excess over the joint limits [rad or rad/s] of the states [q, qd] (m, n_t,
    2n) per system (m,): the max over times and joints of lower - q, q - upper and |qd| -
    v_max (<= 0: within; -inf without limits)."""
    if limits is None:
        return np.full(states.shape[0], -np.inf)
    n = limits.n_joints
    q, qd = states[..., :n], states[..., n:]
    position = np.maximum(limits.lower - q, q - limits.upper)
    # No NaN: the limits are finite or +-inf (never inf - inf), the states finite.
    excess = np.maximum(position, np.abs(qd) - limits.velocity)
    return np.max(excess, axis=(1, 2))


def _compiled_check(
    built: Built, true: TrueStates, env: Environment
) -> tuple[NDArray, NDArray, NDArray, NDArray] | None:
    """`_check_chunk`'s numbers by the robots' compiled geometry check (`worst_clearance`:
    a planar arm; the same bits as placing the points and measuring the clearances in
    numpy), or None when they have none or every system shares one geometry (placed
    once anyway)."""
    check = getattr(true.robots, "worst_clearance", None)
    if check is None or shares_one_geometry(built):
        return None
    n_s = true.states.shape[0] if true.robot is None else len(true.robot)
    robot = np.arange(n_s) if true.robot is None else true.robot
    found = check(true.states, env, robot)
    if found is None:
        return None
    worst, tip = found
    excess = np.broadcast_to(torque_excess(true.torque, *built.torque_limits), n_s)
    joints = joint_limit_excess(true.states, built.joint_limits)  # per robot row
    return worst, tip, excess, joints if true.robot is None else take_rows(joints, true.robot)


def _check_chunk(task: CertifyChunk) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Largest geometric violation [m] (m,) (-inf: no geometric constraint), terminal tip
    (m, n_dim) [m], largest torque excess over the limits [N m] (m,) of the torques the
    systems ask for (module `replay`) and largest joint-limit excess [rad or rad/s] (m,)
    of the m systems of one chunk."""
    env = environment_of(task.built.model, task.built.environment, task.theta)
    true = true_states(task.built, task.control_points, task.theta, task.fine)
    found = _compiled_check(task.built, true, env)
    return _numpy_check(task.built, true, env) if found is None else found


def _numpy_check(
    built: Built, true: TrueStates, env: Environment
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """`_check_chunk`'s numbers by numpy: the geometry placed on the check grid, its
    clearances measured, the largest violation taken."""
    motion = placed(built, true)
    n_s = len(motion.tip)
    excess = np.broadcast_to(torque_excess(motion.torque, *built.torque_limits), n_s)
    joints = joint_limit_excess(motion.states, built.joint_limits)
    # One geometry shared by every system (a position-controlled path whose geometry no
    # uncertain parameter moves: replay broadcasts it): its distances once.
    shared = motion.points.ndim > 0 and motion.points.strides[0] == 0
    points = motion.points[:1] if shared else motion.points
    # An uncertain environment gives every system its own distances to the one geometry.
    clearances = env.clearances(Dual(points))
    m = max(len(clearances.wall.value), len(clearances.obstacles.value))
    violations = []
    if env.has_wall:
        violations.append(-clearances.wall.value.reshape(m, -1))
    if env.n_obstacles:
        violations.append(-clearances.obstacles.value.reshape(m, -1))
    worst = (
        np.max(np.concatenate(violations, axis=1), axis=1)
        if violations
        else np.full(m, -np.inf)
    )
    worst = np.broadcast_to(worst, n_s).copy()
    return worst, motion.tip[:, -1, :], excess, joints


def certify(
    built: Built,
    control_points: NDArray,
    n_samples: int = 2000,
    seed: int = 0,
    runner: Runner | None = None,
    progress: Callable[[int, int], None] | None = None,
    stop_at_hard_limit: bool = False,
) -> CertifyResult:
    """Certify the plan `control_points` (n_ctrl, n) [N m] on n_samples random systems
    (drawn with `seed`) and the support grid (see the module docstring); the chunks of
    CHUNK systems run on `runner`'s workers (default: in this process); progress(done,
    total) is called with the systems checked so far, in chunk order. stop_at_hard_limit:
    stop after the first chunk that holds a system beyond a joint limit (by more than
    RESOLUTION), the result then of the systems checked (`stopped_early`)."""
    control_points = np.asarray(control_points, dtype=float)
    fine = np.linspace(0.0, built.duration, FINE_FACTOR * (len(built.grid) - 1) + 1)
    if built.is_uncertain:
        rng = np.random.default_rng(seed)
        random_theta = sample_parameters(built, n_samples, rng)
        grid_theta = support_grid(built)
        theta = np.concatenate([random_theta, grid_theta])
    else:
        theta = np.empty((1, 0))
        random_theta = theta
        grid_theta = np.empty((0, 0))
    # Chunks are cut before dispatch, of a fixed size, and put back in order: the numbers
    # do not depend on the number of workers or the backend.
    chunks = [theta[start : start + CHUNK] for start in range(0, len(theta), CHUNK)]
    tasks = [CertifyChunk(built, control_points, chunk, fine) for chunk in chunks]
    parts = []
    done = 0
    stopped = False
    results = (runner or Runner(1)).imap(_check_chunk, tasks)
    for part, chunk in zip(results, chunks, strict=False):
        parts.append(part)
        done += len(chunk)
        if progress is not None:
            progress(done, len(theta))
        if stop_at_hard_limit and done < len(theta) and np.any(part[3] > RESOLUTION):
            stopped = True  # the verdict is decided: the rest is not integrated
            with warnings.catch_warnings():  # joblib's note that it cancelled them
                warnings.filterwarnings("ignore", r"\d+ tasks (which were still being "
                                        "processed|have been successfully executed)",
                                        UserWarning)  # fmt: skip
                results.close()
            break
    if stopped:  # the first `done` systems of the draw: random ones first, then the grid
        theta = theta[:done]
        random_theta = random_theta[:done]
        grid_theta = grid_theta[: done - len(random_theta)]
    worst = np.concatenate([part[0] for part in parts])
    tip_final = np.concatenate([part[1] for part in parts])
    excess = np.concatenate([part[2] for part in parts])
    joints = np.concatenate([part[3] for part in parts])
    low, high = built.torque_limits
    torque_violation = float(np.max(excess))
    # A torque over a limit breaks the plan: open loop, the plan's own torque (the same for
    # every system, over by rounding only when clipped); a joint path, the torque a system
    # needs to follow it (inverse) or asks of its drives (closed loop: they saturate).
    exceeding = excess > torque_rounding(low, high)
    geometric_all = worst.copy()
    geometric = float(np.max(worst)) if np.isfinite(np.max(worst)) else float("-inf")
    colliding = worst > RESOLUTION
    share_geometric = float(np.mean(colliding))
    # A joint angle or rate past its limit breaks the plan as a collision does.
    leaving = joints > RESOLUTION
    broken_tol = (
        (worst > TOLERANCE)
        | (exceeding & (excess > torque_tolerance(low, high)))
        | (joints > JOINT_TOLERANCE)
    )
    worst = np.where(exceeding, np.maximum(worst, excess), worst)
    worst = np.where(leaving, np.maximum(worst, joints), worst)
    tip_target = built.model.tip_at(built.q_target)
    error = tip_target - tip_final
    error_norm = np.sqrt(np.sum(error**2, axis=1))
    n_random = len(random_theta)
    broken = colliding | exceeding | leaving
    index = int(np.argmax(worst))
    worst_theta = theta[index] if theta.shape[1] else np.empty(0)
    paths = built.paths
    outside = outside_coverage(built, random_theta)
    covered = ~np.concatenate([outside, np.zeros(len(theta) - n_random, dtype=bool)])
    broken_random = broken[:n_random]
    interval = clopper_pearson(int(np.sum(broken_random)), n_random) if n_random else (0.0, 1.0)
    chance = built.is_uncertain and built.constraints.mode == "chance"
    probability = float(built.constraints.probability) if chance else float("nan")
    return CertifyResult(
        systems=len(theta),
        random_systems=int(n_random),
        support_grid_systems=len(grid_theta),
        seed=int(seed),
        fine_grid_points=len(fine),
        share_violating=float(np.mean(broken)),
        share_violating_random=float(np.mean(broken[:n_random])) if n_random else 0.0,
        share_violating_beyond_tolerance=float(np.mean(broken_tol)),
        tolerance=TOLERANCE,
        worst_violation=float(np.max(worst)) if np.isfinite(np.max(worst)) else 0.0,
        worst_parameters={p: float(v) for p, v in zip(paths, worst_theta, strict=True)},
        torque_violation=torque_violation,
        geometric_violation=geometric,
        share_geometric_violating=share_geometric,
        share_torque_exceeding=float(np.mean(exceeding)),
        joint_limit_violation=float(np.max(joints)),
        share_joint_limit_exceeding=float(np.mean(leaving)),
        terminal_error_mean=error[:n_random].mean(axis=0) if n_random else error.mean(0),
        terminal_error_std=error[:n_random].std(axis=0, ddof=1)
        if n_random > 1
        else np.zeros(error.shape[1]),
        terminal_error_max_norm=float(np.max(error_norm)),
        terminal_error_p95_norm=float(np.quantile(error_norm[:n_random], 0.95)),
        constraints_mode=built.constraints.mode if built.is_uncertain else "none",
        coverage=float(built.constraints.coverage),
        unbounded_inputs=unbounded_inputs(built),
        random_systems_outside=int(np.sum(outside)),
        share_random_outside=_share(outside) if n_random else 0.0,
        expected_share_random_outside=expected_share_outside(built),
        share_violating_random_inside=_share(broken_random[~outside]),
        share_violating_random_outside=_share(broken_random[outside]),
        share_violating_random_low=interval[0],
        share_violating_random_high=interval[1],
        probability=probability,
        probability_holds=bool(chance and interval[1] <= 1.0 - probability),
        covered_geometric_violation=_largest(geometric_all, covered),
        covered_torque_violation=_largest(excess, covered),
        covered_joint_limit_violation=_largest(joints, covered),
        stopped_early=stopped,
    )


def _largest(values: NDArray, mask: NDArray) -> float:
    """The largest of values (n_s,) where mask (n_s,) holds; -inf when it holds nowhere."""
    chosen = np.asarray(values)[mask]
    return float(np.max(chosen)) if chosen.size else float("-inf")
