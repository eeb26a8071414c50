"""The first job's touch map as the next job's coarse shape (issue 30, item 3; Sec. 3.2).

``prior.touch_map`` feeds an earlier run's learned normals forward to the moment loops. With
``prior.plan_from_touch_map`` the whole front is also planned from that map: its stations,
patch planes, approach and transfer depths come from the surface the pad felt, where it felt
it, and from the told shape (``prior.*`` or ``prior.scan``) elsewhere. The outline, the wash
line and the edge margin stay the told shape's: the map knows where the pad went, not where the
front ends.

The felt depth is the plane under the pad at its centre (``planning.learned_surface``), within
about a millimetre of the truth on the default front but up to 4.3 mm deep on the headlight
domes, where a flat pad bridges the curve; ``FELT_CLEARANCE_M`` covers that. Within
``KNOWN_DISTANCE_M`` of a felt cell the map's depth and normal are taken whole, beyond it the
told shape's, and between the two they blend by the map's known-ness (linear across a cell).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from cabclean.config import ConfigError, RegionConfig, TrialConfig
from cabclean.planning.learned_surface import LearnedSurface, load_learned_surface
from cabclean.prior import CoarsePoint, CoarseShape, Outline, ReferencePlane
from cabclean.prior_scan import fitted_patch_plane, front_shape

FELT_CLEARANCE_M = 0.005  # the true surface may lie this far in front of the felt one
SAME_PLANE_TOL = 1e-6  # the map's plane and the cab's agree to this (metres and unit axes)


@dataclass(frozen=True)
class FeltPrior:
    """The told shape ``told`` with the touch map's felt surface in it (``CoarseShape``)."""

    told: CoarseShape
    felt: LearnedSurface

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
        """The felt surface where the map knows it, the told shape beyond, blended between."""
        u, v = np.broadcast_arrays(np.asarray(u_m, dtype=float), np.asarray(v_m, dtype=float))
        told = self.told.point(u, v)
        flat_u, flat_v = u.reshape(-1), v.reshape(-1)  # the map's lookups take 1-D arrays
        felt_normal_0, known = self.felt.normal_at(flat_u, flat_v)
        felt_normal_0 = felt_normal_0.reshape(*u.shape, 3)
        weight = np.clip(known, 0.0, 1.0).reshape(u.shape)
        felt_depth_m = self.felt.depth_at(flat_u, flat_v).reshape(u.shape)
        depth_m = weight * felt_depth_m + (1.0 - weight) * told.depth_m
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
    felt = load_learned_surface(prior.touch_map)
    if not (
        np.allclose(felt.plane.R_0P, told.plane.R_0P, atol=SAME_PLANE_TOL)
        and np.allclose(felt.plane.origin_m, told.plane.origin_m, atol=SAME_PLANE_TOL)
    ):
        raise ConfigError(
            f"prior.plan_from_touch_map: the map '{prior.touch_map}' lies on another plane than "
            "the cab's: a whole-front job's touch map is needed (a patch's lies on its own plane)"
        )
    return FeltPrior(told, felt)
