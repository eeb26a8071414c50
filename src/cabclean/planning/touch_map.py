"""The surface learned by touch: points and normals felt by the pad, fused on a grid (issue 15).

While the pad sweeps in contact with its moments nulled, it lies flat on the surface: the tool
axis is the normal of the plane under the pad, and the pad face, squashed by the measured force
over the pad's stiffness, lies on that plane. ``touch_point_0`` gives that point from the
robot's own signals (S placed by the set point's squash, moved by the measured force's
difference); a ``TouchMap`` fuses points and normals on a grid over a plane: per cell the mean
felt point (u, v and the depth along the plane's normal), the mean normal, the count, the time
last seen and the largest lag felt there (``planning.pace``: how far the pad's tilt trailed the
surface's turn). No simulator is involved.

The pad's squash is the mean of its cells', so its centre feels the mean depth under its cells:
where the surface curves, not the surface at the centre. On a surface of principal curvatures
k1, k2 the mean of a flat pad's cells lies ``m2 (k1 + k2) / 2`` beyond the surface at its centre
along the tool axis, ``m2`` the mean square offset of the cells from the pad's centre along
either face axis (``ToolModel.pad_spread_m2``; 0.8 cm^2 for 5 x 5 cells 2 cm apart), as
``d(r) = d(0) + (k1 x^2 + k2 y^2) / 2`` in the tangent plane. ``k1 + k2`` is minus the
divergence of the unit normal's tangential part (the normal into the surface), which the felt
normals give from cell to cell (``pad_averaging_m``). ``surface_depth_m`` is the felt depth
less that, along the plane's normal: the surface at the cell's felt point, where the map is
judged (``metrics.touch``). On the default patch the headlight dome's cap (k1 + k2 about 10 /m)
is felt 4.3 mm too deep.

``touch_map.npz`` holds ``depth_m`` (the felt depth: the plane under the pad),
``surface_depth_m`` (the surface's), ``felt_uv_m`` (rows, cols, 2: the mean felt point's u and
v), ``normal_0`` (rows up v, columns across u), ``count``, ``last_seen_s``, ``lag_s``, the grid's
``u0_m``, ``v0_m``, ``cell_m`` and the plane's ``origin_m``, ``R_0P``; cells never touched hold
NaN depths, point and normal, a count of 0 and a lag of 0 (infinite on a panel gap the robot
was told of, ``TouchMap.mark_gaps``). ``save_exports`` also writes the surface
as a depth map at the cells' centres (``touch_depth_map.npy``: each felt cell's surface depth
carried from its felt point to its centre along the felt normal's slopes, the cells between
the felt ones filled by linear interpolation and the rest by the nearest felt one) with
``touch_surface.yaml``, the ``surface`` keys that make it the true surface of a trial
(``kind: heightmap``), and as a PLY mesh of the same grid (``touch_map.ply``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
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


@kernel(inline=True)
def cell_window(
    centre_uv_m: np.ndarray, reach_m: float, u0_m: float, v0_m: float, cell_m: float,
    rows: int, cols: int,
) -> tuple[int, int, int, int]:  # fmt: skip
    """The rows ``[row_0, row_1)`` and columns ``[col_0, col_1)`` of a grid of ``cell_m``
    cells from (``u0_m``, ``v0_m``) whose centres may lie within ``reach_m`` of
    ``centre_uv_m`` along both of its axes, clipped to its ``rows`` x ``cols``."""
    row_0 = max(int((centre_uv_m[1] - reach_m - v0_m) / cell_m), 0)
    row_1 = min(int((centre_uv_m[1] + reach_m - v0_m) / cell_m) + 1, rows)
    col_0 = max(int((centre_uv_m[0] - reach_m - u0_m) / cell_m), 0)
    col_1 = min(int((centre_uv_m[0] + reach_m - u0_m) / cell_m) + 1, cols)
    return row_0, row_1, col_0, col_1


class TouchMapRecord(NamedTuple):
    """``touch_map.npz`` as read back."""

    depth_m: np.ndarray  # (rows v, cols u) felt, NaN where never felt
    normal_0: np.ndarray  # (rows, cols, 3)
    felt_count: np.ndarray  # (rows, cols) samples fused per cell
    u0_m: float
    v0_m: float
    cell_m: float
    origin_m: np.ndarray
    R_0P: np.ndarray
    lag_s: np.ndarray  # (rows, cols) the largest felt lag, 0 where never felt
    surface_depth_m: np.ndarray  # (rows, cols) the surface's at the felt point
    felt_uv_m: np.ndarray  # (rows, cols, 2) the mean felt point's u, v


def load_touch_map(path: Path) -> TouchMapRecord:
    """Read ``touch_map.npz``: OSError, ValueError, KeyError, TypeError or EOFError when the
    file is no such map (a ``.npy`` array, another archive, an empty file). An older map
    without lags has none; without surface depths and felt points, its felt depths at the cells'
    centres."""
    with np.load(path) as data:
        depth_m = np.asarray(data["depth_m"], dtype=float)
        cell_m, u0_m, v0_m = float(data["cell_m"]), float(data["u0_m"]), float(data["v0_m"])
        lag_s = data["lag_s"] if "lag_s" in data else np.zeros_like(depth_m)
        surface_m = data.get("surface_depth_m", depth_m)
        if "felt_uv_m" in data:
            felt_uv_m = np.asarray(data["felt_uv_m"], dtype=float)
        else:
            felt_uv_m = np.where(np.isfinite(depth_m)[..., None], _centres_uv_m(
                depth_m.shape, u0_m, v0_m, cell_m), np.nan)  # fmt: skip
        return TouchMapRecord(
            depth_m, np.asarray(data["normal_0"], dtype=float), np.asarray(data["count"]),
            u0_m, v0_m, cell_m, np.asarray(data["origin_m"]), np.asarray(data["R_0P"]),
            np.asarray(lag_s, dtype=float), np.asarray(surface_m, dtype=float), felt_uv_m,
        )  # fmt: skip


class TouchGrids(NamedTuple):
    """A touch map's grids and where they lie, in the order ``fuse_felt`` takes them: the
    arrays are the map's own, which a compiled step fuses into in place (``sim.fast_sweep``)."""

    felt_count: np.ndarray  # (rows, cols) int64 points fused per cell
    point_sum: np.ndarray  # (rows, cols, 3) felt points' u, v, depth on the plane, summed
    normal_sum: np.ndarray  # (rows, cols, 3)
    last_seen_s: np.ndarray  # (rows, cols)
    lag_s: np.ndarray  # (rows, cols) the largest lag felt
    origin_m: np.ndarray  # (3,) the plane's
    R_0P: np.ndarray  # (3, 3)
    u0_m: float
    v0_m: float
    cell_m: float


class TouchMap:
    """Depths and normals felt on a grid of ``cell_m`` over ``region`` of ``plane`` by a pad
    whose cells spread ``pad_spread_m2`` (``ToolModel.pad_spread_m2``; 0: a point probe)."""

    def __init__(
        self,
        plane: ReferencePlane,
        region: RegionConfig,
        cell_m: float = TOUCH_CELL_M,
        pad_spread_m2: float = 0.0,
    ) -> None:
        self.plane, self.cell_m, self.pad_spread_m2 = plane, cell_m, pad_spread_m2
        self.u0_m, self.v0_m = region.u_min_m, region.v_min_m
        shape = (
            int(np.ceil((region.v_max_m - region.v_min_m) / cell_m - 1e-9)),
            int(np.ceil((region.u_max_m - region.u_min_m) / cell_m - 1e-9)),
        )
        self.count = np.zeros(shape, dtype=np.int64)
        self._point_sum = np.zeros((*shape, 3))  # felt points' u, v, depth on the plane
        self._normal_sum = np.zeros((*shape, 3))
        self.last_seen_s = np.full(shape, np.nan)
        self.lag_s = np.zeros(shape)

    def mark_gaps(self, u_m: Iterable[float], v_m: Iterable[float]) -> None:
        """Mark panel gaps known before any touch (vertical at ``u_m``, horizontal at ``v_m``)
        as edges: the cells they cross hold an infinite lag, as if felt before the job began,
        so a pass slows across them from its first (``planning.pace``)."""
        rows, cols = self.count.shape
        for u in u_m:
            col = math.floor((u - self.u0_m) / self.cell_m)
            if 0 <= col < cols:
                self.lag_s[:, col] = np.inf
        for v in v_m:
            row = math.floor((v - self.v0_m) / self.cell_m)
            if 0 <= row < rows:
                self.lag_s[row, :] = np.inf

    def mark_edge(self, points_0: np.ndarray) -> None:
        """Mark the cells under ``points_0`` (k, 3; world) as edges, as ``mark_gaps`` does: a
        gap felt ahead of the pad (``planning.gap_feel``); points off the grid are left out."""
        uv_m = self.plane.to_plane(points_0)[:, :2]
        rows = np.floor((uv_m[:, 1] - self.v0_m) / self.cell_m).astype(np.int64)
        cols = np.floor((uv_m[:, 0] - self.u0_m) / self.cell_m).astype(np.int64)
        n_rows, n_cols = self.count.shape
        inside = (rows >= 0) & (rows < n_rows) & (cols >= 0) & (cols < n_cols)
        self.lag_s[rows[inside], cols[inside]] = np.inf

    def add(
        self, point_0: np.ndarray, normal_0: np.ndarray, t_s: float, lag_s: float = 0.0
    ) -> None:
        """Fuse one felt point and normal (world frame) and the lag felt there; points off the
        grid are left out."""
        _fuse(
            self.count, self._point_sum, self._normal_sum, self.last_seen_s, self.lag_s,
            self.plane.origin_m, self.plane.R_0P, self.u0_m, self.v0_m, self.cell_m,
            point_0, normal_0, t_s, lag_s,
        )  # fmt: skip

    def add_felt(
        self, p_0S: np.ndarray, R_0S: np.ndarray, measured_n: float, setpoint_n: float,
        stiffness_n_m: float, t_s: float, lag_s: float,
    ) -> None:  # fmt: skip
        """Fuse what the pad feels: the point ``touch_point_0`` gives, the tool axis its normal,
        and the lag (``planning.pace.felt_lag_s``)."""
        fuse_felt(
            self.count, self._point_sum, self._normal_sum, self.last_seen_s, self.lag_s,
            self.plane.origin_m, self.plane.R_0P, self.u0_m, self.v0_m, self.cell_m,
            p_0S, R_0S, measured_n, setpoint_n, stiffness_n_m, t_s, lag_s,
        )  # fmt: skip

    @property
    def grids(self) -> TouchGrids:
        """The map's own grids, for a kernel that fuses into them (``fuse_felt``)."""
        plane = self.plane
        return TouchGrids(
            self.count, self._point_sum, self._normal_sum, self.last_seen_s, self.lag_s,
            plane.origin_m, plane.R_0P, self.u0_m, self.v0_m, self.cell_m,
        )  # fmt: skip

    @property
    def felt_point_m(self) -> np.ndarray:
        """Mean felt point per cell on the plane: u, v, depth (rows, cols, 3; NaN unfelt)."""
        count = self.count[..., None]
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(count > 0, self._point_sum / count, np.nan)

    @property
    def depth_m(self) -> np.ndarray:
        """Mean felt depth along the plane's normal per cell (NaN where never touched)."""
        return self.felt_point_m[..., 2]

    @property
    def surface_depth_m(self) -> np.ndarray:
        """The surface's depth at each cell's felt point (``pad_averaging_m`` taken off)."""
        normal_P = self.normal_0 @ self.plane.R_0P
        averaging_m = pad_averaging_m(
            normal_P, self.felt_point_m[..., :2], self.cell_m, self.pad_spread_m2
        )
        return self.depth_m - averaging_m

    @property
    def normal_0(self) -> np.ndarray:
        """Mean felt normal per cell, unit length (NaN where never touched)."""
        length = np.linalg.norm(self._normal_sum, axis=-1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(length > 0, self._normal_sum / length, np.nan)

    def save(self, path: Path) -> Path:
        """``touch_map.npz`` (see the module docstring)."""
        np.savez_compressed(
            path, depth_m=self.depth_m, surface_depth_m=self.surface_depth_m,
            felt_uv_m=self.felt_point_m[..., :2], normal_0=self.normal_0, count=self.count,
            last_seen_s=self.last_seen_s, lag_s=self.lag_s, u0_m=self.u0_m, v0_m=self.v0_m,
            cell_m=self.cell_m, origin_m=self.plane.origin_m, R_0P=self.plane.R_0P,
        )  # fmt: skip
        return Path(path)

    def filled_depth_m(self) -> np.ndarray:
        """The surface's depth at every cell's centre: a felt cell's carried from its felt
        point along the felt normal's slopes, the rest filled (``fill_unfelt``)."""
        normal_P = self.normal_0 @ self.plane.R_0P
        slopes = -normal_P[..., :2] / normal_P[..., 2:]  # d depth / d(u, v)
        centres = _centres_uv_m(self.count.shape, self.u0_m, self.v0_m, self.cell_m)
        offset_m = centres - self.felt_point_m[..., :2]
        return fill_unfelt(self.surface_depth_m + np.sum(slopes * offset_m, axis=-1))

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
        trimesh.Trimesh(vertices_0.reshape(-1, 3), grid_faces(rows, cols)).export(
            folder / MESH_FILE
        )


def grid_faces(rows: int, cols: int) -> np.ndarray:
    """Two triangles a square of a grid of ``rows`` x ``cols`` vertices numbered row by row
    (F, 3), each turned the same way."""
    corner = (np.arange(rows - 1)[:, None] * cols + np.arange(cols - 1)[None, :]).ravel()
    return np.concatenate(
        [np.column_stack([corner, corner + 1, corner + cols]),
         np.column_stack([corner + 1, corner + cols + 1, corner + cols])]
    )  # fmt: skip


def _centres_uv_m(shape: tuple[int, ...], u0_m: float, v0_m: float, cell_m: float) -> np.ndarray:
    """The cells' centres (u, v) on the plane, shape (rows, cols, 2)."""
    rows, cols = np.indices(shape[:2])
    return np.stack([u0_m + (cols + 0.5) * cell_m, v0_m + (rows + 0.5) * cell_m], axis=-1)


def pad_averaging_m(
    normal_P: np.ndarray, felt_uv_m: np.ndarray, step_m: float, pad_spread_m2: float
) -> np.ndarray:
    """How much deeper along the plane's normal a flat pad feels each cell than the surface at
    its felt point (module docstring): ``m2 (k1 + k2) / 2`` over the normal's part along the
    plane's normal. ``normal_P``: the felt normals in plane axes (rows, cols, 3; NaN unfelt),
    ``felt_uv_m`` the felt points (rows, cols, 2).

    ``k1 + k2`` is minus the divergence of the normals' (u, v) parts, interpolated linearly
    between the felt points and differenced ``step_m`` either side of each (one-sided at the
    felt area's edge, 0 where neither side lies in it). Felt points on a single line span no
    triangle to interpolate in: no curvature is taken off.
    """
    from scipy.interpolate import LinearNDInterpolator
    from scipy.spatial import QhullError

    felt = np.isfinite(normal_P[..., 2])
    averaging_m = np.full(felt.shape, np.nan)
    sites_m, parts = felt_uv_m[felt], normal_P[felt][:, :2]
    try:
        interpolate = LinearNDInterpolator(sites_m, parts)
    except (QhullError, ValueError):  # on a line, or too few points
        averaging_m[felt] = 0.0
        return averaging_m
    divergence = np.zeros(len(sites_m))
    for k, step in enumerate(np.eye(2) * step_m):  # d n_u / du, then d n_v / dv
        ahead = interpolate(sites_m + step)[:, k]
        behind = interpolate(sites_m - step)[:, k]
        one_sided = np.where(np.isfinite(ahead), ahead - parts[:, k], parts[:, k] - behind)
        central = 0.5 * (ahead - behind)
        rise = np.where(np.isfinite(ahead) & np.isfinite(behind), central, one_sided)
        divergence += np.nan_to_num(rise) / step_m
    averaging_m[felt] = 0.5 * pad_spread_m2 * -divergence / normal_P[felt][:, 2]
    return averaging_m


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
        "int64[:, ::1]", "float64[:, :, ::1]", "float64[:, :, ::1]", MAT, MAT, VEC, MAT,
        "float64", "float64", "float64", VEC, VEC, "float64", "float64",
    ),
    inline=True,
)  # fmt: skip
def _fuse(
    count: np.ndarray, point_sum: np.ndarray, normal_sum: np.ndarray, last_seen_s: np.ndarray,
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
    point_sum[row, col, 0] += u
    point_sum[row, col, 1] += v
    point_sum[row, col, 2] += depth
    normal_sum[row, col] += normal_0
    last_seen_s[row, col] = t_s
    lag_max_s[row, col] = max(lag_max_s[row, col], lag_s)


@kernel(
    args(
        "int64[:, ::1]", "float64[:, :, ::1]", "float64[:, :, ::1]", MAT, MAT, VEC, MAT,
        "float64", "float64", "float64", VEC, MAT, "float64", "float64", "float64", "float64",
        "float64",
    ),
)  # fmt: skip
def fuse_felt(
    count: np.ndarray, point_sum: np.ndarray, normal_sum: np.ndarray, last_seen_s: np.ndarray,
    lag_max_s: np.ndarray, origin_0: np.ndarray, R_0P: np.ndarray, u0_m: float, v0_m: float,
    cell_m: float, p_0S: np.ndarray, R_0S: np.ndarray, measured_n: float, setpoint_n: float,
    stiffness_n_m: float, t_s: float, lag_s: float,
) -> None:  # fmt: skip
    """``TouchMap.add_felt`` on its grids, in place."""
    z_0 = R_0S[:, 2]
    point_0 = touch_point_0(p_0S, z_0, measured_n, setpoint_n, stiffness_n_m)
    _fuse(count, point_sum, normal_sum, last_seen_s, lag_max_s, origin_0, R_0P, u0_m, v0_m,
          cell_m, point_0, z_0, t_s, lag_s)  # fmt: skip
