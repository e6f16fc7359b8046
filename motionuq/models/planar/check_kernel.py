"""Compiled geometry check of certify for planar arms: per system, the largest violation
of the wall and obstacle constraints over a grid, and the tip at the grid's last time.

One pass over the states the reference integrator returns, instead of placing every
joint on the whole check grid (`kinematics.joint_positions`), measuring every distance
(`environment.Environment.wall_distances`, `obstacle_distances`) and reducing in numpy.
The arithmetic is theirs, operation by operation and in the same order (the absolute
angles and the joints summed link by link, the same products, quotient, clamp and square
root; no fused multiply-add, no fast-math), so the numbers are the same bits; held to the
numpy composition exactly in tests/test_certify_kernel.py.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, fastmath=False, inline="always")
def _larger(largest, v):
    """max(largest, v) as np.max takes it: a NaN wins and stays."""
    if largest != largest or v > largest or v != v:
        return v if largest == largest else largest
    return largest


@njit(cache=True, fastmath=False)
def worst_clearance(
    states, lengths, robot, has_wall, wall_point, wall_normal, offsets, centers, radii,
):  # fmt: skip
    """Largest violation (n_s,) [m] (-inf: nothing constrained) and terminal tip (n_s, 2)
    [m] of the n_s systems. states (n_r, n_t, >= n) relative angles q first (any strides);
    lengths (n_r, n) [m]; robot (n_s,) the row of states and lengths of every system;
    has_wall, wall_point (2,), wall_normal (2,) [m]; offsets (n_s,) [m] the wall moved along
    its normal; centers (n_s, n_obs, 2) and radii (n_s, n_obs) [m] the circles. A violation
    is minus a distance: of joints 1..n (the last the tip) to the wall, of every link
    segment to every circle; NaN propagates."""
    n_s = robot.shape[0]
    n_t = states.shape[1]
    n = lengths.shape[1]
    n_obs = radii.shape[1]
    worst = np.full(n_s, -np.inf)
    tip = np.empty((n_s, 2))
    px = np.empty(n + 1)
    py = np.empty(n + 1)
    for s in range(n_s):
        r = robot[s]
        largest = -np.inf
        for g in range(n_t):
            # joint_positions: phi = cumsum(q); the joints the cumsum of l cos, l sin.
            phi = 0.0
            px[0] = 0.0
            py[0] = 0.0
            for k in range(n):
                phi = states[r, g, k] if k == 0 else phi + states[r, g, k]
                step_x = lengths[r, k] * math.cos(phi)
                step_y = lengths[r, k] * math.sin(phi)
                px[k + 1] = step_x if k == 0 else px[k] + step_x
                py[k + 1] = step_y if k == 0 else py[k] + step_y
            if has_wall:
                for k in range(1, n + 1):
                    distance = ((px[k] - wall_point[0]) * wall_normal[0]
                                + (py[k] - wall_point[1]) * wall_normal[1]) - offsets[s]
                    largest = _larger(largest, -distance)
            for k in range(n):
                ax = px[k + 1] - px[k]
                ay = py[k + 1] - py[k]
                length_sq = ax**2 + ay**2
                for o in range(n_obs):
                    cx = centers[s, o, 0] - px[k]
                    cy = centers[s, o, 1] - py[k]
                    u = (cx * ax + cy * ay) / length_sq
                    if u < 0.0:
                        u = 0.0
                    elif u > 1.0:
                        u = 1.0
                    gx = cx - u * ax
                    gy = cy - u * ay
                    largest = _larger(largest, -(math.sqrt(gx**2 + gy**2) - radii[s, o]))
        worst[s] = largest
        tip[s, 0] = px[n]
        tip[s, 1] = py[n]
    return worst, tip
