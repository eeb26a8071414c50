"""A touch map read back as the surface ahead of the pad, and the motion it gives (issue 15).

``load_learned_surface`` turns a ``touch_map.npz`` (``planning.touch_map``) into a surface: per
cell the depth the pad's centre felt and the normal its tool axis held with the moments nulled,
which is the normal of the plane a flat pad rests on there (within 0.2 deg mean of the true
fitted plane on the default patch, against 2-4 deg for planes fitted to the felt depths: the
tracks lie 8 cm apart, too sparse to fit). The cells between the tracks are filled linearly
(``touch_map.fill_unfelt``), and a cell is known within ``KNOWN_DISTANCE_M`` of a felt one.

``surface_ahead`` carries a patch's raster onto that surface before the sweep: the reference
point ``r(t + lead)`` on the patch's plane, moved along the plane's normal onto the learned
surface, gives the normal ``N(t)`` there every ``AHEAD_STEP_S``. The lead
(``control.learned_normal_lead_s``) makes up for the moment loop's lag, which the map's normals
carry from the run that learned them and the law adds again (on the default front at 0.2 m/s,
the max tilt at the windscreen recess's edge: 3.22 deg with no lead, 2.23 with 30 ms, 2.52
with 60 ms). Smoothed over ``AHEAD_SMOOTHING_S`` and differentiated, the normal gives the turn
of the surface under the pad: ``w = N x N'`` and ``w'``. Where the map is unknown its weight
fades to zero over the same smoothing, and the law is today's.

The felt depth is not fed forward: its rate along the tool axis, tried as the force loop's
reference, raised the true force's spread on the default patch (1.12 -> 1.49 % at 0.1 m/s;
2.91 -> 3.09 % at 0.3 m/s with 1 N of noise), as the felt depths carry the pad's uneven squash
from cell to cell.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np
from scipy.ndimage import distance_transform_edt, gaussian_filter1d, map_coordinates

from cabclean.config import ConfigError
from cabclean.control.hybrid import SurfaceMotion
from cabclean.planning.projection import MIN_NORMAL_ALIGNMENT
from cabclean.planning.raster import RasterPlan
from cabclean.planning.touch_map import fill_unfelt, load_touch_map
from cabclean.prior import ReferencePlane

KNOWN_DISTANCE_M = 0.05  # a cell this near a felt one is known (passes lie 8 cm apart)
AHEAD_STEP_S = 0.002  # time step of the surface's motion along a raster
AHEAD_SMOOTHING_S = 0.015  # standard deviation of the Gaussian smoothing before differencing
_PROJECTION_ITERATIONS = 4  # fixed-point steps from the patch's plane onto the learned surface


class LearnedSurface(NamedTuple):
    """Depth and normal per map cell, on the grid of the map's plane (rows v, cols u)."""

    plane: ReferencePlane
    u0_m: float
    v0_m: float
    cell_m: float
    depth_m: np.ndarray  # (rows, cols) along the plane's normal
    normal_P: np.ndarray  # (rows, cols, 3) unit normal into the surface, plane axes
    known: np.ndarray  # (rows, cols) float: 1 near a felt cell, else 0

    def depth_at(self, u_m: np.ndarray, v_m: np.ndarray) -> np.ndarray:
        """Depth at plane coordinates, linear between cell centres (the edge's beyond)."""
        return self._at(self.depth_m, u_m, v_m, "nearest")

    def normal_at(self, u_m: np.ndarray, v_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World unit normals and known-ness (0 off the grid) at plane coordinates."""
        normal_P = np.stack(
            [self._at(self.normal_P[..., k], u_m, v_m, "nearest") for k in range(3)], axis=-1
        )
        normal_P /= np.linalg.norm(normal_P, axis=-1, keepdims=True)
        return normal_P @ self.plane.R_0P.T, self._at(self.known, u_m, v_m, "constant")

    def _at(self, field: np.ndarray, u_m: np.ndarray, v_m: np.ndarray, mode: str) -> np.ndarray:
        rows = (v_m - self.v0_m) / self.cell_m - 0.5  # cell centres at whole indices
        cols = (u_m - self.u0_m) / self.cell_m - 0.5
        return np.asarray(map_coordinates(field, np.stack([rows, cols]), order=1, mode=mode))


def load_learned_surface(path: Path) -> LearnedSurface:
    """The surface a touch map holds (see the module docstring)."""
    try:
        record = load_touch_map(path)
    except (OSError, ValueError, KeyError, TypeError, EOFError) as exc:
        raise ConfigError(f"prior.touch_map: cannot read '{path}' as a touch map ({exc})") from exc
    depth, felt = record.depth_m, record.felt_count > 0
    if depth.ndim != 2 or felt.shape != depth.shape or record.normal_0.shape != (*depth.shape, 3):
        raise ConfigError(f"prior.touch_map: '{path}' has grids of unequal shapes")
    if not felt.any():
        raise ConfigError(f"prior.touch_map: '{path}' has no felt cell")
    plane = ReferencePlane(record.origin_m, record.R_0P)
    normal_P = record.normal_0 @ plane.R_0P
    filled_normal_P = np.stack([fill_unfelt(normal_P[..., k]) for k in range(3)], axis=-1)
    known = distance_transform_edt(~felt) * record.cell_m <= KNOWN_DISTANCE_M
    return LearnedSurface(
        plane, record.u0_m, record.v0_m, record.cell_m, fill_unfelt(depth), filled_normal_P,
        known.astype(float),
    )  # fmt: skip


class SurfaceAhead(NamedTuple):
    """The learned surface's normal and turn under a raster's reference, every ``step_s``."""

    step_s: float
    w_0: np.ndarray  # (k, 3) rad/s
    alpha_0: np.ndarray  # (k, 3) rad/s^2
    normal_0: np.ndarray  # (k, 3)
    weight: np.ndarray  # (k,) how well the map knows the surface there, in [0, 1]

    def at(self, t_s: float) -> SurfaceMotion:
        """The surface at ``t_s`` into the sweep (the nearest sample; unknown past the end)."""
        k = round(t_s / self.step_s)
        if not 0 <= k < len(self.w_0):
            zero = np.zeros(3)
            return SurfaceMotion(zero, zero, self.normal_0[-1], 0.0)
        return SurfaceMotion(self.w_0[k], self.alpha_0[k], self.normal_0[k], float(self.weight[k]))


def surface_ahead(
    surface: LearnedSurface, plane: ReferencePlane, raster: RasterPlan, lead_s: float = 0.0
) -> SurfaceAhead | None:
    """The surface under ``raster`` on ``plane``, ``lead_s`` ahead of the reference (None if it
    never meets the map)."""
    times_s = np.arange(0.0, raster.duration_s + AHEAD_STEP_S, AHEAD_STEP_S)
    uv_m = np.array([raster.sample(float(t) + lead_s).uv_m for t in times_s])
    r_0 = plane.origin_m + uv_m @ plane.R_0P[:, :2].T
    normal_0, known = _normals_under(surface, r_0, plane.normal)
    if not known.any():
        return None
    sigma = AHEAD_SMOOTHING_S / AHEAD_STEP_S
    weight = gaussian_filter1d(known, sigma, mode="nearest")
    normal_0 = gaussian_filter1d(normal_0, sigma, axis=0, mode="nearest")
    normal_0 /= np.linalg.norm(normal_0, axis=1, keepdims=True)
    w_0 = np.cross(normal_0, np.gradient(normal_0, AHEAD_STEP_S, axis=0))
    return SurfaceAhead(AHEAD_STEP_S, w_0, np.gradient(w_0, AHEAD_STEP_S, axis=0), normal_0, weight)


def _normals_under(
    surface: LearnedSurface, r_0: np.ndarray, n_0: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The learned normals where the lines ``r + s n`` meet the surface, and their known-ness."""
    map_plane = surface.plane
    alignment = max(float(n_0 @ map_plane.normal), MIN_NORMAL_ALIGNMENT)
    point_0 = r_0.copy()
    for _ in range(_PROJECTION_ITERATIONS):
        u, v, depth = map_plane.to_plane(point_0).T
        point_0 = point_0 + ((surface.depth_at(u, v) - depth) / alignment)[:, None] * n_0
    u, v, _ = map_plane.to_plane(point_0).T
    return surface.normal_at(u, v)
