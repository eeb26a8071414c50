"""The first job's touch map as the next job's coarse shape (issue 30, item 3; Sec. 3.2).

``prior.touch_map`` feeds an earlier run's learned normals forward to the moment loops. With
``prior.plan_from_touch_map`` the whole front is also planned from that map: its stations,
patch planes, approach and transfer depths come from the surface the pad felt, where it felt
it, and from the told shape (``prior.*`` or ``prior.scan``) farther off. The outline, the wash
line and the edge margin stay the told shape's: the map knows where the pad went, not where the
front ends.

The map's felt cells hold the surface at their felt points (the felt depth less the pad's
averaging of the curvature, ``planning.touch_map``) and its normal. At any (u, v) the shape is
the nearest felt cell's tangent plane, carried out to the point: linear along the felt slope, so
that the target's edges, half a pad beyond the outermost felt track, lean as the surface felt
there leans. Within ``EXTEND_M`` of a felt cell that is the shape; over the next ``FADE_M`` it
blends into the told shape. ``FELT_CLEARANCE_M`` covers what the map gets wrong (about a
millimetre RMS on the default front, a few at its edges and steps).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from cabclean.config import ConfigError, RegionConfig, TrialConfig
from cabclean.planning.touch_map import load_touch_map
from cabclean.prior import CoarsePoint, CoarseShape, Outline, ReferencePlane
from cabclean.prior_scan import fitted_patch_plane, front_shape

FELT_CLEARANCE_M = 0.005  # the true surface may lie this far in front of the felt one
EXTEND_M = 0.1  # the felt surface is carried this far from its nearest felt cell ...
FADE_M = 0.05  # ... and blends into the told shape over this much farther
SAME_PLANE_TOL = 1e-6  # the map's plane and the cab's agree to this (metres and unit axes)


@dataclass(frozen=True)
class FeltCells:
    """A touch map's felt cells on the cab's plane: the surface at their felt points."""

    uv_m: np.ndarray  # (k, 2) the felt points
    depth_m: np.ndarray  # (k,) the surface there, along the plane's normal
    slope: np.ndarray  # (k, 2) d depth / d(u, v) of the felt normal's tangent plane
    normal_0: np.ndarray  # (k, 3) world, into the surface
    tree: cKDTree


def felt_cells(path: Path, plane: ReferencePlane) -> FeltCells:
    """The felt cells of the touch map at ``path`` (a ``ConfigError`` names a file that is no
    map, has no felt cell or lies on another plane than ``plane``, the cab's)."""
    try:
        record = load_touch_map(path)
    except (OSError, ValueError, KeyError, TypeError, EOFError) as exc:
        raise ConfigError(f"prior.touch_map: cannot read '{path}' as a touch map ({exc})") from exc
    if not (
        np.allclose(record.R_0P, plane.R_0P, atol=SAME_PLANE_TOL)
        and np.allclose(record.origin_m, plane.origin_m, atol=SAME_PLANE_TOL)
    ):
        raise ConfigError(
            f"prior.plan_from_touch_map: the map '{path}' lies on another plane than the cab's: "
            "a whole-front job's touch map is needed (a patch's lies on its own plane)"
        )
    felt = (record.felt_count > 0) & np.isfinite(record.surface_depth_m)
    if not felt.any():
        raise ConfigError(f"prior.touch_map: '{path}' has no felt cell")
    normal_0 = record.normal_0[felt]
    normal_P = normal_0 @ plane.R_0P
    uv_m = record.felt_uv_m[felt]
    return FeltCells(
        uv_m, record.surface_depth_m[felt], -normal_P[:, :2] / normal_P[:, 2:], normal_0,
        cKDTree(uv_m),
    )  # fmt: skip


@dataclass(frozen=True)
class FeltPrior:
    """The told shape ``told`` with the touch map's felt surface in it (``CoarseShape``)."""

    told: CoarseShape
    felt: FeltCells

    @property
    def plane(self) -> ReferencePlane:
        return self.told.plane

    @property
    def wash_line_m(self) -> float:
        return self.told.wash_line_m

    @property
    def edge_margin_m(self) -> float:
        return self.told.edge_margin_m

    @property
    def clearance_m(self) -> float:
        return max(self.told.clearance_m, FELT_CLEARANCE_M)

    def point(self, u_m: npt.ArrayLike, v_m: npt.ArrayLike) -> CoarsePoint:
        """The nearest felt cell's tangent plane carried to (u, v), the told shape farther off
        (the module docstring)."""
        u, v = np.broadcast_arrays(np.asarray(u_m, dtype=float), np.asarray(v_m, dtype=float))
        told = self.told.point(u, v)
        uv_m = np.stack([u.reshape(-1), v.reshape(-1)], axis=-1)
        distance_m, nearest = self.felt.tree.query(uv_m)
        carried_m = self.felt.depth_m[nearest] + np.sum(
            self.felt.slope[nearest] * (uv_m - self.felt.uv_m[nearest]), axis=-1
        )
        weight = np.clip((EXTEND_M + FADE_M - distance_m) / FADE_M, 0.0, 1.0).reshape(u.shape)
        depth_m = weight * carried_m.reshape(u.shape) + (1.0 - weight) * told.depth_m
        felt_normal_0 = self.felt.normal_0[nearest].reshape(*u.shape, 3)
        normal_0 = weight[..., None] * felt_normal_0 + (1.0 - weight[..., None]) * told.normal_0
        normal_0 /= np.linalg.norm(normal_0, axis=-1, keepdims=True)
        plane = self.plane
        point_0 = plane.origin_m + np.stack([u, v, depth_m], axis=-1) @ plane.R_0P.T
        return CoarsePoint(depth_m, point_0, normal_0)

    def outline(self, top_m: float) -> Outline:
        return self.told.outline(top_m)

    def silhouette_uv_m(self, top_m: float) -> np.ndarray:
        return self.told.silhouette_uv_m(top_m)

    def patch_plane(self, area: RegionConfig) -> ReferencePlane:
        """The least-squares plane of the shape over ``area``, ``clearance_m`` in front of its
        nearest point (``prior_scan.fitted_patch_plane``)."""
        return fitted_patch_plane(self, area)


def planned_front(config: TrialConfig) -> CoarseShape:
    """The coarse front the whole job is planned on: ``prior_scan.front_shape``'s, with
    ``prior.touch_map``'s felt surface in it when ``prior.plan_from_touch_map`` is set."""
    told = front_shape(config)
    prior = config.prior
    if not prior.plan_from_touch_map:
        return told
    if prior.touch_map is None:
        raise ConfigError("prior.plan_from_touch_map: needs prior.touch_map, an earlier run's map")
    return FeltPrior(told, felt_cells(Path(prior.touch_map), told.plane))
