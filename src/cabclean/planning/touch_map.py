"""The surface learned by touch: points and normals felt by the pad, fused on a grid (issue 15).

While the pad sweeps in contact with its moments nulled, it lies flat on the surface: the tool
axis is the surface's normal there, and the pad face, squashed by the measured force over the
pad's stiffness, is on the surface. ``touch_point_0`` gives that point from the robot's own
signals (S placed by the set point's squash, moved by the measured force's difference); a
``TouchMap`` fuses points and normals on a grid over a plane: per cell the mean depth along the
plane's normal, the mean normal, the count, the time last seen and the largest lag felt there
(``planning.pace``: how far the pad's tilt trailed the surface's turn). No simulator is
involved.

``touch_map.npz`` holds ``depth_m``, ``normal_0`` (rows up v, columns across u), ``count``,
``last_seen_s``, ``lag_s``, the grid's ``u0_m``, ``v0_m``, ``cell_m`` and the plane's
``origin_m``, ``R_0P``; cells never touched hold NaN depth and normal, a count and a lag of 0.
``save_exports`` also writes the map as a depth map (``touch_depth_map.npy``, the cells between
the felt ones filled by linear interpolation and the rest by the nearest felt one) with
``touch_surface.yaml``, the ``surface`` keys that make it the true surface of a trial
(``kind: heightmap``), and as a PLY mesh of the same grid (``touch_map.ply``).
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np

from cabclean.config import RegionConfig
from cabclean.jit import MAT, VEC, args, kernel
from cabclean.linalg import mat_vec
from cabclean.prior import ReferencePlane

TOUCH_CELL_M = 0.01  # grid step of the map
DEPTH_MAP_FILE = "touch_depth_map.npy"
SURFACE_FILE = "touch_surface.yaml"
MESH_FILE = "touch_map.ply"


@kernel(inline=True)
def touch_point_0(
    p_0S: np.ndarray, z_0: np.ndarray, measured_n: float, setpoint_n: float, stiffness_n_m: float
) -> np.ndarray:
    """The pad face's centre on the surface: S (placed by the set point's squash) moved along
    the tool axis by the squash the measured force makes beyond it."""
    return p_0S - ((measured_n - setpoint_n) / stiffness_n_m) * z_0


class TouchMapRecord(NamedTuple):
    """``touch_map.npz`` as read back."""

    depth_m: np.ndarray  # (rows v, cols u), NaN where never felt
    normal_0: np.ndarray  # (rows, cols, 3)
    felt_count: np.ndarray  # (rows, cols) samples fused per cell
    u0_m: float
    v0_m: float
    cell_m: float
    origin_m: np.ndarray
    R_0P: np.ndarray
    lag_s: np.ndarray  # (rows, cols) the largest felt lag, 0 where never felt


def load_touch_map(path: Path) -> TouchMapRecord:
    """Read ``touch_map.npz``: OSError, ValueError, KeyError, TypeError or EOFError when the
    file is no such map (a ``.npy`` array, another archive, an empty file)."""
    with np.load(path) as data:
        depth_m = np.asarray(data["depth_m"], dtype=float)
        lag_s = data["lag_s"] if "lag_s" in data else np.zeros_like(depth_m)  # older maps
        return TouchMapRecord(
            depth_m, np.asarray(data["normal_0"], dtype=float), np.asarray(data["count"]),
            float(data["u0_m"]), float(data["v0_m"]), float(data["cell_m"]),
            np.asarray(data["origin_m"]), np.asarray(data["R_0P"]), np.asarray(lag_s, dtype=float),
        )  # fmt: skip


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
        self.lag_s = np.zeros(shape)

    def add(
        self, point_0: np.ndarray, normal_0: np.ndarray, t_s: float, lag_s: float = 0.0
    ) -> None:
        """Fuse one felt point and normal (world frame) and the lag felt there; points off the
        grid are left out."""
        _fuse(
            self.count, self._depth_sum, self._normal_sum, self.last_seen_s, self.lag_s,
            self.plane.origin_m, self.plane.R_0P, self.u0_m, self.v0_m, self.cell_m,
            point_0, normal_0, t_s, lag_s,
        )  # fmt: skip

    def add_felt(
        self, p_0S: np.ndarray, R_0S: np.ndarray, measured_n: float, setpoint_n: float,
        stiffness_n_m: float, t_s: float, lag_s: float,
    ) -> None:  # fmt: skip
        """Fuse what the pad feels: the point ``touch_point_0`` gives, the tool axis its normal,
        and the lag (``planning.pace.felt_lag_s``)."""
        _fuse_felt(
            self.count, self._depth_sum, self._normal_sum, self.last_seen_s, self.lag_s,
            self.plane.origin_m, self.plane.R_0P, self.u0_m, self.v0_m, self.cell_m,
            p_0S, R_0S, measured_n, setpoint_n, stiffness_n_m, t_s, lag_s,
        )  # fmt: skip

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
            last_seen_s=self.last_seen_s, lag_s=self.lag_s, u0_m=self.u0_m, v0_m=self.v0_m,
            cell_m=self.cell_m, origin_m=self.plane.origin_m, R_0P=self.plane.R_0P,
        )  # fmt: skip
        return Path(path)

    def filled_depth_m(self) -> np.ndarray:
        """The depth map with every cell filled (``fill_unfelt``)."""
        return fill_unfelt(self.depth_m)

    def save_exports(self, folder: Path) -> None:
        """``touch_depth_map.npy`` with ``touch_surface.yaml``, and ``touch_map.ply``."""
        import trimesh
        import yaml

        depth = self.filled_depth_m()
        if not np.isfinite(depth).all():
            return  # nothing felt: no surface to export
        folder = Path(folder)
        np.save(folder / DEPTH_MAP_FILE, depth)
        rows, cols = depth.shape
        surface = {
            "kind": "heightmap", "file": DEPTH_MAP_FILE,
            "width_m": (cols - 1) * self.cell_m, "height_m": (rows - 1) * self.cell_m,
            "center_u_m": self.u0_m + 0.5 * cols * self.cell_m,
            "center_v_m": self.v0_m + 0.5 * rows * self.cell_m,
        }  # fmt: skip
        (folder / SURFACE_FILE).write_text(yaml.safe_dump({"surface": surface}, sort_keys=False))
        u = self.u0_m + (np.arange(cols) + 0.5) * self.cell_m
        v = self.v0_m + (np.arange(rows) + 0.5) * self.cell_m
        uu, vv = np.meshgrid(u, v)
        vertices_0 = self.plane.origin_m + np.stack([uu, vv, depth], axis=-1) @ self.plane.R_0P.T
        corner = (np.arange(rows - 1)[:, None] * cols + np.arange(cols - 1)[None, :]).ravel()
        faces = np.concatenate(
            [np.column_stack([corner, corner + 1, corner + cols]),
             np.column_stack([corner + 1, corner + cols + 1, corner + cols])]
        )  # fmt: skip
        trimesh.Trimesh(vertices_0.reshape(-1, 3), faces).export(folder / MESH_FILE)


def fill_unfelt(values: np.ndarray) -> np.ndarray:
    """A map's NaN (unfelt) cells filled: linear between felt cells, the nearest one beyond."""
    from scipy.interpolate import griddata
    from scipy.spatial import QhullError

    felt = np.isfinite(values)
    if felt.all() or not felt.any():
        return values
    grid = np.indices(values.shape)  # (2, rows, cols): row and column of every cell
    points = np.column_stack([grid[0][felt], grid[1][felt]])
    nearest = griddata(points, values[felt], (grid[0], grid[1]), method="nearest")
    try:
        filled = griddata(points, values[felt], (grid[0], grid[1]), method="linear")
    except QhullError:  # the felt cells lie on a line (a single pass): no triangles
        return np.asarray(nearest)
    return np.where(np.isfinite(filled), filled, nearest)


@kernel(
    args(
        "int64[:, ::1]", MAT, "float64[:, :, ::1]", MAT, MAT, VEC, MAT, "float64", "float64",
        "float64", VEC, VEC, "float64", "float64",
    ),
    inline=True,
)  # fmt: skip
def _fuse(
    count: np.ndarray, depth_sum: np.ndarray, normal_sum: np.ndarray, last_seen_s: np.ndarray,
    lag_max_s: np.ndarray, origin_0: np.ndarray, R_0P: np.ndarray, u0_m: float, v0_m: float,
    cell_m: float, point_0: np.ndarray, normal_0: np.ndarray, t_s: float, lag_s: float,
) -> None:  # fmt: skip
    """``TouchMap.add`` on its grids, in place: the point's plane coordinates pick the cell."""
    u, v, depth = mat_vec(R_0P.T, point_0 - origin_0)
    row = int((v - v0_m) // cell_m)
    col = int((u - u0_m) // cell_m)
    if not (0 <= row < count.shape[0] and 0 <= col < count.shape[1]):
        return
    count[row, col] += 1
    depth_sum[row, col] += depth
    normal_sum[row, col] += normal_0
    last_seen_s[row, col] = t_s
    lag_max_s[row, col] = max(lag_max_s[row, col], lag_s)


@kernel(
    args(
        "int64[:, ::1]", MAT, "float64[:, :, ::1]", MAT, MAT, VEC, MAT, "float64", "float64",
        "float64", VEC, MAT, "float64", "float64", "float64", "float64", "float64",
    ),
    inline=True,
)  # fmt: skip
def _fuse_felt(
    count: np.ndarray, depth_sum: np.ndarray, normal_sum: np.ndarray, last_seen_s: np.ndarray,
    lag_max_s: np.ndarray, origin_0: np.ndarray, R_0P: np.ndarray, u0_m: float, v0_m: float,
    cell_m: float, p_0S: np.ndarray, R_0S: np.ndarray, measured_n: float, setpoint_n: float,
    stiffness_n_m: float, t_s: float, lag_s: float,
) -> None:  # fmt: skip
    """``TouchMap.add_felt`` on its grids, in place."""
    z_0 = R_0S[:, 2]
    point_0 = touch_point_0(p_0S, z_0, measured_n, setpoint_n, stiffness_n_m)
    _fuse(count, depth_sum, normal_sum, last_seen_s, lag_max_s, origin_0, R_0P, u0_m, v0_m,
          cell_m, point_0, z_0, t_s, lag_s)  # fmt: skip
