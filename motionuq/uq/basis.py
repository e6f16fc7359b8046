"""Orthonormal polynomial chaos bases (paper eqs. 6, 7, 9).

Univariate families
-------------------
Each family is orthonormal with respect to a *probability* density w(xi) of the
standard variable xi, so that <psi_i, psi_j> = int psi_i psi_j w dxi = delta_ij
(eq. 7 with the normalised basis) and psi_0 == 1:

=============  =================================  ====================================
family         standard variable xi               density w(xi)
=============  =================================  ====================================
``Legendre``   [-1, 1]                            1/2
``Hermite``    R (probabilists')                  exp(-xi^2/2) / sqrt(2 pi)
``Jacobi``     [-1, 1]                            prop. to (1 - xi)^a (1 + xi)^b
``Laguerre``   [0, inf) (generalized)             prop. to xi^a exp(-xi)
=============  =================================  ====================================

Values are computed by the three-term recurrence of the orthonormal polynomials,

    sqrt(b_{k+1}) psi_{k+1}(xi) = (xi - a_k) psi_k(xi) - sqrt(b_k) psi_{k-1}(xi),

with the monic recurrence coefficients (a_k, b_k) of the family in closed form.
The recurrence is stable forwards for these classical weights and needs no
factorials, so it stays finite where explicit normalisations overflow (e.g. a
Laguerre family with a = 399). Gauss rules come from ``scipy.special.roots_*``.

Multi-indices and the multivariate basis
----------------------------------------
A multi-index alpha (n_p,) names the product Psi_alpha(xi) = prod_i psi_{alpha_i}(xi_i)
(eq. 9). Index sets are arrays (n_b, n_p) in *graded* order: total degree 0 first,
then every index of total degree 1, and so on; within one total degree the indices are
in descending lexicographic order (for n_p = 2, degree 2: (2,0), (1,1), (0,2)). So
row 0 is always the constant Psi_0 == 1 and rows 1..n_p are the linear terms
xi_1, ..., xi_{n_p} (each times its normalising constant).
"""

from __future__ import annotations

import itertools
import math
from abc import ABC, abstractmethod
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import special, stats

if TYPE_CHECKING:
    from motionuq.uq.distributions import JointDistribution

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = [
    "Hermite",
    "Jacobi",
    "Laguerre",
    "Legendre",
    "OrthonormalBasis",
    "OrthonormalFamily",
    "hyperbolic_indices",
    "total_degree_indices",
]


class OrthonormalFamily(ABC):
    """A univariate family of polynomials orthonormal w.r.t. a probability density."""

    name: ClassVar[str]

    @property
    @abstractmethod
    def support(self) -> tuple[float, float]:
        """Support (lo, hi) of the standard variable; may be +-inf."""

    @abstractmethod
    def recurrence(self, n: int) -> tuple[FloatArray, FloatArray]:
        """Monic recurrence coefficients (a_k, b_k), k = 0..n-1, shapes (n,), b_0 = 1."""

    @abstractmethod
    def standard_distribution(self) -> Any:
        """The density w(xi) as a frozen ``scipy.stats`` distribution."""

    @abstractmethod
    def _scipy_gauss(self, n: int) -> tuple[FloatArray, FloatArray]:
        """Gauss nodes and (unnormalised) weights from ``scipy.special``."""

    @property
    def is_bounded(self) -> bool:
        """True when both ends of the support are finite."""
        lo, hi = self.support
        return bool(np.isfinite(lo) and np.isfinite(hi))

    def evaluate(self, xi: ArrayLike, degree: int) -> NDArray[Any]:
        """Values psi_k(xi), shape (N, degree + 1), of xi with shape (N,), k = 0..degree.

        Works for real and complex xi (the recurrence is polynomial arithmetic).
        """
        x = np.asarray(xi)
        if x.ndim != 1:
            raise ValueError(f"xi must have shape (N,), got {x.shape}")
        if degree < 0:
            raise ValueError(f"degree must be >= 0, got {degree}")
        a, b = self.recurrence(degree + 1)
        sqrt_b = np.sqrt(b)
        values = np.empty((x.shape[0], degree + 1), dtype=np.result_type(x, np.float64))
        values[:, 0] = 1.0
        if degree >= 1:
            values[:, 1] = (x - a[0]) / sqrt_b[1]
        for k in range(1, degree):
            values[:, k + 1] = (
                (x - a[k]) * values[:, k] - sqrt_b[k] * values[:, k - 1]
            ) / sqrt_b[k + 1]
        return values

    def gauss(self, n: int) -> tuple[FloatArray, FloatArray]:
        """n-point Gauss rule: nodes (n,) ascending, weights (n,) summing to 1.

        Exact for polynomials of degree <= 2n - 1 against w(xi).
        """
        if n < 1:
            raise ValueError(f"a Gauss rule needs n >= 1 points, got {n}")
        nodes, weights = self._scipy_gauss(n)
        nodes = np.asarray(nodes, dtype=np.float64)
        weights = np.asarray(weights, dtype=np.float64)
        if not np.all(np.isfinite(weights)) or weights.sum() == 0.0 or not np.isfinite(
            weights.sum()
        ):
            # scipy's weights carry Gamma(n + a + 1) and overflow for large a (gamma
            # shapes of a few hundred). The Christoffel numbers of a probability
            # measure, 1 / sum_k psi_k(x_j)^2, give the same weights from the
            # orthonormal recurrence without any factorial.
            psi = self.evaluate(nodes, n - 1)
            weights = 1.0 / np.sum(psi**2, axis=1)
        order = np.argsort(nodes)
        return nodes[order], weights[order] / weights.sum()


@dataclass(frozen=True)
class Legendre(OrthonormalFamily):
    """Legendre polynomials, orthonormal for the uniform density 1/2 on [-1, 1]."""

    name: ClassVar[str] = "legendre"

    @property
    def support(self) -> tuple[float, float]:
        return (-1.0, 1.0)

    def recurrence(self, n: int) -> tuple[FloatArray, FloatArray]:
        k = np.arange(n, dtype=np.float64)
        b = k**2 / (4.0 * k**2 - 1.0)
        b[0] = 1.0
        return np.zeros(n), b

    def standard_distribution(self) -> Any:
        return stats.uniform(loc=-1.0, scale=2.0)

    def _scipy_gauss(self, n: int) -> tuple[FloatArray, FloatArray]:
        return special.roots_legendre(n)


@dataclass(frozen=True)
class Hermite(OrthonormalFamily):
    """Probabilists' Hermite polynomials, orthonormal for xi ~ N(0, 1)."""

    name: ClassVar[str] = "hermite"

    @property
    def support(self) -> tuple[float, float]:
        return (-math.inf, math.inf)

    def recurrence(self, n: int) -> tuple[FloatArray, FloatArray]:
        b = np.arange(n, dtype=np.float64)
        b[0] = 1.0
        return np.zeros(n), b

    def standard_distribution(self) -> Any:
        return stats.norm()

    def _scipy_gauss(self, n: int) -> tuple[FloatArray, FloatArray]:
        return special.roots_hermitenorm(n)


@dataclass(frozen=True)
class Jacobi(OrthonormalFamily):
    """Jacobi polynomials on [-1, 1], orthonormal for the density prop. to (1-xi)^a (1+xi)^b.

    ``a`` and ``b`` follow ``scipy.special.roots_jacobi(n, alpha=a, beta=b)``; both > -1.
    """

    a: float
    b: float
    name: ClassVar[str] = "jacobi"

    def __post_init__(self) -> None:
        if not (self.a > -1.0 and self.b > -1.0):
            raise ValueError(f"Jacobi parameters must be > -1, got a={self.a}, b={self.b}")

    @property
    def support(self) -> tuple[float, float]:
        return (-1.0, 1.0)

    def recurrence(self, n: int) -> tuple[FloatArray, FloatArray]:
        # Monic Jacobi coefficients (Gautschi, Orthogonal Polynomials, Table 1.1);
        # k = 0 and k = 1 are written apart where the general formula is 0/0.
        a, b = float(self.a), float(self.b)
        k = np.arange(n, dtype=np.float64)
        s = 2.0 * k + a + b
        alpha = np.empty(n)
        beta = np.empty(n)
        with np.errstate(divide="ignore", invalid="ignore"):
            alpha[:] = (b**2 - a**2) / (s * (s + 2.0))
            beta[:] = 4.0 * k * (k + a) * (k + b) * (k + a + b) / (s**2 * (s + 1.0) * (s - 1.0))
        if n > 0:
            alpha[0] = (b - a) / (a + b + 2.0)
            beta[0] = 1.0
        if n > 1:
            beta[1] = 4.0 * (1.0 + a) * (1.0 + b) / ((2.0 + a + b) ** 2 * (3.0 + a + b))
        return alpha, beta

    def standard_distribution(self) -> Any:
        # (1 + xi)/2 ~ Beta(b + 1, a + 1): the (1 + xi) exponent drives the lower end.
        return stats.beta(self.b + 1.0, self.a + 1.0, loc=-1.0, scale=2.0)

    def _scipy_gauss(self, n: int) -> tuple[FloatArray, FloatArray]:
        return special.roots_jacobi(n, self.a, self.b)


@dataclass(frozen=True)
class Laguerre(OrthonormalFamily):
    """Generalized Laguerre polynomials on [0, inf), orthonormal for xi ~ Gamma(a + 1, 1)."""

    a: float
    name: ClassVar[str] = "laguerre"

    def __post_init__(self) -> None:
        if not self.a > -1.0:
            raise ValueError(f"Laguerre parameter must be > -1, got a={self.a}")

    @property
    def support(self) -> tuple[float, float]:
        return (0.0, math.inf)

    def recurrence(self, n: int) -> tuple[FloatArray, FloatArray]:
        k = np.arange(n, dtype=np.float64)
        beta = k * (k + self.a)
        if n > 0:
            beta[0] = 1.0
        return 2.0 * k + self.a + 1.0, beta

    def standard_distribution(self) -> Any:
        return stats.gamma(self.a + 1.0)

    def _scipy_gauss(self, n: int) -> tuple[FloatArray, FloatArray]:
        with np.errstate(over="ignore", invalid="ignore"):
            return special.roots_genlaguerre(n, self.a)


# --------------------------------------------------------------------------- indices


def _compositions(total: int, n_parts: int) -> Iterator[tuple[int, ...]]:
    """Every alpha (n_parts,) >= 0 with sum == total, in descending lexicographic order."""
    if n_parts == 0:
        if total == 0:
            yield ()
        return
    if n_parts == 1:
        yield (total,)
        return
    for first in range(total, -1, -1):
        for rest in _compositions(total - first, n_parts - 1):
            yield (first, *rest)


def _check_counts(n_p: int, order: int) -> None:
    if n_p < 0:
        raise ValueError(f"n_p must be >= 0, got {n_p}")
    if order < 0:
        raise ValueError(f"order must be >= 0, got {order}")


def total_degree_indices(n_p: int, order: int) -> IntArray:
    """Total-degree set {alpha : sum(alpha) <= order}, shape (n_b, n_p), graded order.

    n_b = (n_p + order)! / (n_p! order!) (paper, below eq. 9).
    """
    _check_counts(n_p, order)
    rows = [alpha for d in range(order + 1) for alpha in _compositions(d, n_p)]
    return np.array(rows, dtype=np.int64).reshape(len(rows), n_p)


def hyperbolic_indices(
    n_p: int, order: int, q_norm: float, max_interaction: int | None = None
) -> IntArray:
    """Hyperbolic set {alpha : ||alpha||_q <= order, at most max_interaction nonzero}, graded.

    ||alpha||_q = (sum_i alpha_i^q)^(1/q); q_norm in (0, 1] gives a subset of the total-degree
    set (q_norm = 1 and no interaction limit is the total-degree set). q_norm > 1 is allowed
    and grows the set towards the full tensor set.
    """
    _check_counts(n_p, order)
    if not q_norm > 0.0:
        raise ValueError(f"q_norm must be > 0, got {q_norm}")
    if max_interaction is not None and max_interaction < 0:
        raise ValueError(f"max_interaction must be >= 0 or None, got {max_interaction}")
    # Every alpha with ||alpha||_q <= order has max(alpha) <= order; for q <= 1 it also has
    # sum(alpha) <= order, so the total-degree set is a big enough candidate set; for
    # q > 1 the candidates are the tensor set {max(alpha) <= order}, sorted graded.
    if q_norm <= 1.0:
        candidates = [tuple(int(v) for v in a) for a in total_degree_indices(n_p, order)]
    else:
        candidates = sorted(
            itertools.product(range(order + 1), repeat=n_p),
            key=lambda a: (sum(a), tuple(-v for v in a)),
        )
    rows = []
    for alpha in candidates:
        a = np.asarray(alpha, dtype=np.float64)
        norm_q = float(np.sum(a**q_norm) ** (1.0 / q_norm)) if a.any() else 0.0
        n_active = int(np.count_nonzero(a))
        if norm_q > order * (1.0 + 1e-12):
            continue
        if max_interaction is not None and n_active > max_interaction:
            continue
        rows.append(alpha)
    return np.array(rows, dtype=np.int64).reshape(len(rows), n_p)


# --------------------------------------------------------------------------- basis


class OrthonormalBasis:
    """Multivariate basis Psi_j(xi) = prod_i psi_{alpha_ji}(xi_i) (eq. 9), j = 0..n_b-1.

    ``multi_indices`` (n_b, n_p) must start with the zero index (so Psi_0 == 1, and the
    mean is the coefficient c_0) and hold no duplicates.
    """

    def __init__(
        self, distribution: JointDistribution, multi_indices: ArrayLike | Sequence[Sequence[int]]
    ) -> None:
        alpha = np.asarray(multi_indices)
        if alpha.ndim != 2 or alpha.shape[1] != distribution.n_p:
            raise ValueError(
                f"multi_indices must have shape (n_b, n_p={distribution.n_p}), got {alpha.shape}"
            )
        if alpha.shape[0] == 0:
            raise ValueError("multi_indices is empty")
        if not np.issubdtype(alpha.dtype, np.integer):
            if not np.all(alpha == np.round(alpha)):
                raise ValueError("multi_indices must be integers")
        alpha = alpha.astype(np.int64)
        if np.any(alpha < 0):
            raise ValueError("multi_indices must be >= 0")
        if np.any(alpha[0] != 0):
            raise ValueError("multi_indices[0] must be the zero index (Psi_0 == 1)")
        if np.unique(alpha, axis=0).shape[0] != alpha.shape[0]:
            raise ValueError("multi_indices holds duplicate rows")
        alpha.setflags(write=False)
        self._distribution = distribution
        self._alpha = alpha
        self._families = tuple(d.family for d in distribution.marginals)

    @classmethod
    def total_degree(cls, distribution: JointDistribution, order: int) -> OrthonormalBasis:
        """Basis of the total-degree set of ``order`` (the paper's minimal basis)."""
        return cls(distribution, total_degree_indices(distribution.n_p, order))

    @property
    def distribution(self) -> JointDistribution:
        """The joint distribution whose standard variables the basis is orthonormal for."""
        return self._distribution

    @property
    def multi_indices(self) -> IntArray:
        """Multi-indices, shape (n_b, n_p), read-only."""
        return self._alpha

    @property
    def families(self) -> tuple[OrthonormalFamily, ...]:
        """Univariate family of each standard variable, length n_p."""
        return self._families

    @property
    def n_b(self) -> int:
        """Number of basis terms."""
        return int(self._alpha.shape[0])

    @property
    def n_p(self) -> int:
        """Number of uncertain parameters."""
        return int(self._alpha.shape[1])

    @property
    def order(self) -> int:
        """Largest total degree in the basis."""
        return int(self._alpha.sum(axis=1).max())

    def evaluate(self, xi: ArrayLike) -> NDArray[Any]:
        """Basis matrix Psi_j(xi_k), shape (N, n_b), of standard points xi (N, n_p)."""
        x = np.asarray(xi)
        if x.ndim != 2 or x.shape[1] != self.n_p:
            raise ValueError(f"xi must have shape (N, n_p={self.n_p}), got {x.shape}")
        psi = np.ones((x.shape[0], self.n_b), dtype=np.result_type(x, np.float64))
        for i, family in enumerate(self._families):
            degrees = self._alpha[:, i]
            top = int(degrees.max())
            if top == 0:
                continue
            psi *= family.evaluate(x[:, i], top)[:, degrees]
        return psi

    def __repr__(self) -> str:
        return f"OrthonormalBasis(n_p={self.n_p}, n_b={self.n_b}, order={self.order})"
