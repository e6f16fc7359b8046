"""motionuq: motion planning of uncertain fully-actuated planar manipulators.

Torques are B-splines (paper eq. 3); uncertain parameters are expanded in generalized
polynomial chaos (eqs. 6-9) and propagated by least-squares collocation (eqs. 11-16);
an SQP minimises effort and/or terminal variance under statistical constraints (17)-(24).
"""

__version__ = "0.1.0"
RESULT_FORMAT_VERSION = 1

__all__ = ["RESULT_FORMAT_VERSION", "__version__"]
