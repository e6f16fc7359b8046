"""Input distributions and their standard variables (paper eq. 6).

Every uncertain parameter theta is an affine image of a standard variable xi whose
density is the weight of an Askey-scheme family (see ``basis``):

=======  ======================  =================================  =======================
name     params                  theta(xi)                          family of xi
=======  ======================  =================================  =======================
uniform  low, high               (low+high)/2 + (high-low)/2 * xi   Legendre
normal   mean, std               mean + std * xi                    Hermite
beta     alpha, beta, low, high  (low+high)/2 + (high-low)/2 * xi   Jacobi(beta-1, alpha-1)
gamma    shape, scale, loc = 0   loc + scale * xi                   Laguerre(shape-1)
=======  ======================  =================================  =======================

For beta, xi = -1 maps to ``low``, and theta ~ scipy.stats.beta(alpha, beta, loc=low,
scale=high-low); for gamma, xi ~ Gamma(shape, 1). Independent parameters form a
``JointDistribution`` whose standard variables xi (n_p,) feed the multivariate basis.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats

from motionuq.uq.basis import Hermite, Jacobi, Laguerre, Legendre, OrthonormalFamily

FloatArray = NDArray[np.float64]

__all__ = ["DISTRIBUTIONS", "Distribution", "JointDistribution", "make_distribution"]


@dataclass(frozen=True)
class _Kind:
    """One row of the distribution table."""

    required: tuple[str, ...]
    defaults: tuple[tuple[str, float], ...]
    family: Callable[[Mapping[str, float]], OrthonormalFamily]
    affine: Callable[[Mapping[str, float]], tuple[float, float]]  # (shift, scale)
    frozen: Callable[[Mapping[str, float]], Any]
    check: Callable[[Mapping[str, float]], str | None]


def _check_uniform(p: Mapping[str, float]) -> str | None:
    return None if p["low"] < p["high"] else "needs low < high"


def _check_normal(p: Mapping[str, float]) -> str | None:
    return None if p["std"] > 0.0 else "needs std > 0"


def _check_beta(p: Mapping[str, float]) -> str | None:
    if not (p["alpha"] > 0.0 and p["beta"] > 0.0):
        return "needs alpha > 0 and beta > 0"
    return None if p["low"] < p["high"] else "needs low < high"


def _check_gamma(p: Mapping[str, float]) -> str | None:
    return None if p["shape"] > 0.0 and p["scale"] > 0.0 else "needs shape > 0 and scale > 0"


DISTRIBUTIONS: Mapping[str, _Kind] = {
    "uniform": _Kind(
        required=("low", "high"),
        defaults=(),
        family=lambda p: Legendre(),
        affine=lambda p: (0.5 * (p["low"] + p["high"]), 0.5 * (p["high"] - p["low"])),
        frozen=lambda p: stats.uniform(loc=p["low"], scale=p["high"] - p["low"]),
        check=_check_uniform,
    ),
    "normal": _Kind(
        required=("mean", "std"),
        defaults=(),
        family=lambda p: Hermite(),
        affine=lambda p: (p["mean"], p["std"]),
        frozen=lambda p: stats.norm(loc=p["mean"], scale=p["std"]),
        check=_check_normal,
    ),
    "beta": _Kind(
        required=("alpha", "beta", "low", "high"),
        defaults=(),
        family=lambda p: Jacobi(a=p["beta"] - 1.0, b=p["alpha"] - 1.0),
        affine=lambda p: (0.5 * (p["low"] + p["high"]), 0.5 * (p["high"] - p["low"])),
        frozen=lambda p: stats.beta(
            p["alpha"], p["beta"], loc=p["low"], scale=p["high"] - p["low"]
        ),
        check=_check_beta,
    ),
    "gamma": _Kind(
        required=("shape", "scale"),
        defaults=(("loc", 0.0),),
        family=lambda p: Laguerre(a=p["shape"] - 1.0),
        affine=lambda p: (p["loc"], p["scale"]),
        frozen=lambda p: stats.gamma(p["shape"], loc=p["loc"], scale=p["scale"]),
        check=_check_gamma,
    ),
}
"""Distribution name -> parameters, Askey family, affine map and scipy equivalent."""


def _kind(name: str) -> _Kind:
    try:
        return DISTRIBUTIONS[name]
    except KeyError:
        valid = ", ".join(sorted(DISTRIBUTIONS))
        raise ValueError(f"unknown distribution {name!r}; valid names: {valid}") from None


def make_distribution(name: str, params: Mapping[str, float]) -> Distribution:
    """Validated distribution ``name`` with ``params`` (see the module table).

    Raises ValueError naming an unknown distribution (with the valid names), a missing or
    unknown parameter, a non-finite value or an invalid range.
    """
    kind = _kind(name)
    allowed = kind.required + tuple(k for k, _ in kind.defaults)
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise ValueError(
            f"{name}: unknown parameter(s) {', '.join(unknown)}; valid: {', '.join(allowed)}"
        )
    missing = [k for k in kind.required if k not in params]
    if missing:
        raise ValueError(f"{name}: missing parameter(s) {', '.join(missing)}")
    values = dict(kind.defaults)
    values.update({k: params[k] for k in kind.required})
    values.update({k: params[k] for k, _ in kind.defaults if k in params})
    return Distribution(name, tuple((k, float(values[k])) for k in allowed))


@dataclass(frozen=True)
class Distribution:
    """One uncertain parameter: ``name`` and ``params`` in the canonical order of the table.

    Build it with ``make_distribution``; the standard variable xi and its orthonormal
    family are described in the module docstring.
    """

    name: str
    params: tuple[tuple[str, float], ...]

    def __post_init__(self) -> None:
        kind = _kind(self.name)
        keys = tuple(k for k, _ in self.params)
        expected = kind.required + tuple(k for k, _ in kind.defaults)
        if keys != expected:
            raise ValueError(
                f"{self.name}: params must be {expected} in this order, got {keys}; "
                "use make_distribution"
            )
        bad = [k for k, v in self.params if not math.isfinite(v)]
        if bad:
            raise ValueError(f"{self.name}: parameter(s) {', '.join(bad)} must be finite")
        problem = kind.check(self.param_dict)
        if problem:
            raise ValueError(f"{self.name}: {problem}, got {self.param_dict}")

    @property
    def param_dict(self) -> dict[str, float]:
        """Parameters as a dict."""
        return dict(self.params)

    @property
    def _kind(self) -> _Kind:
        return DISTRIBUTIONS[self.name]

    @property
    def family(self) -> OrthonormalFamily:
        """Orthonormal polynomial family of the standard variable xi."""
        return self._kind.family(self.param_dict)

    @property
    def _shift_scale(self) -> tuple[float, float]:
        return self._kind.affine(self.param_dict)

    def to_physical(self, xi: ArrayLike) -> NDArray[Any]:
        """theta = shift + scale * xi, same shape as xi (complex-step safe)."""
        shift, scale = self._shift_scale
        return shift + scale * np.asarray(xi)

    def to_standard(self, theta: ArrayLike) -> NDArray[Any]:
        """xi = (theta - shift) / scale, same shape as theta."""
        shift, scale = self._shift_scale
        return (np.asarray(theta) - shift) / scale

    def scipy_frozen(self) -> Any:
        """The distribution of theta (physical units) as a frozen ``scipy.stats`` object."""
        return self._kind.frozen(self.param_dict)

    def standard_scipy(self) -> Any:
        """The distribution of xi as a frozen ``scipy.stats`` object."""
        return self.family.standard_distribution()

    @property
    def mean(self) -> float:
        """Mean of theta."""
        return float(self.scipy_frozen().mean())

    @property
    def std(self) -> float:
        """Standard deviation of theta."""
        return float(self.scipy_frozen().std())

    @property
    def standard_support(self) -> tuple[float, float]:
        """Support (lo, hi) of xi; may be +-inf."""
        return self.family.support

    @property
    def physical_support(self) -> tuple[float, float]:
        """Support (lo, hi) of theta; may be +-inf."""
        lo, hi = self.standard_support
        shift, scale = self._shift_scale
        return (shift + scale * lo, shift + scale * hi)

    @property
    def is_bounded(self) -> bool:
        """True when the support is finite at both ends."""
        return self.family.is_bounded

    def standard_box(self, coverage: float) -> tuple[float, float]:
        """Interval of xi: the support if bounded, else the central ``coverage`` interval.

        The central interval is [ppf((1 - coverage)/2), ppf((1 + coverage)/2)].
        """
        if not 0.0 < coverage < 1.0:
            raise ValueError(f"coverage must be in (0, 1), got {coverage}")
        if self.is_bounded:
            return self.standard_support
        tail = 0.5 * (1.0 - coverage)
        return (float(self.ppf(tail)), float(self.ppf(1.0 - tail)))

    def sample_standard(self, rng: np.random.Generator, n: int) -> FloatArray:
        """n independent draws of xi, shape (n,)."""
        return np.asarray(self.standard_scipy().rvs(size=n, random_state=rng), dtype=np.float64)

    def cdf(self, xi: ArrayLike) -> FloatArray:
        """CDF of the standard variable at xi."""
        return np.asarray(self.standard_scipy().cdf(xi), dtype=np.float64)

    def ppf(self, u: ArrayLike) -> FloatArray:
        """Inverse CDF of the standard variable at probabilities u."""
        return np.asarray(self.standard_scipy().ppf(u), dtype=np.float64)

    def __str__(self) -> str:
        args = ", ".join(f"{k}={v:g}" for k, v in self.params)
        return f"{self.name}({args})"


@dataclass(frozen=True)
class JointDistribution:
    """Independent parameters; xi (..., n_p) stacks their standard variables."""

    marginals: tuple[Distribution, ...]

    def __init__(self, marginals: Sequence[Distribution]) -> None:
        object.__setattr__(self, "marginals", tuple(marginals))
        for i, d in enumerate(self.marginals):
            if not isinstance(d, Distribution):
                raise TypeError(f"marginal {i} is {type(d).__name__}, not Distribution")

    @property
    def n_p(self) -> int:
        """Number of uncertain parameters."""
        return len(self.marginals)

    @property
    def families(self) -> tuple[OrthonormalFamily, ...]:
        """Orthonormal family of each standard variable."""
        return tuple(d.family for d in self.marginals)

    def _check(self, x: NDArray[Any], what: str) -> None:
        if x.ndim != 2 or x.shape[1] != self.n_p:
            raise ValueError(f"{what} must have shape (N, n_p={self.n_p}), got {x.shape}")

    def to_physical(self, xi: ArrayLike) -> NDArray[Any]:
        """theta (N, n_p) of standard points xi (N, n_p)."""
        x = np.asarray(xi)
        self._check(x, "xi")
        if self.n_p == 0:
            return x.astype(np.result_type(x, np.float64))
        return np.stack([d.to_physical(x[:, i]) for i, d in enumerate(self.marginals)], axis=1)

    def to_standard(self, theta: ArrayLike) -> NDArray[Any]:
        """xi (N, n_p) of physical points theta (N, n_p)."""
        t = np.asarray(theta)
        self._check(t, "theta")
        if self.n_p == 0:
            return t.astype(np.result_type(t, np.float64))
        return np.stack([d.to_standard(t[:, i]) for i, d in enumerate(self.marginals)], axis=1)

    def sample_standard(self, rng: np.random.Generator, n: int) -> FloatArray:
        """n independent draws of xi, shape (n, n_p)."""
        out = np.empty((n, self.n_p))
        for i, d in enumerate(self.marginals):
            out[:, i] = d.sample_standard(rng, n)
        return out

    def ppf(self, u: ArrayLike) -> FloatArray:
        """Standard points xi (N, n_p) of probabilities u (N, n_p), marginal by marginal."""
        p = np.asarray(u, dtype=np.float64)
        self._check(p, "u")
        out = np.empty_like(p)
        for i, d in enumerate(self.marginals):
            out[:, i] = d.ppf(p[:, i])
        return out

    def standard_box(self, coverage: float) -> tuple[FloatArray, FloatArray]:
        """Box (lo (n_p,), hi (n_p,)) of xi holding probability ``coverage`` as a whole.

        Bounded marginals keep their support; the k unbounded ones each get their central
        interval of probability coverage**(1/k), so that the box holds ``coverage``.
        """
        if not 0.0 < coverage < 1.0:
            raise ValueError(f"coverage must be in (0, 1), got {coverage}")
        n_unbounded = sum(not d.is_bounded for d in self.marginals)
        each = coverage ** (1.0 / n_unbounded) if n_unbounded else coverage
        bounds = [d.standard_box(each) for d in self.marginals]
        lo = np.array([b[0] for b in bounds], dtype=np.float64)
        hi = np.array([b[1] for b in bounds], dtype=np.float64)
        return lo, hi

    def __str__(self) -> str:
        return " x ".join(str(d) for d in self.marginals) or "deterministic"
