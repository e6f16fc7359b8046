"""``uncertainty``: gPC settings. ``order`` p_o, ``collocation`` (factor n_cp / n_b, rule),
``truncation`` (q_norm, max_interaction) and ``parameters``: parameter path
(``payload_mass``, ``links.1.length``, ``q0.0``: the kind's own, motionuq.models) ->
{distribution, its parameters}. Distribution names and parameters are those of
motionuq.uq.distributions; a distribution may put at most NONPHYSICAL_PROBABILITY on
non-physical values of its parameter (a negative mass, a com off the link, ...)."""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from motionuq import models
from motionuq.spec.readers import (
    Failed,
    Reader,
    bounds,
    choice,
    describe,
    fmt,
    integer,
    mapping,
    number,
)
from motionuq.spec.roots import N_JOINTS
from motionuq.spec.schema import (
    AUTO_START_ORDER,
    COLLOCATION_RULES,
    DEFAULT_COLLOCATION_RULE,
    DEFAULT_MAX_LOO_ERROR,
    DEFAULT_TOLERANCE,
    DISTRIBUTIONS,
    MIN_LINK_LENGTH,
    NONPHYSICAL_PROBABILITY,
    URDF_KIND,
    Collocation,
    System,
    Truncation,
    UncertainParameter,
    Uncertainty,
)
from motionuq.spec.yaml_source import KeyPath
from motionuq.uq import distributions

UNCERTAINTY_KEYS = (
    "order", "collocation", "parameters", "truncation", "tolerance", "max_loo_error",
)
COLLOCATION_KEYS = ("factor", "rule")
TRUNCATION_KEYS = ("q_norm", "max_interaction")
_POSITIVE = {"normal": ("std",), "beta": ("alpha", "beta"), "gamma": ("shape", "scale")}
"""Distribution parameters that must be > 0."""


def read_uncertainty(r: Reader, path: KeyPath, raw: Any, system: Any, kind: str | None,
                     n_joints: int | None, environment: Any = None) -> Uncertainty | None:
    """``system``: the read System, or FAILED (then supports are not checked); ``kind``:
    the system's kind, whose parameter paths are valid, even when the system is in error
    (None: unknown, paths are not checked); ``n_joints``: the file's number of joints
    (None: unknown, joint indices are not checked); ``environment``: the read Environment
    (None or FAILED: environment paths are checked for their form only)."""
    if raw is None:
        return None
    raw = mapping(r, path, raw, UNCERTAINTY_KEYS, ("parameters",), null_is_empty=False)
    auto = raw.get("order") == "auto"
    if auto:
        order = AUTO_START_ORDER
    else:
        order = r.optional(raw, "order", 5, integer, path, ge=0,
                           what="polynomial order")
    tolerance = None
    if "tolerance" in raw and not auto:
        tolerance = r.attempt(_tolerance_without_auto, (*path, "tolerance"))
    elif auto:
        tolerance = r.optional(raw, "tolerance", DEFAULT_TOLERANCE, number, path, gt=0.0,
                               what="accuracy relative to the spread")
    max_loo = r.optional(raw, "max_loo_error", DEFAULT_MAX_LOO_ERROR, number, path, gt=0.0,
                         what="pooled leave-one-out error")
    collocation = r.optional(raw, "collocation", Collocation(), read_collocation, path)
    truncation = r.optional(raw, "truncation", Truncation(), read_truncation, path)
    parameters = r.attempt(read_parameters, (*path, "parameters"), raw["parameters"], system,
                           kind, n_joints, environment)
    if r.failed(order, tolerance, max_loo, collocation, truncation, parameters):
        raise Failed
    return Uncertainty(order=order, collocation=collocation, parameters=parameters,
                       truncation=truncation, auto_order=auto, tolerance=tolerance,
                       max_loo_error=max_loo)


def _tolerance_without_auto(r: Reader, path: KeyPath) -> None:
    raise r.error(path, "tolerance is the accuracy that order: auto aims for; set "
                        "uncertainty.order: auto, or leave tolerance out")


def read_collocation(r: Reader, path: KeyPath, raw: Any) -> Collocation:
    raw = mapping(r, path, raw, COLLOCATION_KEYS)
    factor = r.optional(raw, "factor", 3.0, number, path, ge=1.0, what="n_cp / n_b")
    rule = r.optional(raw, "rule", DEFAULT_COLLOCATION_RULE, choice, path,
                      tuple(COLLOCATION_RULES))
    if r.failed(factor, rule):
        raise Failed
    return Collocation(factor=factor, rule=rule)


def read_truncation(r: Reader, path: KeyPath, raw: Any) -> Truncation:
    raw = mapping(r, path, raw, TRUNCATION_KEYS)
    q_norm = r.optional(raw, "q_norm", 1.0, number, path, gt=0.0, le=1.0,
                        what="q-norm of the multi-indices")
    max_interaction = None
    if raw.get("max_interaction") is not None:
        max_interaction = r.optional(raw, "max_interaction", None, integer, path, ge=1,
                                     what="non-zero entries per multi-index")
    if r.failed(q_norm, max_interaction):
        raise Failed
    return Truncation(q_norm=q_norm, max_interaction=max_interaction)


def read_parameters(
    r: Reader, path: KeyPath, raw: Any, system: Any, kind: str | None, n_joints: int | None,
    environment: Any = None,
) -> tuple[UncertainParameter, ...]:
    if not isinstance(raw, dict) or not raw:
        raise r.error(path, "expected a mapping of parameter paths to distributions "
                            "(payload_mass: {distribution: uniform, low: 0.5, high: "
                            f"1.5}}), found {describe(raw)}; leave out 'uncertainty' "
                            "for a deterministic problem")
    parameters = [r.attempt(read_parameter, (*path, key), key, value, system, kind,
                            n_joints, environment) for key, value in raw.items()]
    if r.failed(*parameters):
        raise Failed
    return tuple(parameters)


def read_parameter(r: Reader, path: KeyPath, key: str, raw: Any, system: Any,
                   kind: str | None, n_joints: int | None,
                   environment: Any = None) -> UncertainParameter:
    """One parameter: its path (one of ``kind``'s, its joint index below ``n_joints``, or
    an environment path naming an obstacle or plane of ``environment``) and its
    distribution; supports are checked against a read ``system``."""
    if models.is_environment_path(key):
        return read_environment_parameter(r, path, key, raw, kind, environment)
    parsed = None
    if kind is not None:
        try:
            parsed = models.kind(kind).parse_path(key)
        except ValueError as error:
            raise r.error(path, str(error)) from None
    index = None if parsed is None else parsed.index
    if index is not None and n_joints is not None and index >= n_joints:
        raise r.error(path, f"index {index} out of range: the arm has "
                            f"{n_joints} joints (valid 0..{n_joints - 1})", N_JOINTS)
    distribution, params = read_distribution(r, path, raw)
    if not r.failed(system) and parsed is not None:
        check_support(r, path, parsed, distribution, params, system)
    return UncertainParameter(path=key, distribution=distribution, params=params,
                              line=r.doc.line(path))


def read_distribution(r: Reader, path: KeyPath, raw: Any) -> tuple[str, dict[str, float]]:
    """A parameter's distribution name and its parameters (checked)."""
    if not isinstance(raw, dict) or "distribution" not in raw:
        raise r.error(path, "expected a mapping with 'distribution' (one of "
                            f"{', '.join(DISTRIBUTIONS)}) and its parameters, "
                            f"found {describe(raw)}")
    distribution = choice(r, (*path, "distribution"), raw["distribution"],
                          tuple(DISTRIBUTIONS))
    kind = distributions.DISTRIBUTIONS[distribution]
    names = DISTRIBUTIONS[distribution]  # the required ones, then the optional ones
    defaults = dict(kind.defaults)
    mapping(r, path, raw, ("distribution", *names), kind.required)
    params = {name: r.attempt(number, (*path, name), raw[name])
              if name in raw else float(defaults[name]) for name in names}
    if r.failed(*params.values()):
        raise Failed
    check_distribution(r, path, distribution, params)
    return distribution, params


def read_environment_parameter(r: Reader, path: KeyPath, key: str, raw: Any,
                               kind: str | None, environment: Any) -> UncertainParameter:
    """An uncertain obstacle centre, radius or size, or a plane's offset along its normal
    (`motionuq.models.world`): its form, then (with a read ``environment``) that the
    obstacle or plane exists and has the key, then its distribution; a radius or size
    may put at most NONPHYSICAL_PROBABILITY on values <= 0."""
    try:
        parsed = models.parse_environment_path(key)
    except ValueError as error:
        raise r.error(path, str(error)) from None
    if kind is not None and environment is not None and not r.failed(environment):
        check_environment_path(r, path, parsed, kind, environment)
    distribution, params = read_distribution(r, path, raw)
    if parsed.key in ("radius", "size"):
        frozen = distributions.make_distribution(distribution, params).scipy_frozen()
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            outside = float(frozen.cdf(0.0))
        if not outside <= NONPHYSICAL_PROBABILITY:
            shown = ", ".join(f"{k}={fmt(v)}" for k, v in params.items())
            raise r.error(path, f"{distribution}({shown}) puts probability {outside:.3g} on "
                                f"an obstacle {parsed.key} <= 0; at most "
                                f"{NONPHYSICAL_PROBABILITY:g} is allowed")
    return UncertainParameter(path=key, distribution=distribution, params=params,
                              line=r.doc.line(path))


def check_environment_path(r: Reader, path: KeyPath, parsed: Any, kind: str,
                           environment: Any) -> None:
    """The obstacle or plane an environment path names exists and has its key."""
    spatial = kind == URDF_KIND
    if parsed.group == "wall":
        if spatial:
            raise r.error(path, "a urdf robot has half_spaces, not a wall: use "
                                "environment.half_spaces.I.offset")
        if environment.wall is None:
            raise r.error(path, "the problem has no wall (environment.wall)")
        return
    if parsed.group == "half_spaces":
        if not spatial:
            raise r.error(path, "a planar-serial problem has a wall, not half_spaces: use "
                                "environment.wall.offset")
        count = len(environment.half_spaces)
        if parsed.index >= count:
            raise r.error(path, f"no half-space {parsed.index}: the problem has {count} "
                                f"(environment.half_spaces)")
        return
    count = len(environment.obstacles)
    if parsed.index >= count:
        valid = f"valid 0..{count - 1}" if count else "it has none"
        raise r.error(path, f"no obstacle {parsed.index}: the problem has {count} "
                            f"(environment.obstacles; {valid})")
    obstacle = environment.obstacles[parsed.index]
    shape = "box" if hasattr(obstacle, "size") else "sphere" if spatial else "circle"
    if parsed.key == "radius" and shape == "box":
        raise r.error(path, f"obstacle {parsed.index} is a box: it has a size "
                            f"(environment.obstacles.{parsed.index}.size.K), not a radius")
    if parsed.key == "size" and shape != "box":
        raise r.error(path, f"obstacle {parsed.index} is a {shape}: it has a radius, "
                            "not a size")
    dims = 3 if spatial else 2
    if parsed.component is not None and parsed.component >= dims:
        raise r.error(path, f"component {parsed.component} out of range: a {shape}'s "
                            f"{parsed.key} has {dims} (valid 0..{dims - 1})")


def check_distribution(r: Reader, path: KeyPath, distribution: str,
                       params: dict[str, float]) -> None:
    """Positive scales and shapes, low < high on a finite interval."""
    for name in _POSITIVE.get(distribution, ()):
        bounds(r, (*path, name), params[name], gt=0.0, what=f"{distribution} {name}")
    if "low" in params:
        low, high = params["low"], params["high"]
        if not low < high:
            raise r.error((*path, "low"), f"inverted bounds: low {fmt(low)} must be "
                                           f"< high {fmt(high)}")
        if not math.isfinite(high - low):
            raise r.error((*path, "low"), "the interval [low, high] is too wide")


def check_support(
    r: Reader, path: KeyPath, parsed: Any, distribution: str,
    params: dict[str, float], system: System,
) -> None:
    """Refuse a distribution with more than NONPHYSICAL_PROBABILITY outside the physical
    range of its parameter."""
    name = parsed.key
    if parsed.is_link:
        if name == "com" and parsed.index is not None:
            low, high, text = 0.0, system.links[parsed.index].length, "outside [0, length]"
        elif name == "length":
            low, high, text = MIN_LINK_LENGTH, math.inf, f"< {MIN_LINK_LENGTH:g} m"
        else:
            low, high, text = 0.0, math.inf, "<= 0"
    elif name in ("payload_mass", "gravity", "joint_damping"):
        low, high, text = 0.0, math.inf, "< 0"
    else:
        return  # initial angles and velocities may take any value
    frozen = distributions.make_distribution(distribution, params).scipy_frozen()
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        outside = float(frozen.cdf(low)) + float(frozen.sf(high))
    if not math.isfinite(outside):
        raise r.error(path, f"cannot evaluate the {distribution} distribution")
    if outside > NONPHYSICAL_PROBABILITY:
        shown = ", ".join(f"{k}={fmt(v)}" for k, v in params.items())
        raise r.error(
            path,
            f"{distribution}({shown}) puts probability {outside:.3g} on non-physical "
            f"values ({name.replace('_', ' ')} {text}); at most "
            f"{NONPHYSICAL_PROBABILITY:g} is allowed",
        )
