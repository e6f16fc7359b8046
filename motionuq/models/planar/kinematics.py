"""Planar serial-arm kinematics in relative joint angles.

q_i is the angle of link i relative to link i-1 (link 0 relative to the +x axis); the
absolute angle of link i is phi_i = q_0 + ... + q_i. Joint 0 sits at the origin.
Works on real and complex arrays (complex-step differentiation), any leading batch shape.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def absolute_angles(q: ArrayLike) -> NDArray:
    """Absolute link angles phi [rad], shape (..., n_links), of relative angles q (..., n_links)."""
    return np.cumsum(np.asarray(q), axis=-1)


def joint_positions(q: ArrayLike, lengths: ArrayLike) -> NDArray:
    """Positions [m] of joint 0 (the base), joints 1..n-1 and the tip, shape (..., n_links+1, 2).

    q: relative joint angles [rad], shape (..., n_links); lengths: link lengths [m],
    shape (n_links,) or broadcastable to (..., n_links).
    """
    phi = absolute_angles(q)
    lengths = np.asarray(lengths)
    x_steps = lengths * np.cos(phi)
    out = np.zeros((*x_steps.shape[:-1], x_steps.shape[-1] + 1, 2), dtype=x_steps.dtype)
    np.cumsum(x_steps, axis=-1, out=out[..., 1:, 0])
    np.cumsum(lengths * np.sin(phi), axis=-1, out=out[..., 1:, 1])
    return out


def tip_position(q: ArrayLike, lengths: ArrayLike) -> NDArray:
    """Tip (end-effector) position [m], shape (..., 2), of relative joint angles q [rad]:
    joint_positions' last point, summed link by link in the same order (the same bits),
    without placing the joints between."""
    phi = absolute_angles(q)
    lengths = np.broadcast_to(np.asarray(lengths), phi.shape)
    x = lengths[..., 0] * np.cos(phi[..., 0])
    y = lengths[..., 0] * np.sin(phi[..., 0])
    for k in range(1, phi.shape[-1]):
        x = x + lengths[..., k] * np.cos(phi[..., k])
        y = y + lengths[..., k] * np.sin(phi[..., k])
    return np.stack([x, y], axis=-1)
