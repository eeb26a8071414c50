"""Real-time projection of the planar raster onto the tool's tangent plane (Sec. 3.2).

The raster gives ``r(t)`` on the reference plane with normal ``n``. The target is where the line
``r + s n`` meets the plane through the contact point ``p`` normal to the tool axis ``z``:
``s = ((p - r) . z) / (n . z)``. ``p_d - p`` then lies in that tangent plane, so position control
never pushes along the tool axis: the depth is left to force control.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from cabclean.jit import kernel
from cabclean.linalg import dot

MIN_NORMAL_ALIGNMENT = 0.25  # n . z below this (tool tilted over 75 deg) makes s ill-defined


class ProjectedTarget(NamedTuple):
    p_0: np.ndarray  # (3,)
    v_0: np.ndarray  # (3,)
    a_0: np.ndarray  # (3,)


@kernel(inline=True)
def project_reference(
    r_0: np.ndarray,
    r_dot_0: np.ndarray,
    r_ddot_0: np.ndarray,
    n_0: np.ndarray,
    p_0: np.ndarray,
    z_0: np.ndarray,
) -> ProjectedTarget:
    """Target position, velocity and acceleration on the tangent plane (p and z held fixed)."""
    alignment = max(dot(n_0, z_0), MIN_NORMAL_ALIGNMENT)
    depth_m = dot(p_0 - r_0, z_0) / alignment
    depth_rate = -dot(r_dot_0, z_0) / alignment
    depth_accel = -dot(r_ddot_0, z_0) / alignment
    return ProjectedTarget(
        r_0 + depth_m * n_0, r_dot_0 + depth_rate * n_0, r_ddot_0 + depth_accel * n_0
    )
