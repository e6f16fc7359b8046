"""Dump a resolved problem as YAML text that loads back to an equal one.

Every default is filled in; floats are written exactly (their repr; infinities as
``.inf``), so ``load_problem_text(dump_problem(p)) == p``. A comment header names the
source file and the overrides applied.
"""

from __future__ import annotations

from typing import Any

import yaml

from motionuq.spec.schema import Problem
from motionuq.spec.sections.constraints import CONSTRAINTS_KEYS
from motionuq.spec.sections.numerics import NUMERICS_KEYS
from motionuq.spec.sections.objective import OBJECTIVE_KEYS
from motionuq.spec.sections.solver import SOLVER_KEYS

# libyaml's emitter when PyYAML has it (several times faster); the representer, and so the
# exact float text, is the same Python code in both.
_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def problem_to_data(problem: Problem) -> dict[str, Any]:
    """The resolved problem as plain data (the layout of a problem file, defaults filled)."""
    system = problem.system
    task = problem.task
    controls = problem.controls
    environment = problem.environment
    data: dict[str, Any] = {
        "name": problem.name,
        "system": {
            "kind": system.kind,
            "gravity": system.gravity,
            "links": [
                {"length": link.length, "mass": link.mass, "com": link.com,
                 "inertia": link.inertia}
                for link in system.links
            ],
            "payload_mass": system.payload_mass,
            "joint_damping": list(system.joint_damping),
        },
    }
    if problem.formulation != "forward":  # the default: absent, so old dumps stay the same
        data["formulation"] = problem.formulation
    if problem.uncertainty is not None:
        uncertainty = problem.uncertainty
        data["uncertainty"] = {
            "order": "auto" if uncertainty.auto_order else uncertainty.order,
            **({"tolerance": uncertainty.tolerance} if uncertainty.auto_order else {}),
            "max_loo_error": uncertainty.max_loo_error,
            "collocation": {"factor": uncertainty.collocation.factor,
                            "rule": uncertainty.collocation.rule},
            "parameters": {
                parameter.path: {"distribution": parameter.distribution, **parameter.params}
                for parameter in uncertainty.parameters
            },
            "truncation": {"q_norm": uncertainty.truncation.q_norm,
                           "max_interaction": uncertainty.truncation.max_interaction},
        }
    data["task"] = {
        "duration": task.duration, "q0": list(task.q0), "qd0": list(task.qd0),
        "qf": list(task.qf), "qdf": list(task.qdf), "time_points": task.time_points,
    }
    data["controls"] = {
        "degree": controls.degree,
        "control_points": controls.control_points,
        "torque_limits": [list(pair) for pair in controls.torque_limits],
        "initial": None if controls.initial is None else [list(r) for r in controls.initial],
    }
    wall = environment.wall
    data["environment"] = {
        "wall": None if wall is None else {"point": list(wall.point),
                                           "normal": list(wall.normal)},
        "obstacles": [{"shape": "circle", "center": list(c.center), "radius": c.radius}
                      for c in environment.obstacles],
    }
    data["objective"] = {key: getattr(problem.objective, key) for key in OBJECTIVE_KEYS}
    data["constraints"] = {key: getattr(problem.constraints, key) for key in CONSTRAINTS_KEYS}
    data["solver"] = {key: getattr(problem.solver, key) for key in SOLVER_KEYS}
    data["numerics"] = {key: getattr(problem.numerics, key) for key in NUMERICS_KEYS}
    return data


def dump_problem(problem: Problem) -> str:
    """The resolved problem as YAML text, every default filled in and floats exact (repr), so
    that ``load_problem_text(dump_problem(p)) == p``."""
    header = ["# motionuq resolved problem"]
    if problem.source:
        header.append(f"# source: {problem.source}")
    for override in problem.overrides:
        header.append(f"# override: {override}")
    body = yaml.dump(problem_to_data(problem), Dumper=_DUMPER, sort_keys=False,
                     default_flow_style=None, allow_unicode=True, width=100)
    return "\n".join(header) + "\n" + body
