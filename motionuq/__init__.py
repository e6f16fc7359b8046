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

The calls are loaded on first use (`import motionuq` imports neither numpy nor the
solver); errors are the exception tree of `motionuq.errors`, also exported here.
"""

import os

# motionuq's arrays are tiny (a few samples x joints): BLAS threads only add overhead and
# contend with joblib workers. Respect a value the user set; takes effect only if numpy
# is not imported yet.
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

from motionuq.errors import (  # noqa: E402  (after the BLAS settings; imports nothing)
    BrokenRunError,
    MotionUQError,
    ResultFileError,
    SimulationError,
    SpecError,
)
from motionuq.version import RESULT_FORMAT_VERSION, __version__  # noqa: E402

_API = (
    "Certification",
    "ObjectiveTerms",
    "ParetoSweep",
    "Plan",
    "Problem",
    "Result",
    "Statistics",
    "certify",
    "load_problem",
    "load_result",
    "pareto_sweep",
    "simulate",
    "solve",
)
"""The names `motionuq.api` defines, read from it on first access (module __getattr__)."""

__all__ = [
    "RESULT_FORMAT_VERSION",
    "BrokenRunError",
    "MotionUQError",
    "ResultFileError",
    "SimulationError",
    "SpecError",
    "__version__",
    *_API,
]


def __getattr__(name: str) -> object:
    if name in _API:
        from motionuq import api

        return getattr(api, name)
    raise AttributeError(f"module 'motionuq' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))
