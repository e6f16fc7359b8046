"""`motionuq export`: a result's plan sampled at a controller's rate, in a file it plays.

The samples are at t_k = k / rate, k = 0..N, N = rate × t_f (a whole number: a rate
whose period does not divide the duration is refused), the first t = 0 and the last
exactly t_f: N + 1 samples, one control period apart (`motionuq.output.trajectory.
export_times`: each the float nearest k / rate, so 1.499 s and not 1.4989999999999999).

What the columns are, by formulation (`ExportHeader.motion`, `.effort_source`):

- **A joint-path plan** (`formulation: inverse`, with or without a controller): the
  positions, velocities and accelerations are the path spline q(t) and its first two
  derivatives (scipy's BSpline); the effort is the nominal feed-forward torque
  tau_ff = M(q) q'' + C(q, q') q' + N(q, q') of the nominal arm (every uncertain
  parameter at its mean), the model's inverse dynamics. A closed loop's controller adds
  Kp (q_ref - q) + Kd (q'_ref - q') to it: kp and kd are in the header. These are the
  torques the result file stores on its task grid (`/torque`), now at every sample.
- **An open-loop torque plan** (`formulation: forward`): the effort is the planned torque
  spline itself; the positions and velocities are those of the nominal arm driven by it,
  integrated by the reference integrator (`motionuq.models.reference`: scipy's adaptive
  DOP853, rtol 1e-10, restarted at every knot, its dense output at the samples), and the
  accelerations the nominal forward dynamics at those states. Every other realisable arm
  moves otherwise (the result file's statistics say how far): the motion columns are what
  the nominal arm does, for a controller's reference or a check.

A plan whose status is not `converged` is refused unless forced; the header then says
`forced: true` and carries the status and message.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import BSpline

from motionuq.commands.target import output_target
from motionuq.errors import ResultFileError, SpecError
from motionuq.models.reference import reference_trajectory
from motionuq.nlp.assemble import Built, build
from motionuq.output import hdf5
from motionuq.output.trajectory import EXPORT_FORMATS, export_times, write_export
from motionuq.planning.record import problem_hash
from motionuq.records import ExportHeader, ParetoRecord, PlanRecord, SampledPlan
from motionuq.spec import load_problem_text
from motionuq.version import __version__

DEFAULT_RATE = 1000.0  # [Hz] the Franka's control rate
MAX_RATE = 1e5  # [Hz] above it, a file of samples is no controller's input
WHOLE = 1e-9  # relative slack of rate × duration being a whole number (its rounding)

MOTION = {
    "path": "the planned joint path q(t) and its derivatives (the B-spline)",
    "forward": "the nominal arm under the planned torques, reference integrator (scipy "
    "DOP853, rtol 1e-10); accelerations its forward dynamics",
}
EFFORT = {
    "path": "nominal feed-forward torque: inverse dynamics of the nominal arm on the path",
    "forward": "planned torque (the open-loop plan's spline)",
}


@dataclass
class ExportOutput:
    """What `export` wrote: the file, its format and the samples."""

    path: Path
    format: str
    plan: SampledPlan


def sample_count(rate: float, duration: float) -> int:
    """N = rate × duration control periods [1/s × s]; SpecError (`--rate`) for a rate
    that is not finite and positive, above MAX_RATE, or whose period does not divide the
    duration."""
    if not np.isfinite(rate) or rate <= 0:
        raise SpecError(f"the rate must be a positive number of Hz, not {rate}",
                        key_path="--rate")  # fmt: skip
    if rate > MAX_RATE:
        raise SpecError(f"the rate {rate:g} Hz is above {MAX_RATE:g} Hz", key_path="--rate")
    periods = rate * duration
    n = round(periods)
    if n < 1 or abs(periods - n) > WHOLE * max(1.0, periods):
        raise SpecError(
            f"rate x duration = {rate:g} Hz x {duration:g} s = {periods:.12g} is not a whole "
            "number of control periods; choose a rate whose period divides the duration",
            key_path="--rate",
        )
    return int(n)


def sample_times(rate: float, duration: float, n: int) -> np.ndarray:
    """t_k = k / rate, k = 0..n, the last exactly t_f (n + 1,) [s] (`export_times`)."""
    return export_times(rate, duration, n)


def _problem_of(record: PlanRecord, path: Path) -> Built:
    try:
        problem = load_problem_text(record.problem_yaml, source=f"{path}:problem_yaml")
    except SpecError as error:
        raise ResultFileError(f"{path}: its stored problem is not valid: {error}") from None
    return build(problem)


def joint_names(built: Built) -> tuple[str, ...]:
    """The URDF names of the planned joints, or joint_0, joint_1, ... (planar)."""
    names = getattr(built.problem.system, "joints", None)
    return tuple(names) if names else tuple(f"joint_{i}" for i in range(built.model.n_joints))


def robot_name(built: Built) -> str:
    system = built.problem.system
    if system.kind == "urdf":
        return str(system.robot or system.urdf)
    return f"{system.kind}, {built.model.n_joints} links"


def _limits(built: Built) -> dict:
    low, high = built.torque_limits
    joints = built.joint_limits
    as_tuple = (lambda v: None) if joints is None else (lambda v: tuple(float(x) for x in v))
    return {
        "torque_lower": tuple(float(x) for x in np.broadcast_to(low, (built.model.n_joints,))),
        "torque_upper": tuple(float(x) for x in np.broadcast_to(high, (built.model.n_joints,))),
        "position_lower": as_tuple(None if joints is None else joints.lower),
        "position_upper": as_tuple(None if joints is None else joints.upper),
        "velocity_limit": as_tuple(None if joints is None else joints.velocity),
    }


def sample_plan(
    record: PlanRecord, built: Built, rate: float, source: str = "", forced: bool = False
) -> SampledPlan:
    """The record's plan sampled at `rate` [Hz] (module docstring)."""
    n = sample_count(rate, built.duration)
    times = sample_times(rate, built.duration, n)
    spline = BSpline(np.asarray(record.knots, float), np.asarray(record.control_points, float),
                     int(record.degree))  # fmt: skip
    nominal = built.model.nominal()
    n_joints = built.model.n_joints
    form = "path" if built.is_inverse else "forward"
    if form == "path":
        q, qd, qdd = spline(times), spline.derivative(1)(times), spline.derivative(2)(times)
        effort = nominal.inverse_dynamics(q[:, None], qd[:, None], qdd[:, None])[:, 0]
    else:
        effort = spline(times)
        states = reference_trajectory(nominal, spline, nominal.x0, times)[:, 0]
        q, qd = states[:, :n_joints], states[:, n_joints:]
        # The nominal batch is one arm: its forward dynamics one sample at a time.
        qdd = np.concatenate([nominal.state_derivative(x[None], tau[None])[:, n_joints:]
                              for x, tau in zip(states, effort, strict=True)])  # fmt: skip
    controller = built.problem.controller
    header = ExportHeader(
        status=record.status,
        message=record.message,
        forced=bool(forced),
        problem_sha256=str(record.attrs.get("problem_sha256") or problem_hash(record.problem_yaml)),
        name=built.problem.name,
        robot=robot_name(built),
        kind=built.problem.system.kind,
        formulation=built.problem.formulation,
        controller="none" if controller is None else controller.kind,
        kp=None if controller is None else tuple(float(k) for k in controller.kp),
        kd=None if controller is None else tuple(float(k) for k in controller.kd),
        rate_hz=float(rate),
        duration_s=built.duration,
        samples=n + 1,
        motion=MOTION[form],
        effort_source=EFFORT[form],
        **_limits(built),
        source=source,
        motionuq_version=__version__,
    )
    return SampledPlan(header, joint_names(built), times, np.asarray(q), np.asarray(qd),
                       np.asarray(qdd), np.asarray(effort))  # fmt: skip


def default_path(result_path: Path, fmt: str) -> Path:
    """RESULT.h5 -> RESULT.FMT beside it."""
    return result_path.with_suffix(f".{fmt}")


def export(
    result_path: Path,
    rate: float = DEFAULT_RATE,
    fmt: str | None = None,
    out: Path | None = None,
    force: bool = False,
) -> ExportOutput:
    """Sample the plan of a result file at `rate` [Hz] and write it as `fmt` (csv, json,
    npz; None: `out`'s suffix, else csv) to `out` (default: the result file with the
    format's suffix; a folder: FOLDER/RESULT-STEM.FMT; `motionuq.commands.target`).
    SpecError for bad arguments, ResultFileError for a missing file, a sweep file or a
    plan that is not `converged` without `force`."""
    result_path = Path(result_path)
    target, fmt = output_target(out, fmt, EXPORT_FORMATS, result_path.stem)
    if not np.isfinite(rate) or rate <= 0 or rate > MAX_RATE:
        sample_count(rate, 1.0)  # the argument's own error, before any file is read
    record = hdf5.read_any(result_path)
    if isinstance(record, ParetoRecord):
        raise ResultFileError(
            f"{result_path}: a Pareto sweep file holds many plans; export one result file"
        )
    if record.status != "converged" and not force:
        raise ResultFileError(
            f"{result_path}: the plan's status is {record.status!r} ({record.message}); "
            "export refuses a plan that is not converged unless given --force"
        )
    built = _problem_of(record, result_path)
    plan = sample_plan(record, built, rate, str(result_path),
                       forced=record.status != "converged")  # fmt: skip
    target = target if target is not None else default_path(result_path, fmt)
    if target.resolve() == result_path.resolve():
        raise SpecError("the export would overwrite the result file", key_path="-o")
    target.parent.mkdir(parents=True, exist_ok=True)
    return ExportOutput(write_export(target, plan, fmt), fmt, plan)
