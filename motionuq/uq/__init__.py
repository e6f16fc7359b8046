"""Uncertainty quantification by generalized polynomial chaos (paper eqs. 6-16).

Knows nothing of arms: it propagates any batched function of the standard variables
xi (n_p,). Distributions map xi to physical parameters (``distributions``); each
marginal's Askey family gives an orthonormal basis (``basis``); collocation rules pick
the points (``collocation``); ``LSCMFit`` turns samples at the points into coefficients
(``lscm``), from which the mean, variance, std and Sobol' indices (``sobol``) follow.
"""

from motionuq.uq.basis import (
    Hermite,
    Jacobi,
    Laguerre,
    Legendre,
    OrthonormalBasis,
    OrthonormalFamily,
    hyperbolic_indices,
    total_degree_indices,
)
from motionuq.uq.collocation import COLLOCATION_RULES, collocation_nodes, condition_number
from motionuq.uq.distributions import (
    DISTRIBUTIONS,
    Distribution,
    JointDistribution,
    make_distribution,
)
from motionuq.uq.lscm import LSCMFit, mean, std, surrogate, variance
from motionuq.uq.quadrature import tensor_gauss
from motionuq.uq.sobol import sobol_indices

__all__ = [
    "COLLOCATION_RULES",
    "DISTRIBUTIONS",
    "Distribution",
    "Hermite",
    "Jacobi",
    "JointDistribution",
    "LSCMFit",
    "Laguerre",
    "Legendre",
    "OrthonormalBasis",
    "OrthonormalFamily",
    "collocation_nodes",
    "condition_number",
    "hyperbolic_indices",
    "make_distribution",
    "mean",
    "sobol_indices",
    "std",
    "surrogate",
    "tensor_gauss",
    "total_degree_indices",
    "variance",
]
