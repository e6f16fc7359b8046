"""Least-squares collocation (LSCM, paper eqs. 11-16) and statistics of gPC coefficients.

Given collocation points mu_k (n_cp, n_p) and optional positive weights w_k, the
collocation matrix is A_kj = Psi_j(mu_k) (eq. 15) and the coefficients of samples
Q (n_cp, ...) are the (weighted) least-squares solution (eq. 16)

    c = argmin sum_k w_k (Q_k - sum_j c_j Psi_j(mu_k))^2 = A^# Q,

A^# = (W^1/2 A)^+ W^1/2. Without weights w_k = 1 (the paper's plain LSCM). The fit is
linear in Q, so A^# (n_b, n_cp) is computed once, by a QR factorisation of W^1/2 A,
and reused for states, sensitivities and complex-step perturbations alike.

Statistics of an orthonormal expansion y = sum_j c_j Psi_j (Psi_0 == 1):
mean = c_0, variance = sum_{j>=1} c_j^2, std = sqrt(variance) (SPEC's reading of the
std under eq. 23). They use c**2, never abs or conj, so a complex-step derivative
passes through them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from motionuq.uq.basis import OrthonormalBasis

FloatArray = NDArray[np.float64]

__all__ = ["LSCMFit", "mean", "std", "surrogate", "variance"]

# Leverages above this make leave-one-out residuals r_k / (1 - h_kk) meaningless.
_LOO_MAX_LEVERAGE = 0.999


class LSCMFit:
    """Factored (weighted) least-squares collocation fit on fixed nodes (eqs. 15-16).

    basis: the gPC basis (n_b terms); nodes: standard points, shape (n_cp, n_p);
    weights: positive weights (n_cp,) or None for the unweighted fit. Raises ValueError
    when n_cp < n_b or the collocation matrix is rank deficient.
    """

    def __init__(
        self, basis: OrthonormalBasis, nodes: ArrayLike, weights: ArrayLike | None = None
    ) -> None:
        mu = np.asarray(nodes, dtype=np.float64)
        if mu.ndim != 2 or mu.shape[1] != basis.n_p:
            raise ValueError(f"nodes must have shape (n_cp, n_p={basis.n_p}), got {mu.shape}")
        n_cp = mu.shape[0]
        if n_cp < basis.n_b:
            raise ValueError(f"n_cp={n_cp} collocation points < n_b={basis.n_b} basis terms")
        if weights is None:
            w = np.full(n_cp, 1.0 / n_cp)
        else:
            w = np.asarray(weights, dtype=np.float64)
            if w.shape != (n_cp,):
                raise ValueError(f"weights must have shape (n_cp={n_cp},), got {w.shape}")
            if not np.all(np.isfinite(w)) or np.any(w <= 0.0):
                raise ValueError("weights must be finite and > 0")
            # Only relative weights matter to the fit; sum to 1 for comparable numbers.
            w = w / w.sum()
        self._basis = basis
        self._nodes = mu
        self._weights = w
        self._weighted = weights is not None
        self._design = basis.evaluate(mu)
        sqrt_w = np.sqrt(w)
        q, r = scipy.linalg.qr(sqrt_w[:, None] * self._design, mode="economic")
        singular = scipy.linalg.svdvals(r)
        cond = float(singular[0] / singular[-1]) if singular[-1] > 0.0 else np.inf
        if not cond < 1e12:
            raise ValueError(
                f"collocation matrix is rank deficient (condition number {cond:.3g}); "
                "use more or better spread nodes"
            )
        self._condition = cond
        # A^# = R^-1 Q^T W^1/2, shape (n_b, n_cp); h_kk = ||Q_k||^2 (weighted hat matrix).
        self._pinv = scipy.linalg.solve_triangular(r, q.T) * sqrt_w[None, :]
        self._leverage = np.sum(q**2, axis=1)

    @property
    def basis(self) -> OrthonormalBasis:
        """The gPC basis."""
        return self._basis

    @property
    def nodes(self) -> FloatArray:
        """Collocation points in the standard variables, shape (n_cp, n_p)."""
        return self._nodes

    @property
    def weights(self) -> FloatArray | None:
        """Fit weights (n_cp,) summing to 1, or None for the unweighted fit."""
        return self._weights if self._weighted else None

    @property
    def n_cp(self) -> int:
        """Number of collocation points."""
        return int(self._nodes.shape[0])

    @property
    def n_b(self) -> int:
        """Number of basis terms."""
        return self._basis.n_b

    @property
    def design(self) -> FloatArray:
        """Collocation matrix A_kj = Psi_j(mu_k), shape (n_cp, n_b) (eq. 15), unweighted."""
        return self._design

    @property
    def pseudo_inverse(self) -> FloatArray:
        """A^#, shape (n_b, n_cp) (eq. 16), weights included: c = A^# Q."""
        return self._pinv

    @property
    def condition_number(self) -> float:
        """2-norm condition number of W^1/2 A (of A when unweighted)."""
        return self._condition

    @property
    def leverage(self) -> FloatArray:
        """Diagonal h_kk of the hat matrix of the (weighted) fit, shape (n_cp,)."""
        return self._leverage

    def coefficients(self, values: ArrayLike) -> NDArray[Any]:
        """Coefficients c (n_b, ...) of samples Q (n_cp, ...) at the nodes (eq. 16).

        Linear; real or complex ``values`` with any trailing shape.
        """
        v = np.asarray(values)
        if v.ndim == 0 or v.shape[0] != self.n_cp:
            raise ValueError(f"values must have shape (n_cp={self.n_cp}, ...), got {v.shape}")
        return np.tensordot(self._pinv, v, axes=(1, 0))

    def predict(self, values: ArrayLike) -> NDArray[Any]:
        """Fitted values A c at the nodes, shape (n_cp, ...), of samples (n_cp, ...)."""
        return np.tensordot(self._design, self.coefficients(values), axes=(1, 0))

    @property
    def loo_reliable(self) -> bool:
        """False when the LOO estimate is unreliable: n_cp < n_b + 2 or a leverage > 0.999."""
        return bool(
            self.n_cp >= self.n_b + 2 and np.all(self._leverage <= _LOO_MAX_LEVERAGE)
        )

    def loo_error(self, values: ArrayLike) -> FloatArray:
        """Relative leave-one-out error of the fit, shape (...), of real samples (n_cp, ...).

        e_k = r_k / (1 - h_kk) is the residual at node k of the fit without node k
        (closed form of the hat matrix, exact for weighted LS too). Returned is
        sum_k w_k e_k^2 / sum_k w_k (Q_k - mean_w Q)^2 with the fit weights (w_k = 1
        unweighted), 0 for an output constant over the nodes. See ``loo_reliable``.
        """
        v = np.asarray(values, dtype=np.float64)
        residual = v - self.predict(v)
        one_minus_h = np.maximum(1.0 - self._leverage, np.finfo(np.float64).eps)
        e = residual / one_minus_h.reshape((-1,) + (1,) * (v.ndim - 1))
        w = self._weights.reshape((-1,) + (1,) * (v.ndim - 1))
        centred = v - np.sum(w * v, axis=0)
        numerator = np.sum(w * e**2, axis=0)
        denominator = np.sum(w * centred**2, axis=0)
        # Constant output: the constant is in the basis, so the fit is exact; the
        # denominator vanishes up to rounding, and the error is defined as 0.
        scale = np.max(np.abs(v), axis=0) if v.size else 0.0
        constant = denominator <= (64.0 * np.finfo(np.float64).eps * scale) ** 2
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(constant, 0.0, numerator / np.where(constant, 1.0, denominator))
        return np.asarray(ratio, dtype=np.float64)


def mean(c: ArrayLike) -> NDArray[Any]:
    """Mean c_0, shape (...), of coefficients c (n_b, ...)."""
    return np.asarray(c)[0]


def variance(c: ArrayLike) -> NDArray[Any]:
    """Variance sum_{j>=1} c_j^2, shape (...), of coefficients c (n_b, ...)."""
    return np.sum(np.asarray(c)[1:] ** 2, axis=0)


def std(c: ArrayLike) -> NDArray[Any]:
    """Standard deviation sqrt(sum_{j>=1} c_j^2), shape (...), of coefficients (n_b, ...).

    Complex-step safe where the variance is > 0 (d sqrt(v) is singular at v = 0).
    """
    return np.sqrt(variance(c))


def surrogate(basis: OrthonormalBasis, c: ArrayLike, xi: ArrayLike) -> NDArray[Any]:
    """gPC surrogate sum_j c_j Psi_j(xi), shape (N, ...), at standard points xi (N, n_p)."""
    coefficients = np.asarray(c)
    if coefficients.shape[0] != basis.n_b:
        raise ValueError(
            f"c must have shape (n_b={basis.n_b}, ...), got {coefficients.shape}"
        )
    return np.tensordot(basis.evaluate(xi), coefficients, axes=(1, 0))
