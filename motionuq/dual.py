"""Real (value, tangent) pairs: an array and its derivatives along the decision directions.

The propagation differentiates every output with respect to the n_dir decision variables
by forward sensitivities, in real arithmetic; a `Dual` carries the value and its tangent
with the direction axis last. For callers that want it, the same pair is available in the
complex-step form value + i h tangent (h = COMPLEX_STEP, direction axis second).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

COMPLEX_STEP = 1e-30


@dataclass(frozen=True)
class Dual:
    """An output and its derivatives along the n_dir decision directions.

    value: per-sample (n_s, n_t, ...) or any other shape (a statistic: (n_t, ...));
    tangent: the value's shape plus a last axis (..., n_dir) with d value / d x_d =
    tangent[..., d] (d = c * n_joints + j, row-major over the control points), or None for
    a value alone.
    """

    value: NDArray
    tangent: NDArray | None = None

    def __getitem__(self, index: Any) -> Dual:
        """The same entries of value and tangent (index over the value's axes)."""
        index = index if isinstance(index, tuple) else (index,)
        if self.tangent is None:
            return Dual(self.value[index])
        return Dual(self.value[index], self.tangent[(*index, slice(None))])

    def complex_step(self) -> NDArray:
        """The per-sample pair as value + i h tangent (h = COMPLEX_STEP) with the direction
        axis second, (n_s, n_dir, n_t, ...)."""
        combined = np.moveaxis(self.tangent, -1, 1) * (1j * COMPLEX_STEP)
        combined += self.value[:, None]
        return combined
