"""motionuq: motion planning of fully-actuated serial manipulators with uncertain parameters.

Planar arms and spatial robots from a URDF (on Pinocchio): torque or joint-path plans,
open loop or tracked by PD feedback. Torques or paths are B-splines (paper eq. 3);
uncertain parameters are expanded in generalized polynomial chaos (eqs. 6-9) and
propagated by least-squares collocation (eqs. 11-16); an SQP minimises effort, terminal
variance or power under statistical constraints (17)-(24), and a plan is certified on the
true dynamics.

The Python API (docs/python-api.md), the same code the `motionuq` command runs:

    import motionuq as mq
    problem = mq.load_problem("configs/paper/uncertain-effort.yaml")
    result = mq.solve(problem)                   # an mq.Result; result.save("out.h5")
    certification = mq.certify(result, samples=200)

Every name is loaded on first use (`import motionuq` imports no submodule, numpy or
the solver); errors are the exception tree of `motionuq.errors`, also exported here.
"""

import os

# motionuq's arrays are tiny (a few samples x joints): BLAS threads only add overhead and
# contend with joblib workers. Respect a value the user set; takes effect only if numpy
# is not imported yet.
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

_LAZY = {
    "RESULT_FORMAT_VERSION": "motionuq.version",
    "__version__": "motionuq.version",
    **dict.fromkeys(
        ("BrokenRunError", "MotionUQError", "ResultFileError", "SimulationError", "SpecError"),
        "motionuq.errors",
    ),
    **dict.fromkeys(
        (
            "Certification",
            "Constraints",
            "MonteCarlo",
            "ObjectiveTerms",
            "ParetoSweep",
            "Plan",
            "Problem",
            "Result",
            "Statistics",
            "Timing",
            "certify",
            "load_problem",
            "load_result",
            "pareto_sweep",
            "simulate",
            "solve",
        ),
        "motionuq.api",
    ),
}
"""Every public name and the module it is read from on first access (module __getattr__;
the modules are imported then, not by `import motionuq`)."""

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> object:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'motionuq' has no attribute {name!r}")
    # Plain import statements (not importlib), so that import-linter sees the root reach
    # up to the API (docs/architecture.md, "The layers, checked").
    if module == "motionuq.api":
        from motionuq import api as source
    elif module == "motionuq.errors":
        from motionuq import errors as source
    else:
        from motionuq import version as source
    value = getattr(source, name)
    globals()[name] = value  # the next access is a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
