"""motionuq: motion planning of uncertain fully-actuated planar manipulators.

Torques are B-splines (paper eq. 3); uncertain parameters are expanded in generalized
polynomial chaos (eqs. 6-9) and propagated by least-squares collocation (eqs. 11-16);
an SQP minimises effort and/or terminal variance under statistical constraints (17)-(24).
"""

import os

# motionuq's arrays are tiny (a few samples x joints): BLAS threads only add overhead and
# contend with joblib workers. Respect a value the user set; takes effect only if numpy
# is not imported yet.
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

__version__ = "0.1.0"
RESULT_FORMAT_VERSION = 1

__all__ = ["RESULT_FORMAT_VERSION", "__version__"]
