"""A scan or a mesh of the cab front as the prior (issue 30): the coarse shape it gives.

``prior.scan`` names a point cloud (PLY, XYZ text, NPY of shape (N, 3)) or a mesh (STL, OBJ,
PLY), in metres, in the world frame or in the frame ``prior.scan_pose`` puts in the world. From
it, on the cab's reference plane (``prior.vertical_plane``):

- **the depth map**: the points binned at ``SCAN_CELL_M`` in (u, v); per cell the centroid of
  its front layer (the points within ``FRONT_LAYER_M`` of the cell's nearest, so a mesh's back
  faces and stray points behind drop out); the centroids interpolated linearly onto the cells'
  centres (which fills the holes; the nearest centroid beyond them), smoothed by a Gaussian of
  ``SMOOTH_CELLS`` cells, and interpolated by a bicubic spline, whose slopes give the normals
  (``normalize(n - d_u e_u - d_v e_v)``, as the true surface's);
- **the silhouette**: per row of cells, the u-extent of its front layer's points, each end the
  median over ``SILHOUETTE_ROWS`` rows about it (a hole at the ends of a few rows, up to half
  that many, leaves it as it was; the front's own narrowing, over more rows, stays). The
  outline is the largest box inside it from the wash line down: the target area stays a
  rectangle;
- **the uncertainty** ``prior.scan_uncertainty_m``, else the larger of the ``SCATTER_QUANTILE``
  quantile of how far the front layer's points lie in front of the fitted map (the scan's
  noise) and the most a cell's centroid does (what the smoothing rounds off: a clean scan of
  the default cab's windscreen edge stands up to 6 mm in front of it);
- **each patch's plane**: the least-squares plane through the map over the patch's area, moved
  along its normal so the map lies at least the uncertainty behind it over the whole area. The
  map need not be convex, so nothing here assumes it is.

A mesh is sampled on its surface (``MESH_POINTS_PER_M2``) and binned as a cloud. Any bad file
is a one-line ConfigError naming ``prior.scan``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import numpy.typing as npt
from scipy import ndimage
from scipy.interpolate import RectBivariateSpline, griddata
from scipy.spatial.transform import Rotation

from cabclean.config import ConfigError, RegionConfig, TrialConfig
from cabclean.prior import (
    CoarsePoint,
    CoarseShape,
    Outline,
    ReferencePlane,
    front_prior,
    plane_through,
    vertical_plane,
)

SCAN_CELL_M = 0.025  # bin size of the depth map in u and v
FRONT_LAYER_M = 0.05  # a cell's points this far behind its nearest are another layer
SMOOTH_CELLS = 1.0  # standard deviation of the Gaussian smoothing, in cells
SILHOUETTE_ROWS = 9  # rows (22.5 cm) over which each end of the silhouette is a median
SCATTER_QUANTILE = 0.99  # of the points' stand-off in front of the map: the uncertainty
MIN_POINTS = 100
MESH_POINTS_PER_M2 = 40_000  # a mesh's surface sampled at about 5 mm
MAX_MESH_POINTS = 2_000_000
PLANE_SAMPLE_M = 0.005  # grid step over a patch's area, for its plane's fit and placement
POINT_CLOUD_SUFFIXES = (".npy", ".xyz", ".txt")
MESH_SUFFIXES = (".stl", ".obj", ".ply")
_KEY = "prior.scan"


def read_scan_points_0(path: Path, pose: tuple[float, ...] | None = None) -> np.ndarray:
    """The scan's points in the world frame, (N, 3); a mesh's sampled on its surface.

    ``pose`` is ``prior.scan_pose``: [x, y, z] m and [roll, pitch, yaw] deg (extrinsic x-y-z)
    of the scan's frame in the world. Rows that are not finite (a scanner's dropouts) are left
    out.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if not path.is_file():
        raise ConfigError(f"{_KEY}: no such file {path}")
    if suffix not in POINT_CLOUD_SUFFIXES + MESH_SUFFIXES:
        raise ConfigError(
            f"{_KEY}: '{path.name}' is neither a point cloud (.npy, .xyz, .txt, .ply) nor a mesh "
            "(.stl, .obj, .ply)"
        )
    try:
        points = _read_points(path, suffix)
    except ConfigError:
        raise
    except Exception as exc:  # numpy and trimesh raise many types for a bad file
        raise ConfigError(f"{_KEY}: cannot read '{path}' ({type(exc).__name__}: {exc})") from exc
    if points.ndim != 2 or points.shape[1] != 3:
        raise ConfigError(
            f"{_KEY}: '{path.name}' holds an array of shape {points.shape}; a point cloud is (N, 3)"
        )
    points = points[np.all(np.isfinite(points), axis=1)]
    if len(points) < MIN_POINTS:
        raise ConfigError(
            f"{_KEY}: '{path.name}' holds {len(points)} finite points, fewer than {MIN_POINTS}"
        )
    if pose is None:
        return points
    R = Rotation.from_euler("xyz", pose[3:], degrees=True).as_matrix()
    return np.asarray(points @ R.T + np.asarray(pose[:3], dtype=float))


def _read_points(path: Path, suffix: str) -> np.ndarray:
    if suffix == ".npy":
        raw = np.load(path, allow_pickle=False)
        if not (np.issubdtype(raw.dtype, np.integer) or np.issubdtype(raw.dtype, np.floating)):
            raise ConfigError(f"{_KEY}: '{path.name}' holds {raw.dtype}, not real numbers")
        return np.asarray(raw, dtype=float)
    if suffix in (".xyz", ".txt"):
        return np.atleast_2d(np.loadtxt(path, usecols=(0, 1, 2), comments="#"))
    import trimesh  # here, not above: 0.8 s of every run's start, and only a mesh needs it

    loaded = trimesh.load(path, force="mesh" if suffix != ".ply" else None)
    if isinstance(loaded, trimesh.PointCloud):
        return np.asarray(loaded.vertices, dtype=float)
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.vertices) == 0:
        raise ConfigError(f"{_KEY}: '{path.name}' holds no points or triangles")
    if len(loaded.faces) == 0:
        return np.asarray(loaded.vertices, dtype=float)
    count = int(min(max(loaded.area * MESH_POINTS_PER_M2, MIN_POINTS), MAX_MESH_POINTS))
    samples, _ = trimesh.sample.sample_surface(loaded, count, seed=0)
    return np.concatenate([np.asarray(loaded.vertices, dtype=float), samples])


@dataclass(frozen=True)
class ScanFit:
    """The scan on the reference plane: the smoothed depth map and the silhouette's rows."""

    u_axis_m: np.ndarray  # (n_u,) cell centres
    v_axis_m: np.ndarray  # (n_v,) cell centres
    depth_m: np.ndarray  # (n_v, n_u) smoothed, holes filled
    spline: RectBivariateSpline  # bicubic through ``depth_m``: rows v, columns u
    row_u_min_m: np.ndarray  # (n_v,) the silhouette's u-extent per row; NaN: no front there
    row_u_max_m: np.ndarray
    v_min_m: float  # the lowest point's height
    scatter_m: float  # how far the scan stands in front of the map (the module docstring)


def fit_scan(points_0: np.ndarray, plane: ReferencePlane, cell_m: float = SCAN_CELL_M) -> ScanFit:
    """The depth map, the silhouette and the scatter of a scan (the module docstring)."""
    u, v, depth = plane.to_plane(points_0).T
    u0_m, v0_m = float(u.min()), float(v.min())
    n_u = int((float(u.max()) - u0_m) / cell_m) + 1
    n_v = int((float(v.max()) - v0_m) / cell_m) + 1
    if min(n_u, n_v) < 4:
        raise ConfigError(
            f"{_KEY}: the scan spans {float(u.max()) - u0_m:.3f} m x {float(v.max()) - v0_m:.3f} "
            f"m on the reference plane, under 4 cells of {cell_m} m a side"
        )
    col = np.minimum(((u - u0_m) / cell_m).astype(int), n_u - 1)
    row = np.minimum(((v - v0_m) / cell_m).astype(int), n_v - 1)
    cell = row * n_u + col
    nearest = np.full(n_u * n_v, np.inf)
    np.minimum.at(nearest, cell, depth)
    front = depth <= nearest[cell] + FRONT_LAYER_M
    cell, u, v, depth, row = cell[front], u[front], v[front], depth[front], row[front]
    count = np.bincount(cell, minlength=n_u * n_v)
    held = count > 0
    centre_u, centre_v, centre_depth = (
        np.bincount(cell, x, minlength=n_u * n_v)[held] / count[held] for x in (u, v, depth)
    )
    u_axis = u0_m + (np.arange(n_u) + 0.5) * cell_m
    v_axis = v0_m + (np.arange(n_v) + 0.5) * cell_m
    gridded = _gridded(centre_u, centre_v, centre_depth, u_axis, v_axis)
    smooth = ndimage.gaussian_filter(gridded, SMOOTH_CELLS, mode="nearest")
    row_u_min = np.full(n_v, np.inf)
    row_u_max = np.full(n_v, -np.inf)
    np.minimum.at(row_u_min, row, u)
    np.maximum.at(row_u_max, row, u)
    empty = ~np.isfinite(row_u_min)
    row_u_min[empty], row_u_max[empty] = np.nan, np.nan
    row_u_min, row_u_max = _row_median(row_u_min), _row_median(row_u_max)
    spline = _spline(u_axis, v_axis, smooth)
    points_m = float(np.quantile(spline.ev(v, u) - depth, SCATTER_QUANTILE))
    cells_m = float(np.max(spline.ev(centre_v, centre_u) - centre_depth))
    scatter_m = max(points_m, cells_m, 0.0)
    return ScanFit(u_axis, v_axis, smooth, spline, row_u_min, row_u_max, v0_m, scatter_m)


def _row_median(values: np.ndarray) -> np.ndarray:
    """Each row's value the median of the ``SILHOUETTE_ROWS`` about it that have one (fewer at
    the ends); NaN where none has."""
    half = SILHOUETTE_ROWS // 2
    padded = np.pad(values, half, constant_values=np.nan)
    windows = np.lib.stride_tricks.sliding_window_view(padded, SILHOUETTE_ROWS)
    held = np.isfinite(windows).any(axis=1)
    medians = np.full(len(values), np.nan)
    medians[held] = np.nanmedian(windows[held], axis=1)
    return medians


def _gridded(
    u_m: np.ndarray, v_m: np.ndarray, depth_m: np.ndarray, u_axis: np.ndarray, v_axis: np.ndarray
) -> np.ndarray:
    """The cells' centroid depths on the grid's centres (rows v, columns u): linear between the
    centroids, the nearest one beyond them (holes and the edges are filled so)."""
    v_grid, u_grid = np.meshgrid(v_axis, u_axis, indexing="ij")
    known = (v_m, u_m)
    values = griddata(known, depth_m, (v_grid, u_grid), method="linear")
    beyond = np.isnan(values)
    values[beyond] = griddata(known, depth_m, (v_grid[beyond], u_grid[beyond]), method="nearest")
    return np.asarray(values)


def _spline(u_axis: np.ndarray, v_axis: np.ndarray, depth_m: np.ndarray) -> RectBivariateSpline:
    degree_v, degree_u = min(3, len(v_axis) - 1), min(3, len(u_axis) - 1)
    return RectBivariateSpline(v_axis, u_axis, depth_m, kx=degree_v, ky=degree_u, s=0)


@dataclass(frozen=True)
class ScanPrior:
    """The coarse shape of a scan (``CoarseShape``; the module docstring)."""

    plane: ReferencePlane
    fit: ScanFit
    wash_line_m: float
    edge_margin_m: float
    clearance_m: float  # the uncertainty: given, or the scan's scatter
    source: str  # the file, for messages

    def point(self, u_m: npt.ArrayLike, v_m: npt.ArrayLike) -> CoarsePoint:
        """The fitted map at (u, v), held at its edge beyond the scan."""
        u, v = np.broadcast_arrays(np.asarray(u_m, dtype=float), np.asarray(v_m, dtype=float))
        fit, spline = self.fit, self.fit.spline
        u_in = np.clip(u, fit.u_axis_m[0], fit.u_axis_m[-1])
        v_in = np.clip(v, fit.v_axis_m[0], fit.v_axis_m[-1])
        depth_m = np.asarray(spline.ev(v_in, u_in))
        slope_u = np.asarray(spline.ev(v_in, u_in, dy=1))
        slope_v = np.asarray(spline.ev(v_in, u_in, dx=1))
        normal_P = np.stack([-slope_u, -slope_v, np.ones_like(u)], axis=-1)
        normal_P /= np.linalg.norm(normal_P, axis=-1, keepdims=True)
        point_0 = self.plane.origin_m + np.stack([u, v, depth_m], axis=-1) @ self.plane.R_0P.T
        return CoarsePoint(depth_m, point_0, normal_P @ self.plane.R_0P.T)

    def outline(self, top_m: float) -> Outline:
        """The largest box inside the silhouette from ``top_m`` down (the module docstring)."""
        fit = self.fit
        half_m = 0.5 * (fit.v_axis_m[1] - fit.v_axis_m[0])
        lows = fit.v_axis_m - half_m
        lows[0] = fit.v_min_m
        best: tuple[float, float, float, float] | None = None  # area, u_min, u_max, bottom
        for k in np.flatnonzero(lows < top_m):
            rows = slice(k, int(np.searchsorted(lows, top_m)))
            u_min_m = float(np.max(fit.row_u_min_m[rows]))
            u_max_m = float(np.min(fit.row_u_max_m[rows]))
            if not u_max_m > u_min_m:  # NaN too: a row without the front
                continue
            area_m2 = (u_max_m - u_min_m) * (top_m - float(lows[k]))
            if best is None or area_m2 > best[0]:
                best = (area_m2, u_min_m, u_max_m, float(lows[k]))
        if best is None:
            raise ConfigError(
                f"{_KEY}: the scan '{self.source}' holds no front below the wash line "
                f"({top_m:.3f} m)"
            )
        return Outline(best[1], best[2], best[3], _KEY, _KEY)

    def silhouette_uv_m(self, top_m: float) -> np.ndarray:
        """The silhouette's left side down, its bottom row, its right side up, below ``top_m``."""
        fit = self.fit
        rows = np.flatnonzero(np.isfinite(fit.row_u_min_m) & (fit.v_axis_m <= top_m))
        if len(rows) == 0:
            return np.empty((0, 2))
        v_m = fit.v_axis_m[rows]
        left = np.column_stack([fit.row_u_min_m[rows], v_m])[::-1]
        right = np.column_stack([fit.row_u_max_m[rows], v_m])
        return np.concatenate([left, right])

    def patch_plane(self, area: RegionConfig) -> ReferencePlane:
        """The least-squares plane through the map over ``area``, ``clearance_m`` in front of
        the map's nearest point along its normal there (``fitted_patch_plane``)."""
        return fitted_patch_plane(self, area)


def fitted_patch_plane(shape: CoarseShape, area: RegionConfig) -> ReferencePlane:
    """The least-squares plane through ``shape`` over ``area`` (sampled ``PLANE_SAMPLE_M``
    apart), ``shape.clearance_m`` in front of the shape's nearest point along its normal."""
    along_u = math.ceil((area.u_max_m - area.u_min_m) / PLANE_SAMPLE_M) + 1
    along_v = math.ceil((area.v_max_m - area.v_min_m) / PLANE_SAMPLE_M) + 1
    u_grid, v_grid = np.meshgrid(
        np.linspace(area.u_min_m, area.u_max_m, along_u),
        np.linspace(area.v_min_m, area.v_max_m, along_v),
    )
    u, v = u_grid.ravel(), v_grid.ravel()
    sampled = shape.point(u, v)
    design = np.column_stack([np.ones_like(u), u, v])
    (_, slope_u, slope_v), *_ = np.linalg.lstsq(design, sampled.depth_m, rcond=None)
    normal_P = np.array([-slope_u, -slope_v, 1.0]) / math.hypot(slope_u, slope_v, 1.0)
    normal_0 = shape.plane.R_0P @ normal_P
    centre = shape.point(0.5 * (area.u_min_m + area.u_max_m), 0.5 * (area.v_min_m + area.v_max_m))
    behind_m = (sampled.point_0 - centre.point_0) @ normal_0
    origin_0 = centre.point_0 + (float(behind_m.min()) - shape.clearance_m) * normal_0
    return plane_through(shape.plane, origin_0, normal_0)


@lru_cache(maxsize=4)
def _scan_fit(path: Path, pose: tuple[float, ...] | None, mtime_ns: int) -> ScanFit:
    """``fit_scan`` of a file, once per file version and pose."""
    return fit_scan(read_scan_points_0(path, pose), vertical_plane())


def scan_prior(config: TrialConfig) -> ScanPrior:
    """The coarse shape of ``prior.scan`` (which must be given) on the world's reference plane."""
    p = config.prior
    assert p.scan is not None, "scan_prior needs prior.scan"
    path = Path(p.scan)
    try:
        mtime_ns = path.stat().st_mtime_ns
    except OSError as exc:
        raise ConfigError(f"{_KEY}: no such file {path}") from exc
    pose = None if p.scan_pose is None else tuple(float(x) for x in p.scan_pose)
    fit = _scan_fit(path, pose, mtime_ns)
    clearance_m = fit.scatter_m if p.scan_uncertainty_m is None else p.scan_uncertainty_m
    return ScanPrior(
        vertical_plane(), fit, config.surface.wash_line_m, p.edge_margin_m, clearance_m, path.name
    )


def front_shape(config: TrialConfig) -> CoarseShape:
    """The coarse front the planner is told: the scan's if ``prior.scan`` names one, else the
    closed form of ``prior.*`` (``prior.front_prior``)."""
    return front_prior(config) if config.prior.scan is None else scan_prior(config)
