"""Dump a resolved problem as YAML text that loads back to an equal one.

Every default is filled in; floats are written exactly (their repr; infinities as
``.inf``), so ``load_problem_text(dump_problem(p)) == p``. A comment header names the
source file and the overrides applied. A ``task.target`` is written with the joint angles
it resolved to (``target.qf``): the dump reloads to the same qf, checked against the target
rather than searched again, so that a re-run plans from exactly the same end pose.
"""

from __future__ import annotations

from typing import Any

import yaml

from motionuq.spec.schema import Box, Environment, Problem, Task, UrdfSystem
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
    data: dict[str, Any] = {"name": problem.name}
    if isinstance(system, UrdfSystem):
        data["system"] = _urdf_system_data(system)
    else:
        data["system"] = {
            "kind": system.kind,
            "gravity": system.gravity,
            "links": [
                {"length": link.length, "mass": link.mass, "com": link.com,
                 "inertia": link.inertia}
                for link in system.links
            ],
            "payload_mass": system.payload_mass,
            "joint_damping": list(system.joint_damping),
        }
    if problem.formulation != "forward":  # the default: absent, so old dumps stay the same
        data["formulation"] = problem.formulation
    if problem.controller is not None:
        controller = problem.controller
        data["controller"] = {"kind": controller.kind, "kp": list(controller.kp),
                              "kd": list(controller.kd)}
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
        **_final_pose_data(task),
        "qdf": list(task.qdf), "time_points": task.time_points,
    }
    data["controls"] = {
        "degree": controls.degree,
        "control_points": controls.control_points,
        "torque_limits": [list(pair) for pair in controls.torque_limits],
        "initial": None if controls.initial is None else [list(r) for r in controls.initial],
    }
    if isinstance(system, UrdfSystem):
        data["environment"] = _spatial_environment_data(environment)
    else:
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


def _final_pose_data(task: Task) -> dict[str, Any]:
    """``qf``, or a target with the joint angles it resolved to (``target.qf``): reloaded,
    they are checked against the target, not searched again."""
    target = task.target
    if target is None:
        return {"qf": list(task.qf)}
    return {"target": {
        "position": list(target.position),
        "orientation": None if target.orientation is None else list(target.orientation),
        "frame": target.frame, "qf": list(task.qf),
    }}


def _urdf_system_data(system: UrdfSystem) -> dict[str, Any]:
    """A URDF robot's section: the robot's name or its file, and every value filled in,
    the collision spheres in full (also when derived from the URDF). The limits and link
    masses come from the URDF and are not written."""
    payload = system.payload
    return {
        "kind": system.kind,
        **({"robot": system.robot} if system.robot is not None else {"urdf": system.urdf}),
        "joints": list(system.joints),
        "locked": dict(system.locked),
        "end_effector": {"frame": system.end_effector.frame,
                         "offset": list(system.end_effector.offset)},
        "gravity": list(system.gravity),
        "payload": {
            "mass": payload.mass, "com": list(payload.com), "frame": payload.frame,
            "inertia": None if payload.inertia is None else [list(r) for r in payload.inertia],
        },
        "joint_damping": list(system.joint_damping),
        "collision": [{"frame": s.frame, "center": list(s.center), "radius": s.radius}
                      for s in system.collision],
    }


def _spatial_environment_data(environment: Environment) -> dict[str, Any]:
    """A spatial problem's environment: half-spaces, then spheres and boxes in file order."""
    obstacles: list[dict[str, Any]] = []
    for obstacle in environment.obstacles:
        if isinstance(obstacle, Box):
            obstacles.append({"shape": "box", "center": list(obstacle.center),
                              "size": list(obstacle.size), "rpy": list(obstacle.rpy)})
        else:
            obstacles.append({"shape": "sphere", "center": list(obstacle.center),
                              "radius": obstacle.radius})
    return {
        "half_spaces": [{"point": list(h.point), "normal": list(h.normal)}
                        for h in environment.half_spaces],
        "obstacles": obstacles,
    }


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
