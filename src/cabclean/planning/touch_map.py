"""The surface learned by touch: points and normals felt by the pad, fused on a grid (issue 15).

While the pad sweeps in contact with its moments nulled, it lies flat on the surface: the tool
axis is the surface's normal there, and the pad face, squashed by the measured force over the
pad's stiffness, is on the surface. ``touch_point_0`` gives that point from the robot's own
signals (S placed by the set point's squash, moved by the measured force's difference); a
``TouchMap`` fuses points and normals on a grid over a plane: per cell the mean depth along the
plane's normal, the mean normal, the count and the time last seen. No simulator is involved.

``touch_map.npz`` holds ``depth_m``, ``normal_0`` (rows up v, columns across u), ``count``,
``last_seen_s``, the grid's ``u0_m``, ``v0_m``, ``cell_m`` and the plane's ``origin_m``, ``R_0P``;
cells never touched hold NaN depth and normal and a count of 0.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cabclean.config import RegionConfig
from cabclean.prior import ReferencePlane

TOUCH_CELL_M = 0.01  # grid step of the map


def touch_point_0(
    p_0S: np.ndarray, z_0: np.ndarray, measured_n: float, setpoint_n: float, stiffness_n_m: float
) -> np.ndarray:
    """The pad face's centre on the surface: S (placed by the set point's squash) moved along
    the tool axis by the squash the measured force makes beyond it."""
    return p_0S - ((measured_n - setpoint_n) / stiffness_n_m) * z_0


class TouchMap:
    """Depths and normals felt on a grid of ``cell_m`` over ``region`` of ``plane``."""

    def __init__(
        self, plane: ReferencePlane, region: RegionConfig, cell_m: float = TOUCH_CELL_M
    ) -> None:
        self.plane, self.cell_m = plane, cell_m
        self.u0_m, self.v0_m = region.u_min_m, region.v_min_m
        shape = (
            int(np.ceil((region.v_max_m - region.v_min_m) / cell_m - 1e-9)),
            int(np.ceil((region.u_max_m - region.u_min_m) / cell_m - 1e-9)),
        )
        self.count = np.zeros(shape, dtype=np.int64)
        self._depth_sum = np.zeros(shape)
        self._normal_sum = np.zeros((*shape, 3))
        self.last_seen_s = np.full(shape, np.nan)

    def add(self, point_0: np.ndarray, normal_0: np.ndarray, t_s: float) -> None:
        """Fuse one felt point and normal (world frame); points off the grid are left out."""
        u, v, depth = self.plane.to_plane(point_0)
        row = int((v - self.v0_m) // self.cell_m)
        col = int((u - self.u0_m) // self.cell_m)
        if not (0 <= row < self.count.shape[0] and 0 <= col < self.count.shape[1]):
            return
        self.count[row, col] += 1
        self._depth_sum[row, col] += depth
        self._normal_sum[row, col] += normal_0
        self.last_seen_s[row, col] = t_s

    @property
    def depth_m(self) -> np.ndarray:
        """Mean depth along the plane's normal per cell (NaN where never touched)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.count > 0, self._depth_sum / self.count, np.nan)

    @property
    def normal_0(self) -> np.ndarray:
        """Mean felt normal per cell, unit length (NaN where never touched)."""
        length = np.linalg.norm(self._normal_sum, axis=-1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(length > 0, self._normal_sum / length, np.nan)

    def save(self, path: Path) -> Path:
        """``touch_map.npz`` (see the module docstring)."""
        np.savez_compressed(
            path, depth_m=self.depth_m, normal_0=self.normal_0, count=self.count,
            last_seen_s=self.last_seen_s, u0_m=self.u0_m, v0_m=self.v0_m, cell_m=self.cell_m,
            origin_m=self.plane.origin_m, R_0P=self.plane.R_0P,
        )  # fmt: skip
        return Path(path)
