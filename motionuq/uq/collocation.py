"""Collocation point rules for LSCM (paper eqs. 11-16).

``collocation_nodes(basis, n_cp, rule)`` returns standard points mu (n_cp, n_p) and the
fit weights to pass to ``LSCMFit`` (None: unweighted):

``gauss``
    1-D only: the n_cp-point Gauss rule of the family; weights = the Gauss weights.
``qr-gauss``
    Candidates: the tensor Gauss grid with m points per variable,
    m = max(order + 1, ceil(n_cp^(1/n_p))): the smallest grid that holds n_cp points and
    whose full rule integrates every Psi_i Psi_j exactly (weighted normal matrix = I),
    with m^n_p capped at 20000 (m reduced); if the cap leaves m < order + 1, the
    candidates are 2^14 scrambled Sobol points (fixed seed) through the inverse CDF with
    equal weights. Selection on the weighted basis matrix B = W^1/2 Psi(candidates):
    (1) the first n_b points are those a column-pivoted QR of B^T would pivot on, a
    well-conditioned square subset: one at a time, the candidate whose row of B has the
    largest residual norm after projecting out the rows chosen so far (Gram-Schmidt,
    orthogonalised twice); a symmetric grid has many exact ties there, and they resolve by
    candidate index (within 1e-9 relative) rather than by the last bits of the BLAS, as
    LAPACK's ``geqp3`` would: the nodes are the same on every CPU;
    (2) the remaining n_cp - n_b points are added one at a time, each the candidate that
    maximises det(M + b b^T) of the normal matrix M = sum_selected b_k b_k^T, i.e. the one
    of largest weighted leverage b^T M^-1 b (greedy D-optimal design; M^-1 and every
    candidate's leverage updated by Sherman-Morrison). Near-ties (within 1e-9 relative)
    resolve by candidate index, so the rule is deterministic. Weights = the candidates'
    tensor Gauss weights.
``sobol``
    The first n_cp points of a scrambled Sobol sequence (``scipy.stats.qmc.Sobol``,
    seeded from ``rng``) through each marginal's inverse CDF, the CDF clipped to
    [1e-6, 1 - 1e-6] for unbounded marginals; unweighted (equal weights, returned None).
``auto``
    ``gauss`` in 1-D, ``qr-gauss`` otherwise.

Weighted fit. With the Gauss weights the fit is a discrete projection: in 1-D with
n_cp >= n_b Gauss points the weighted normal matrix is exactly the identity (the rule
integrates Psi_i Psi_j of degree <= 2 order exactly) and the coefficients are Gauss
quadratures of <f, Psi_j>. The unweighted fit (the paper's plain eq. 16) on the same
nodes gives full weight to tail nodes where |Psi_j| is large. Measured on the closed-form
test functions of ``tests/test_uq_lscm.py`` at n_cp = 3 n_b (table in ``docs/gpc.md``),
the weighted fit's mean/std errors are smaller by 10^3 (uniform, beta) to 10^11 (normal,
order 10) in 1-D and by 5-1000x with ``qr-gauss`` in 2-3-D, and its condition number is
1 in 1-D (unweighted: 2.8 uniform, 5e5 normal, 2e11 gamma at order 9). So ``gauss`` and
``qr-gauss`` return their weights and ``LSCMFit`` uses them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray
from scipy.stats import qmc

from motionuq.uq.basis import OrthonormalBasis
from motionuq.uq.quadrature import tensor_gauss

FloatArray = NDArray[np.float64]

__all__ = ["COLLOCATION_RULES", "collocation_nodes", "condition_number"]

MAX_CANDIDATES = 20000
"""Largest tensor Gauss candidate grid of the ``qr-gauss`` rule."""
TIE = 1e-9
"""Relative width of a near-tie in the selection: far above rounding (~1e-16 per operation,
a few hundred operations), far below any real difference between candidates."""
EPS = float(np.finfo(np.float64).eps)
"""2^-52, the spacing of doubles at 1 (twice the unit roundoff: the slack is generous)."""
SOBOL_CANDIDATES_LOG2 = 14
"""log2 of the Sobol candidate count when the ``qr-gauss`` grid would be too coarse."""
UNBOUNDED_CDF_CLIP = 1e-6
"""Sobol points on unbounded marginals use CDF values in [clip, 1 - clip]."""

_Nodes = tuple[FloatArray, FloatArray | None]


def _sobol_uniform(d: int, n: int, rng: np.random.Generator) -> FloatArray:
    """First n points of a scrambled Sobol sequence in [0, 1)^d, shape (n, d)."""
    # random_base2 draws a power of two (no balance warning); a prefix of a scrambled
    # Sobol sequence is still a low-discrepancy set.
    m = max(0, math.ceil(math.log2(max(n, 1))))
    return qmc.Sobol(d, scramble=True, rng=rng).random_base2(m)[:n]


def _to_standard(basis: OrthonormalBasis, u: FloatArray) -> FloatArray:
    """Standard points (n, n_p) of uniform points u (n, n_p) through the inverse CDFs."""
    xi = np.empty_like(u)
    for i, d in enumerate(basis.distribution.marginals):
        ui = u[:, i]
        if not d.is_bounded:
            ui = np.clip(ui, UNBOUNDED_CDF_CLIP, 1.0 - UNBOUNDED_CDF_CLIP)
        xi[:, i] = d.ppf(ui)
    return xi


def sobol_standard_points(basis: OrthonormalBasis, n: int, rng: np.random.Generator) -> FloatArray:
    """n scrambled Sobol points (n, n_p) of the basis's distribution (inverse CDFs)."""
    return _to_standard(basis, _sobol_uniform(basis.n_p, n, rng))


def _gauss(basis: OrthonormalBasis, n_cp: int, rng: np.random.Generator | None) -> _Nodes:
    if basis.n_p != 1:
        raise ValueError(f"rule 'gauss' is 1-D only (n_p={basis.n_p}); use 'qr-gauss'")
    nodes, weights = basis.families[0].gauss(n_cp)
    return nodes[:, None], weights


def _candidates(basis: OrthonormalBasis, n_cp: int) -> tuple[FloatArray, FloatArray]:
    """Candidate points (N, n_p) and weights (N,) of the ``qr-gauss`` rule."""
    n_p, order = basis.n_p, basis.order
    # Measured (docs/gpc.md): the smallest admissible grid beats larger candidate sets
    # (2x, 4x, 8x n_cp) and an order + 2 floor; sub-selection drops low-leverage points.
    per_dim = max(order + 1, math.ceil(n_cp ** (1.0 / n_p) - 1e-9))
    while per_dim**n_p > MAX_CANDIDATES:
        per_dim -= 1
    if per_dim >= order + 1 and per_dim**n_p >= n_cp:
        return tensor_gauss(basis.distribution, per_dim)
    rng = np.random.default_rng(0)
    u = qmc.Sobol(n_p, scramble=True, rng=rng).random_base2(SOBOL_CANDIDATES_LOG2)
    n_cand = u.shape[0]
    return _to_standard(basis, u), np.full(n_cand, 1.0 / n_cand)


def _first_tied(values: FloatArray) -> int:
    """The lowest index whose value is within TIE (relative) of the largest: the choice
    among near-ties is made by index, not by the last bits of the values."""
    return int(np.flatnonzero(values >= values.max() * (1.0 - TIE))[0])


def _pivots(b: FloatArray, n_b: int) -> list[int]:
    """The n_b rows of B (N, n) a column-pivoted QR of B^T pivots on, each the row of
    largest residual norm once the rows chosen before are projected out (near-ties to the
    lowest index).

    Every residual norm is downdated by (b_i.q)^2 a step, as LAPACK does; the rows whose
    downdated norm lies within its rounding bound of the top (4 (n + 2) (j + 1) eps |b_i|^2
    after j steps) get their residual recomputed against the chosen directions Q, and the
    choice among those is made on the recomputed norms."""
    n = b.shape[1]
    q = np.zeros((n, n_b))
    norms = np.einsum("ij,ij->i", b, b)
    size = norms.copy()
    chosen: list[int] = []
    for j in range(n_b):
        slack = 4.0 * (n + 2) * (j + 1) * EPS * size
        top = np.max(norms - slack)
        near = np.flatnonzero(norms + slack >= top * (1.0 - TIE))
        residual = b[near]
        for _ in range(2):  # twice is enough to be orthogonal to working precision
            residual = residual - (residual @ q[:, :j]) @ q[:, :j].T
        k = _first_tied(np.einsum("ij,ij->i", residual, residual))
        q[:, j] = residual[k] / np.linalg.norm(residual[k])
        chosen.append(int(near[k]))
        norms -= (b @ q[:, j]) ** 2
        norms[chosen[-1]] = -np.inf
    return chosen


def _select(weighted_design: FloatArray, n_b: int, n_cp: int) -> NDArray[np.intp]:
    """Indices (n_cp,) of rows of B (N, n_b): pivoted QR for n_b, then greedy D-optimal."""
    b = weighted_design
    n_cand = b.shape[0]
    if n_cp > n_cand:
        raise ValueError(f"n_cp={n_cp} exceeds the {n_cand} candidate points")
    selected = _pivots(b, n_b)
    m_inv = scipy.linalg.inv(b[selected].T @ b[selected])
    # Adding row k multiplies det(M) by 1 + l_k, l_k = b_k^T M^-1 b_k (its weighted
    # leverage), so greedy D-optimality adds the candidate of largest l_k. With
    # v = M^-1 b_k, Sherman-Morrison updates M^-1 and every leverage, l_i -= (b_i.v)^2 /
    # (1 + l_k): O(N n_b) a step, every candidate's value current, near-ties by index.
    # The choice is made as in _pivots: on leverages recomputed for the rows whose
    # downdated value lies within its rounding bound of the top.
    leverage = np.einsum("ij,ij->i", b @ m_inv, b)
    size = np.abs(leverage)
    leverage[selected] = -np.inf
    for step in range(n_cp - n_b):
        slack = 4.0 * (b.shape[1] + 2) * (step + 1) * EPS * size
        top = np.max(leverage - slack)
        near = np.flatnonzero(leverage + slack >= top * (1.0 - TIE))
        k = int(near[_first_tied(np.einsum("ij,ij->i", b[near] @ m_inv, b[near]))])
        v = m_inv @ b[k]
        gain = 1.0 + float(b[k] @ v)
        m_inv -= np.outer(v, v / gain)
        leverage -= (b @ v) ** 2 / gain
        leverage[k] = -np.inf
        selected.append(k)
    return np.asarray(selected, dtype=np.intp)


def _qr_gauss(basis: OrthonormalBasis, n_cp: int, rng: np.random.Generator | None) -> _Nodes:
    candidates, weights = _candidates(basis, n_cp)
    design = np.sqrt(weights)[:, None] * basis.evaluate(candidates)
    index = np.sort(_select(design, basis.n_b, n_cp))
    w = weights[index]
    return candidates[index], w / w.sum()


def _sobol(basis: OrthonormalBasis, n_cp: int, rng: np.random.Generator | None) -> _Nodes:
    if rng is None:
        raise ValueError("rule 'sobol' needs rng (a numpy.random.Generator) for scrambling")
    return sobol_standard_points(basis, n_cp, rng), None


def _auto(basis: OrthonormalBasis, n_cp: int, rng: np.random.Generator | None) -> _Nodes:
    return (_gauss if basis.n_p == 1 else _qr_gauss)(basis, n_cp, rng)


COLLOCATION_RULES: Mapping[
    str, Callable[[OrthonormalBasis, int, np.random.Generator | None], _Nodes]
] = {"auto": _auto, "gauss": _gauss, "qr-gauss": _qr_gauss, "sobol": _sobol}
"""Rule name -> implementation (see the module docstring)."""


def collocation_nodes(
    basis: OrthonormalBasis,
    n_cp: int,
    rule: str = "auto",
    rng: np.random.Generator | None = None,
) -> tuple[FloatArray, FloatArray | None]:
    """Collocation points mu (n_cp, n_p) in the standard variables and fit weights.

    Returns (nodes (n_cp, n_p), weights (n_cp,) summing to 1, or None for an unweighted
    fit); pass both to ``LSCMFit``. ``rng`` is needed by ``sobol`` only.
    """
    try:
        implementation = COLLOCATION_RULES[rule]
    except KeyError:
        valid = ", ".join(sorted(COLLOCATION_RULES))
        raise ValueError(f"unknown collocation rule {rule!r}; valid rules: {valid}") from None
    if n_cp < basis.n_b:
        raise ValueError(f"n_cp={n_cp} must be >= n_b={basis.n_b}")
    if basis.n_p == 0:
        return np.zeros((n_cp, 0)), None
    return implementation(basis, n_cp, rng)


def condition_number(
    basis: OrthonormalBasis, nodes: ArrayLike, weights: ArrayLike | None = None
) -> float:
    """2-norm condition number of W^1/2 A, A = Psi(nodes) (n_cp, n_b) (eq. 15)."""
    design = basis.evaluate(np.asarray(nodes, dtype=np.float64))
    if weights is not None:
        design = np.sqrt(np.asarray(weights, dtype=np.float64))[:, None] * design
    s = scipy.linalg.svdvals(design)
    return float(s[0] / s[-1]) if s[-1] > 0.0 else math.inf
