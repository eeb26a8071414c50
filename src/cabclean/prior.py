"""Prior knowledge: what the robot is told about the cab front, kept apart from the true surface.

The planner and the controller see only this (Sec. 3.2): the reference plane's pose, the
rectangle to clean on it, the wash line and roughly where the surface starts along the normal;
for the whole front, its outline and a coarse shape (a ``CoarseShape``: the closed form of
``FrontPrior`` and ``coarse_point``, or a scan's, ``prior_scan.ScanPrior``). Every scope takes
that shape from ``prior.*`` (or the depth ``task.surface_depth_m``), never from the true
``surface.*``; ``assumed_surface`` says in one sentence what the robot takes it to be.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple, Protocol

import numpy as np
import numpy.typing as npt

from cabclean.config import ConfigError, RegionConfig, TrialConfig


@dataclass(frozen=True)
class ReferencePlane:
    """A plane with axes u (across), v (up) and normal n (into the surface, away from the robot).

    ``R_0P`` has the columns ``e_u, e_v, n`` in the world frame 0; ``origin_m`` is the world
    point with plane coordinates (0, 0, depth 0).
    """

    origin_m: np.ndarray  # (3,)
    R_0P: np.ndarray  # (3, 3)

    @property
    def normal(self) -> np.ndarray:
        return self.R_0P[:, 2]

    def to_world(self, u: float, v: float, depth: float = 0.0) -> np.ndarray:
        """World point of plane coordinates (u, v) at ``depth`` along n."""
        return self.origin_m + self.R_0P @ np.array([u, v, depth])

    def to_plane(self, p_0: np.ndarray) -> np.ndarray:
        """Plane coordinates (u, v, depth) of world point(s) ``p_0`` of shape (..., 3)."""
        return (np.asarray(p_0) - self.origin_m) @ self.R_0P


def vertical_plane() -> ReferencePlane:
    """The default reference plane: world x = 0, u = world y, v = world z, n = world x."""
    R_0P = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    return ReferencePlane(origin_m=np.zeros(3), R_0P=R_0P)


@dataclass(frozen=True)
class PriorKnowledge:
    """Everything the robot is told before it starts (Sec. 3.2)."""

    plane: ReferencePlane
    region: RegionConfig
    wash_line_m: float  # height above the rail (world z) the contact must stay under
    nearest_depth_m: float  # the surface is known to start no nearer than this along n
    start_depth_m: float | None = None  # where it is expected under the raster's first vertex
    start_normal_0: np.ndarray | None = None  # the coarse shape's unit normal there (world)

    @property
    def expected_start_depth_m(self) -> float:
        """Where the approach expects contact along n: ``start_depth_m``, else the nearest."""
        return self.nearest_depth_m if self.start_depth_m is None else self.start_depth_m


class CoarsePoint(NamedTuple):
    """The coarse shape at plane coordinates (u, v); arrays of the inputs' broadcast shape."""

    depth_m: np.ndarray  # along the reference plane's n
    point_0: np.ndarray  # (..., 3) world point
    normal_0: np.ndarray  # (..., 3) world unit normal, into the surface (away from the robot)


class Outline(NamedTuple):
    """The box on the reference plane the front fills below a height, and the keys that set it."""

    u_min_m: float
    u_max_m: float
    bottom_m: float
    width_key: str  # named when the sides are at fault
    bottom_key: str  # named when the bottom edge is


class CoarseShape(Protocol):
    """The coarse front the station planner knows (Sec. 3.2): a depth over the cab's reference
    plane with its normals, an outline, and a plane per patch that the shape lies behind by at
    least ``clearance_m``."""

    @property
    def plane(self) -> ReferencePlane: ...

    @property
    def wash_line_m(self) -> float: ...

    @property
    def edge_margin_m(self) -> float: ...

    @property
    def clearance_m(self) -> float:
        """How far the true surface may lie in front of the shape: every free move keeps it."""
        ...

    def point(self, u_m: npt.ArrayLike, v_m: npt.ArrayLike) -> CoarsePoint:
        """The shape at plane coordinates (u, v)."""
        ...

    def outline(self, top_m: float) -> Outline:
        """The box the front fills from its bottom edge up to ``top_m``."""
        ...

    def silhouette_uv_m(self, top_m: float) -> np.ndarray:
        """The outline's sides and bottom edge up to ``top_m`` as a polyline (k, 2) of (u, v)."""
        ...

    def patch_plane(self, area: RegionConfig) -> ReferencePlane:
        """The plane of the patch that cleans ``area``, the shape at least ``clearance_m``
        behind it over the area."""
        ...


def tangent_plane(shape: CoarseShape, u_m: float, v_m: float) -> ReferencePlane:
    """The plane tangent to the coarse shape at (u, v), its axes as near the cab's as can be.

    Origin: the coarse point; n: the coarse normal there; ``e_u = normalize(e_v0 x n)`` is the
    direction of the plane nearest the cab's u that keeps its height (e_v0 the cab's up), so a
    horizontal pass stays at one height; ``e_v = n x e_u`` is the plane's steepest way up. On a
    flat front this is the cab's reference plane moved to the point.
    """
    point = shape.point(u_m, v_m)
    return plane_through(shape.plane, point.point_0, point.normal_0)


def plane_through(
    cab: ReferencePlane, origin_0: np.ndarray, normal_0: np.ndarray
) -> ReferencePlane:
    """The plane through ``origin_0`` with normal ``normal_0``, its e_u level on ``cab``'s up
    (``tangent_plane``)."""
    e_u = np.cross(cab.R_0P[:, 1], normal_0)
    e_u /= np.linalg.norm(e_u)
    e_v = np.cross(normal_0, e_u)
    return ReferencePlane(origin_m=origin_0, R_0P=np.column_stack([e_u, e_v, normal_0]))


@dataclass(frozen=True)
class FrontPrior:
    """What the robot is told of the whole front (Sec. 3.2: "surface height and width").

    The outline on the cab's reference plane ``plane`` (u in +-width/2, v from ``bottom_m``),
    the wash line, and the coarse shape of ``coarse_point``. The target area keeps
    ``edge_margin_m`` inside the outline's sides and bottom edge.
    """

    plane: ReferencePlane
    width_m: float
    bottom_m: float
    wash_line_m: float
    plan_radius_m: float | None  # None: flat across u
    slope_start_m: float
    slope_deg: float
    edge_margin_m: float

    @property
    def clearance_m(self) -> float:
        """0: the closed form is what the robot is told, not a measurement with an error."""
        return 0.0

    def point(self, u_m: npt.ArrayLike, v_m: npt.ArrayLike) -> CoarsePoint:
        return coarse_point(self, u_m, v_m)

    def outline(self, top_m: float) -> Outline:
        """The rectangle of ``prior.width_m`` centred on u = 0 from ``prior.bottom_m`` up."""
        half_m = 0.5 * self.width_m
        return Outline(-half_m, half_m, self.bottom_m, "prior.width_m", "prior.bottom_m")

    def silhouette_uv_m(self, top_m: float) -> np.ndarray:
        half_m = 0.5 * self.width_m
        return np.array(
            [[-half_m, top_m], [-half_m, self.bottom_m], [half_m, self.bottom_m], [half_m, top_m]]
        )

    def patch_plane(self, area: RegionConfig) -> ReferencePlane:
        """Tangent at the area's centre: the closed form is convex (``coarse_point``), so it
        lies behind the plane everywhere."""
        return tangent_plane(
            self, 0.5 * (area.u_min_m + area.u_max_m), 0.5 * (area.v_min_m + area.v_max_m)
        )


def front_prior(config: TrialConfig) -> FrontPrior:
    """The whole front's prior from ``prior.*`` and ``surface.wash_line_m``, on the world plane."""
    p = config.prior
    return FrontPrior(
        vertical_plane(), p.width_m, p.bottom_m, config.surface.wash_line_m, p.plan_radius_m,
        p.slope_start_m, p.slope_deg, p.edge_margin_m,
    )  # fmt: skip


def coarse_point(front: FrontPrior, u_m: npt.ArrayLike, v_m: npt.ArrayLike) -> CoarsePoint:
    """The coarse front in closed form: a plan circle across u plus a lean-back above a height.

    ``d(u, v) = R - sqrt(R^2 - u^2) + tan(lean) max(v - v_lean, 0)``, with slopes
    ``d_u = u / sqrt(R^2 - u^2)`` and ``d_v = tan(lean)`` above ``v_lean`` (0 below); the normal
    into the surface is ``normalize(n - d_u e_u - d_v e_v)``. Both terms are convex, so the shape
    lies behind every one of its tangent planes.
    """
    u, v = np.broadcast_arrays(np.asarray(u_m, dtype=float), np.asarray(v_m, dtype=float))
    if front.plan_radius_m is None:
        plan_m, slope_u = np.zeros_like(u), np.zeros_like(u)
    else:
        root = np.sqrt(front.plan_radius_m**2 - u**2)
        plan_m, slope_u = front.plan_radius_m - root, u / root
    tan_lean = math.tan(math.radians(front.slope_deg))
    rise_m = np.maximum(v - front.slope_start_m, 0.0)
    depth_m = plan_m + tan_lean * rise_m
    slope_v = np.where(rise_m > 0.0, tan_lean, 0.0)
    normal_P = np.stack([-slope_u, -slope_v, np.ones_like(u)], axis=-1)
    normal_P /= np.linalg.norm(normal_P, axis=-1, keepdims=True)
    point_0 = front.plane.origin_m + np.stack([u, v, depth_m], axis=-1) @ front.plane.R_0P.T
    return CoarsePoint(depth_m, point_0, normal_P @ front.plane.R_0P.T)


def nearest_coarse_depth_m(front: FrontPrior, region: RegionConfig) -> float:
    """The least depth of the coarse shape (``coarse_point``) over ``region``, in closed form.

    The depth is a sum of a term in u (the plan circle, least at the u nearest 0) and a term in
    v (the lean-back, never falling with v), so its least value over a rectangle lies at that u
    and at ``v_min_m``. ConfigError when the region reaches past the plan circle's radius.
    """
    u_m = min(max(0.0, region.u_min_m), region.u_max_m)
    plan_m = 0.0
    if front.plan_radius_m is not None:
        reach_m = max(abs(region.u_min_m), abs(region.u_max_m))
        if reach_m >= front.plan_radius_m:
            raise ConfigError(
                f"task.region: reaches |u| = {reach_m} m, past prior.plan_radius_m = "
                f"{front.plan_radius_m} m, where the coarse front has no depth"
            )
        plan_m = front.plan_radius_m - math.sqrt(front.plan_radius_m**2 - u_m**2)
    rise_m = max(region.v_min_m - front.slope_start_m, 0.0)
    return plan_m + math.tan(math.radians(front.slope_deg)) * rise_m


def expected_nearest_depth_m(config: TrialConfig) -> float:
    """Where the robot expects the surface to start along n over ``task.region``.

    ``task.surface_depth_m`` when the user gives it, else the least depth of the coarse shape of
    ``prior.*`` over the region (``nearest_coarse_depth_m``); never the true surface.
    """
    if config.task.surface_depth_m is not None:
        return config.task.surface_depth_m
    return nearest_coarse_depth_m(front_prior(config), config.task.region)


def assumed_surface(config: TrialConfig) -> str:
    """What the robot assumes of the surface before it touches it, as a sentence.

    A patch: the depth it expects over ``task.region`` and where that comes from. The whole
    front: the coarse shape and outline of ``prior.*``, or of the scan ``prior.scan``. A touch
    map fed forward is named too, and whether the front is planned on it.
    """
    p = config.prior
    plan = "flat across" if p.plan_radius_m is None else f"plan radius {p.plan_radius_m:g} m"
    lean = "no lean" if p.slope_deg == 0 else f"lean {p.slope_deg:g} deg from {p.slope_start_m:g} m"
    flat = p.plan_radius_m is None and p.slope_deg == 0
    if config.task.scope == "front" and p.scan is not None:
        told = f"the shape and outline fitted to the scan {Path(p.scan).name} (prior.scan), " + (
            "its uncertainty from its scatter" if p.scan_uncertainty_m is None
            else f"uncertainty {p.scan_uncertainty_m:g} m"
        )  # fmt: skip
    elif config.task.scope == "front":
        shape = "a plane at depth 0 m" if flat else f"the coarse front of prior.*: {plan}, {lean}"
        told = f"{shape}, outline {p.width_m:g} m wide from {p.bottom_m:g} m up"
    elif config.task.surface_depth_m is not None:
        told = f"a plane at depth {config.task.surface_depth_m:.3f} m (task.surface_depth_m)"
    else:
        depth_m = expected_nearest_depth_m(config)
        told = (
            f"a plane at depth {depth_m:.3f} m (prior.*: flat, no lean)" if flat
            else f"the coarse front of prior.*: {plan}, {lean}; nearest {depth_m:.3f} m "
            "over task.region"
        )  # fmt: skip
    if p.touch_map is not None and p.plan_from_touch_map and config.task.scope == "front":
        told += f"; planned on the surface the touch map {p.touch_map} felt, with its normals"
    elif p.touch_map is not None:
        told += f"; the normals of the touch map {p.touch_map}"
    return told
