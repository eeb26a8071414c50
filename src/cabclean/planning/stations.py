"""The whole front's global plan from prior knowledge: patches, stations on a rail (Sec. 3.2).

The paper's global plan gives "the motion boundaries and global motion directions" and uses
prior knowledge of "surface height and width" to cover the whole surface. Here that prior is a
``CoarseShape`` (``prior``): the closed form of ``prior.*`` or a scan's (``prior_scan``), with
its outline and the wash line. From it alone:

- **Target area**: on the cab's reference plane, u within the outline's sides less
  ``edge_margin_m``, v from the bottom edge plus ``edge_margin_m`` up to
  ``task.wash_line_margin_m`` below the wash line (the outline: ``CoarseShape.outline``).
- **Patches**: the target area split into equal columns (u) and rows (v); neighbours share a
  seam as wide as two neighbouring raster passes share (``task.overlap`` x the pad width), so
  seams are cleaned. The counts are the fewest whose rasters' regions fit ``PatchLimits``.
- **A patch's own plane** (``CoarseShape.patch_plane``): tangent to the closed form at the
  centre of its area (``prior.tangent_plane``), or fitted to a scan over it; its raster region
  is the bounding box, in that plane's coordinates, of its area put on the coarse shape; its
  raster is ``plan_raster``'s. The region's top is capped so the pad's upper edge, pressed
  onto the coarse shape along the plane's normal, stays ``task.wash_line_margin_m`` below the
  wash line where it reaches highest (a scan's planes stand in front of its shape, so on a
  front leaning back the pad in contact lies lower than on the plane), and
  ``WASH_LINE_GUARD_M`` under the line on the plane itself. Every raster starts at the
  end of its first pass nearer the cab's centre line and runs outward: a first pass has no pass
  above it whose touch tells where edges are (``planning.pace``), and the front's recesses (the
  windscreen's) lie inboard, so it climbs out of them rather than dropping in.
- **Depth allowance** (``task.depth_allowance_m``, 0 by default): a truth deeper than the
  coarse shape (a front leaning back or curving back more than told) meets a pad pressed along
  n lower and further in, so the patches along the target's top and sides are widened to reach
  those edges on a surface that much deeper (``_region_for_deeper``); the top row's top pass
  alone rises, the passes below keep their levels.
- **Stations**: one per column, the base on the rail where its u is the column centre's; each
  column is washed top to bottom (the dirty water runs onto what is still to clean), the
  stations in order along the rail.
- **Coverage**: the target's cells (those of the soil map, hung from the target's top) that
  some pad sweeps, as a fraction, and the uncovered ones as strips, each with its box and the
  target edges it lies along (``cabclean plan`` prints them, ``plan.json``'s ``uncovered``).
- **Times**: per patch a free move, the transitions of Sec. 3.3 (approach, contact, force ramp,
  settle, lift-off) and the raster's sweep; between stations a trapezoidal rail move.

Every patch's plane has the coarse shape behind it by at least the shape's ``clearance_m``
(the closed form is convex and lies behind each tangent plane, clearance 0; a scan need not be
convex, so its planes are placed in front of it by its uncertainty). Every free move keeps that
clearance too: the approach starts ``task.standoff_m`` in front of the shape less its clearance
(``Patch.start_depth_m``), and the transfer runs ``TRANSFER_CLEARANCE_M`` plus the clearance in
front of the shape's nearest point. A caller checks each patch's reachability afterwards and
asks again with smaller ``PatchLimits`` if needed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any, NamedTuple

import numpy as np
from scipy import ndimage

from cabclean.config import ConfigError, RegionConfig, TaskConfig
from cabclean.job import PlanTimes
from cabclean.planning.free_motion import free_move_s, retract_s
from cabclean.planning.raster import RasterPlan, plan_for_task
from cabclean.planning.supervisor import APPROACH_HOLD_S, APPROACH_RAMP_S
from cabclean.prior import CoarseShape, ReferencePlane
from cabclean.rail import TrapezoidMove

TRANSFER_CLEARANCE_M = 0.10  # between stations, this far in front of the coarse shape
RAIL_SETTLE_S = 0.2  # a rail move ends once in position this long
WASH_LINE_GUARD_M = 0.0005  # an approach starts with the pad's upper edge this far under the line
# (the default job's top row starts 0.99 mm under it)
COVERAGE_CELL_M = 0.005  # grid step of the measured coverage
EDGE_SAMPLES = 33  # points per edge of a patch's area put on the coarse shape
_TOLERANCE_M = 1e-9


@dataclass(frozen=True)
class Rail:
    """A straight rail the arm's base rides on, from one world point to another (metres).

    ``keys`` name where the two points came from, for the one-line errors.
    """

    start_m: tuple[float, float, float]
    end_m: tuple[float, float, float]
    speed_m_s: float = 0.25
    accel_m_s2: float = 0.25
    keys: tuple[str, str] = ("rail.start_m", "rail.end_m")


@dataclass(frozen=True)
class PatchLimits:
    """The most one base position is asked to serve.

    ``max_width_m`` x ``max_height_m`` bounds each raster's region in its own plane
    (``task.patch_max_width_m``, ``task.patch_max_height_m``; the default patch of 0.6 m x 0.4 m
    is reached by the UR10e from a base 0.8 m in front); ``reach_m``
    bounds the distance of every raster vertex from the station's base, a necessary condition
    only (the UR10e's 1.3 m reach at the flange, plus its 0.18 m shoulder and the 0.17 m tool).
    """

    max_width_m: float = 0.6
    max_height_m: float = 0.4
    reach_m: float = 1.6


class Patch(NamedTuple):
    """One raster on its own tangent plane."""

    row: int  # 0: the top row
    column: int  # 0: the column of lowest u
    area: RegionConfig  # the part of the target area it cleans, on the cab's reference plane
    plane: ReferencePlane  # the coarse shape lies behind it (``CoarseShape.patch_plane``)
    region: RegionConfig  # the raster's region, in the plane's own coordinates
    raster: RasterPlan
    start_depth_m: float  # the coarse shape along the plane's normal under the first vertex,
    # less its clearance: where contact may come first (or deeper: _approach_under_wash_line)
    move_s: float  # free move to its approach start
    transition_s: float  # approach, contact, force ramp, settle and lift-off

    @property
    def sweep_s(self) -> float:
        """Its raster's passes."""
        return self.raster.duration_s - self.raster.turn_s

    @property
    def turn_s(self) -> float:
        """Its raster's steps between passes."""
        return self.raster.turn_s


class Station(NamedTuple):
    """A base position on the rail and the column of patches it serves, top to bottom."""

    column: int
    base_m: np.ndarray  # (3,) world position of the arm's base
    rail_position_m: float  # distance along the rail from its start
    rail_move_s: float  # the rail move from the previous station (0 for the first; with
    # task.rail_overlap the share the traverse riding with it leaves)
    patches: tuple[Patch, ...]


class StationPlan(NamedTuple):
    """The whole front's plan (Sec. 3.2): stations in order, each with its patches."""

    target: RegionConfig  # on the cab's reference plane
    pad_width_m: float
    seam_m: float  # the overlap of neighbouring patches' areas
    speed_m_s: float
    rail: Rail
    stations: tuple[Station, ...]
    times: PlanTimes
    covered_fraction: float
    transfer_depth_m: float  # between stations the tool travels at this depth on the cab's n

    @property
    def patches(self) -> tuple[Patch, ...]:
        return tuple(patch for station in self.stations for patch in station.patches)

    @property
    def target_area_m2(self) -> float:
        return _width(self.target) * _height(self.target)

    @property
    def covered_area_m2(self) -> float:
        return self.covered_fraction * self.target_area_m2


def _width(region: RegionConfig) -> float:
    return region.u_max_m - region.u_min_m


def _height(region: RegionConfig) -> float:
    return region.v_max_m - region.v_min_m


# --- the target area and its patches -------------------------------------------------------------
def target_area(front: CoarseShape, pad_width_m: float, wash_line_margin_m: float) -> RegionConfig:
    """The area to clean on the cab's reference plane (see the module docstring)."""
    top_m = front.wash_line_m - wash_line_margin_m
    outline = front.outline(top_m)
    u_min_m = outline.u_min_m + front.edge_margin_m
    u_max_m = outline.u_max_m - front.edge_margin_m
    bottom_m = outline.bottom_m + front.edge_margin_m
    if u_max_m - u_min_m < pad_width_m:
        raise ConfigError(
            f"{outline.width_key}: the outline "
            f"({outline.u_max_m - outline.u_min_m:g} m) less prior.edge_margin_m at both "
            f"sides is narrower than the pad (tool.pad_width_m = {pad_width_m} m)"
        )
    if top_m - bottom_m < pad_width_m:
        raise ConfigError(
            f"surface.wash_line_m: {front.wash_line_m} m less task.wash_line_margin_m leaves "
            f"less than a pad ({pad_width_m} m) above the bottom edge plus its margin "
            f"({bottom_m} m)"
        )
    return RegionConfig(u_min_m=u_min_m, u_max_m=u_max_m, v_min_m=bottom_m, v_max_m=top_m)


def _height_m(front: CoarseShape, p_0: np.ndarray) -> np.ndarray:
    """Height of world point(s): v on the cab's reference plane."""
    return front.plane.to_plane(p_0)[..., 1]


def _region_in_plane(
    front: CoarseShape, plane: ReferencePlane, area: RegionConfig, wash_line_margin_m: float
) -> RegionConfig:
    """The bounding box of ``area`` on the coarse shape in ``plane``'s coordinates, top capped.

    A point of the shape has the plane coordinates where the raster puts the reference for the
    projected pad centre (Sec. 3.2) to lie on it; the pad's cells press along n, so its upper
    edge (half a pad up the plane from the top pass's vertices, at the region's top v) meets the
    shape where the shape lies under that v. The cap (``_top_in_plane``) keeps that contact no
    higher than ``wash_line_margin_m`` below the wash line.
    """
    along = np.linspace(0.0, 1.0, EDGE_SAMPLES)
    u = area.u_min_m + _width(area) * along
    v = area.v_min_m + _height(area) * along
    edge_u = np.concatenate([u, u, np.full_like(v, area.u_min_m), np.full_like(v, area.u_max_m)])
    edge_v = np.concatenate([np.full_like(u, area.v_min_m), np.full_like(u, area.v_max_m), v, v])
    uv = plane.to_plane(front.point(edge_u, edge_v).point_0)[:, :2]
    cap_m = _top_in_plane(front, plane, u, front.wash_line_m - wash_line_margin_m)
    return RegionConfig(
        u_min_m=float(uv[:, 0].min()), u_max_m=float(uv[:, 0].max()),
        v_min_m=float(uv[:, 1].min()), v_max_m=min(float(uv[:, 1].max()), cap_m),
    )  # fmt: skip


class TargetEdges(NamedTuple):
    """Which of the target's edges a patch's area lies on."""

    low_u: bool
    high_u: bool
    top: bool


def _region_for_deeper(
    front: CoarseShape, plane: ReferencePlane, region: RegionConfig, edges: TargetEdges,
    depth_allowance_m: float,
) -> RegionConfig:  # fmt: skip
    """``region`` (in ``plane``) widened at the target's ``edges`` so that its pads meet them on
    a surface ``depth_allowance_m`` deeper along n than the coarse shape
    (``task.depth_allowance_m``); the top no higher than ``WASH_LINE_GUARD_M`` under the wash
    line on the plane itself.

    Pressed ``d`` deeper, a pad's edge moves ``d n . e_u0`` across and ``d n . e_v0`` up the cab:
    inwards at a side where the front curves back, down on a front leaning back (the normal
    falling). A side or top that far further out in the plane's u or v (``e_u . e_u0`` and
    ``rise = e_v . e_v0`` cab metres per metre) makes it up; on the coarse shape the pad then
    reaches that far past the target's edge.
    """
    across_m = depth_allowance_m * float(plane.normal @ front.plane.R_0P[:, 0])
    up_m = depth_allowance_m * float(plane.normal @ front.plane.R_0P[:, 1])
    per_u = float(plane.R_0P[:, 0] @ front.plane.R_0P[:, 0])
    u_min_m, u_max_m, v_max_m = region.u_min_m, region.u_max_m, region.v_max_m
    if edges.low_u:
        u_min_m -= max(across_m, 0.0) / per_u
    if edges.high_u:
        u_max_m += max(-across_m, 0.0) / per_u
    if edges.top:
        guard_m = _on_plane_v_m(front, plane, front.wash_line_m - WASH_LINE_GUARD_M)
        v_max_m = min(v_max_m + max(-up_m, 0.0) / _rise(front, plane), max(guard_m, v_max_m))
    return region.model_copy(update={"u_min_m": u_min_m, "u_max_m": u_max_m, "v_max_m": v_max_m})


def _rise(front: CoarseShape, plane: ReferencePlane) -> float:
    """Height gained per metre of v on ``plane``: ``e_v . e_v0``."""
    return float(plane.R_0P[:, 1] @ front.plane.R_0P[:, 1])


def _on_plane_v_m(front: CoarseShape, plane: ReferencePlane, height_m: float) -> float:
    """The v on ``plane`` itself (its ``e_u`` level) at ``height_m``."""
    return (height_m - float(_height_m(front, plane.origin_m))) / _rise(front, plane)


def _top_in_plane(
    front: CoarseShape, plane: ReferencePlane, u_m: np.ndarray, top_m: float
) -> float:  # fmt: skip
    """The highest v in ``plane`` at which the pad's upper edge, pressed onto the coarse shape
    along n, stays at or under the height ``top_m`` at every u of ``u_m`` (cab coordinates).

    The points of the shape at that height have plane coordinates (u', v', d'); the edge at v'
    touches the shape there, so the least v' is the cap. On the plane itself (d' = 0) heights
    grow at ``rise = e_v . e_v0`` per metre of v, ``e_u`` level (``prior.plane_through``): its cap
    ``(top - h_origin) / rise``, which the least v' passes by ``d' fall / rise`` on a front
    leaning back (the normal falling ``fall = -n . e_v0``; 8 mm on a 16 deg lean at a scan's 3 cm
    clearance); within ``_TOLERANCE_M`` of it (a tangent plane at the top), that cap. However
    near the surface lies, the edge stays ``WASH_LINE_GUARD_M`` under the wash line: the cap
    never passes the plane's own for that height.
    """
    on_plane_m = _on_plane_v_m(front, plane, top_m)
    at_top = front.point(u_m, np.full_like(u_m, top_m)).point_0
    reach_m = float(plane.to_plane(at_top)[:, 1].min())
    if abs(reach_m - on_plane_m) <= _TOLERANCE_M:
        return on_plane_m
    return min(reach_m, _on_plane_v_m(front, plane, front.wash_line_m - WASH_LINE_GUARD_M))


def _pieces(low_m: float, high_m: float, count: int, seam_m: float) -> list[tuple[float, float]]:
    """``count`` equal intervals from ``low`` to ``high``, neighbours sharing ``seam_m``."""
    size_m = (high_m - low_m + (count - 1) * seam_m) / count
    return [
        (low_m + k * (size_m - seam_m), low_m + k * (size_m - seam_m) + size_m)
        for k in range(count)
    ]


def _fewest(length_m: float, max_m: float, seam_m: float) -> int:
    """The fewest intervals of at most ``max_m`` sharing ``seam_m`` that span ``length_m``."""
    return max(1, math.ceil((length_m - seam_m) / (max_m - seam_m) - 1e-9))


class _Grid(NamedTuple):
    """Patches before ordering and timing: (row, column, area, plane, region, and how far its
    top was raised for the depth allowance)."""

    cells: list[tuple[int, int, RegionConfig, ReferencePlane, RegionConfig, float]]
    columns: int


def _grid(
    front: CoarseShape, target: RegionConfig, pad_width_m: float, seam_m: float,
    wash_line_margin_m: float, limits: PatchLimits, depth_allowance_m: float = 0.0,
) -> _Grid:  # fmt: skip
    """The fewest columns and rows whose regions, in their own planes, fit the limits (at the
    target's edges for a surface ``depth_allowance_m`` deeper: ``_region_for_deeper``)."""
    if min(limits.max_width_m, limits.max_height_m) < pad_width_m:
        raise ValueError("PatchLimits: a patch must be at least as wide and high as the pad")
    columns = _fewest(_width(target), limits.max_width_m, seam_m)
    rows = _fewest(_height(target), limits.max_height_m, seam_m)
    while True:
        cells = []
        v_pieces = _pieces(target.v_min_m, target.v_max_m, rows, seam_m)[::-1]
        u_pieces = _pieces(target.u_min_m, target.u_max_m, columns, seam_m)
        for row, (v_low, v_high) in enumerate(v_pieces):
            for column, (u_low, u_high) in enumerate(u_pieces):
                area = RegionConfig(u_min_m=u_low, u_max_m=u_high, v_min_m=v_low, v_max_m=v_high)
                plane = front.patch_plane(area)
                region = _region_in_plane(front, plane, area, wash_line_margin_m)
                lift_m = 0.0
                if depth_allowance_m > 0.0:
                    edges = TargetEdges(column == 0, column == columns - 1, row == 0)
                    widened = _region_for_deeper(front, plane, region, edges, depth_allowance_m)
                    region, lift_m = widened, widened.v_max_m - region.v_max_m
                cells.append((row, column, area, plane, region, lift_m))
        too_wide = max(_width(cell[4]) for cell in cells) > limits.max_width_m + _TOLERANCE_M
        too_high = max(_height(cell[4]) for cell in cells) > limits.max_height_m + _TOLERANCE_M
        if not (too_wide or too_high):
            return _Grid(cells, columns)
        columns += too_wide
        rows += too_high


# --- stations on the rail ------------------------------------------------------------------------
def _rail_points_m(rail: Rail) -> tuple[np.ndarray, np.ndarray]:
    return np.array(rail.start_m, dtype=float), np.array(rail.end_m, dtype=float)


def _rail_fractions(front: CoarseShape, rail: Rail, centres_u_m: np.ndarray) -> np.ndarray:
    """Where along the rail (0: start, 1: end) its u equals each column centre's."""
    start, end = _rail_points_m(rail)
    u_start, u_end = front.plane.to_plane(np.stack([start, end]))[:, 0]
    lowest, highest = float(centres_u_m.min()), float(centres_u_m.max())
    span = f"the column centres run from u = {lowest:.3f} to {highest:.3f} m"
    if abs(u_end - u_start) < _TOLERANCE_M:
        raise ConfigError(f"{rail.keys[1]}: the rail does not run across the cab ({span})")
    fractions = (centres_u_m - u_start) / (u_end - u_start)
    if fractions.min() < -_TOLERANCE_M or fractions.max() > 1.0 + _TOLERANCE_M:
        short_end = rail.keys[0] if fractions.min() < -_TOLERANCE_M else rail.keys[1]
        raise ConfigError(
            f"{short_end}: the rail spans u from {min(u_start, u_end):.3f} to "
            f"{max(u_start, u_end):.3f} m, too short for the outline: {span}"
        )
    return np.asarray(fractions)


def rail_move_s(distance_m: float, rail: Rail) -> float:
    """A rest-to-rest rail move: a trapezoid, or a triangle when too short to reach top speed."""
    return TrapezoidMove.plan(distance_m, rail.speed_m_s, rail.accel_m_s2).duration_s


def transition_s(task: TaskConfig) -> float:
    """One patch's approach, contact, force ramp, settle and lift-off (Sec. 3.3), as planned.

    The approach holds, ramps up (covering half its speed x ``APPROACH_RAMP_S``) and cruises
    through the standoff; contact is taken where the prior expects it.
    """
    approach_s = APPROACH_HOLD_S + 0.5 * APPROACH_RAMP_S + task.standoff_m / task.approach_speed_m_s
    contact_s = task.contact_debounce_s + task.force_ramp_s + task.settle_s
    return approach_s + contact_s + retract_s(task)


def _check_reach(
    stations: Sequence[Station], rows: int, limits: PatchLimits, rail: Rail, front: CoarseShape
) -> None:
    """Every raster vertex within ``limits.reach_m`` of its station's base, else the key, the
    patch and the rail that would reach it (``nearer_rail_m``)."""
    bottom_key = front.outline(front.wash_line_m).bottom_key
    for station in stations:
        for patch in station.patches:
            vertices = patch.raster.vertices_uv_m
            points_0 = patch.plane.origin_m + vertices @ patch.plane.R_0P[:, :2].T
            farthest_m = float(np.linalg.norm(points_0 - station.base_m, axis=1).max())
            if farthest_m <= limits.reach_m:
                continue
            key = {0: "surface.wash_line_m", rows - 1: bottom_key}.get(patch.row, rail.keys[0])
            shift_m = nearer_rail_m(points_0, station.base_m, front.plane.normal, limits.reach_m)
            raise ConfigError(
                f"{key}: the patch in row {patch.row + 1} of column {patch.column + 1} reaches "
                f"{farthest_m:.2f} m from its station on the rail, beyond the arm's "
                f"{limits.reach_m} m" + rail_hint(rail, front.plane.normal, shift_m)
            )


def nearer_rail_m(
    points_0: np.ndarray, base_0: np.ndarray, normal_0: np.ndarray, reach_m: float
) -> float | None:
    """The least shift of the base along ``normal_0`` (towards the cab) that brings every point
    within ``reach_m``, rounded up to the centimetre; None if no shift does.

    A point p is within reach of ``b + s n`` while ``s^2 - 2 a s + c <= 0``, ``a = (p - b) . n``
    and ``c = |p - b|^2 - R^2``: for s between ``a -+ sqrt(a^2 - c)``.
    """
    offset_0 = points_0 - base_0
    a = offset_0 @ normal_0
    c = np.einsum("ij,ij->i", offset_0, offset_0) - reach_m**2
    if np.any(a * a < c):
        return None
    root = np.sqrt(a * a - c)
    shift_m = math.ceil(100.0 * max(float((a - root).max()), 0.0)) / 100.0
    return shift_m if shift_m <= float((a + root).min()) else None


def rail_hint(rail: Rail, normal_0: np.ndarray, shift_m: float | None) -> str:
    """``; a rail 0.15 m nearer the cab would reach it (start_m = [...], end_m = [...])``."""
    if shift_m is None:
        return ""
    start, end = (np.array(point) + shift_m * normal_0 for point in (rail.start_m, rail.end_m))
    way = "nearer" if shift_m > 0 else "farther from"
    return (
        f"; a rail {abs(shift_m):.2f} m {way} the cab would reach it ({rail.keys[0]} = "
        f"{_point_text(start)}, {rail.keys[1]} = {_point_text(end)})"
    )


def _point_text(point_0: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:.2f}" for x in point_0) + "]"


def plan_stations(
    front: CoarseShape,
    rail: Rail,
    task: TaskConfig,
    pad_width_m: float,
    limits: PatchLimits = PatchLimits(),
) -> StationPlan:
    """The whole front's plan from prior knowledge (Sec. 3.2; see the module docstring).

    Raises ConfigError naming the key when the target area cannot be covered: an outline
    narrower than the pad, a wash line too low or out of reach, a rail too short.
    """
    target = target_area(front, pad_width_m, task.wash_line_margin_m)
    seam_m = task.overlap * pad_width_m
    grid = _grid(
        front, target, pad_width_m, seam_m, task.wash_line_margin_m, limits,
        task.depth_allowance_m,
    )  # fmt: skip
    centres_u_m = np.array(
        [0.5 * (cell[2].u_min_m + cell[2].u_max_m) for cell in grid.cells[: grid.columns]]
    )
    fractions = _rail_fractions(front, rail, centres_u_m)
    start, end = _rail_points_m(rail)
    rail_length_m = float(np.linalg.norm(end - start))
    transfer_depth_m = nearest_depth_m(front, target) - TRANSFER_CLEARANCE_M - front.clearance_m
    stations = []
    previous: tuple[np.ndarray, np.ndarray] | None = None  # base and retract end, world
    for column in np.argsort(fractions, kind="stable"):
        base_m = start + fractions[column] * (end - start)
        rail_s = 0.0
        if previous is not None:
            rail_s = rail_move_s(_distance(base_m, previous[0]), rail) + RAIL_SETTLE_S
        patches: list[Patch] = []
        for row, col, area, plane, region, lift_m in grid.cells:
            if col != column:
                continue
            outward = 0.5 * (area.u_min_m + area.u_max_m) < 0.0  # left of the centre line
            raster = plan_for_task(
                task.model_copy(update={"region": region}), pad_width_m, outward, row == 0,
                top_lift_m=lift_m,
            )  # fmt: skip
            start_depth = _approach_under_wash_line(
                coarse_depth_m(front, plane, raster.vertices_uv_m[0]) - front.clearance_m,
                plane, raster.vertices_uv_m[0], front, task.standoff_m, pad_width_m,
            )  # fmt: skip
            approach_start = _off_plane_m(
                plane, raster.vertices_uv_m[0], start_depth - task.standoff_m
            )
            if previous is None:  # the start pose lies just behind the approach start
                moves_m = [0.0]
            elif not patches:  # the transfer from the last station: back, (rail), across, in
                park = at_depth(front.plane, previous[1], transfer_depth_m)
                in_front = at_depth(front.plane, approach_start, transfer_depth_m)
                moves_m = [
                    _distance(park, previous[1]),
                    _distance(in_front, park + base_m - previous[0]),
                    _distance(approach_start, in_front),
                ]
            else:
                moves_m = [_distance(approach_start, previous[1])]
            move_s = sum(free_move_s(m, task) for m in moves_m)
            if task.rail_overlap and previous is not None and not patches:  # the traverse
                rail_s = max(rail_s - free_move_s(moves_m[1], task), 0.0)
            patch = Patch(
                row, col, area, plane, region, raster, start_depth, move_s, transition_s(task)
            )
            patches.append(patch)
            end_uv_m = raster.vertices_uv_m[-1]  # the lift-off from the coarse shape there
            end_depth_m = coarse_depth_m(front, plane, end_uv_m) - task.retract_m
            previous = (base_m, _off_plane_m(plane, end_uv_m, end_depth_m))
        position_m = float(fractions[column]) * rail_length_m
        stations.append(Station(int(column), base_m, position_m, rail_s, tuple(patches)))
    rows = len(grid.cells) // grid.columns
    _check_reach(stations, rows, limits, rail, front)
    all_patches = [patch for station in stations for patch in station.patches]
    times = PlanTimes(
        sweep_s=sum(patch.sweep_s for patch in all_patches),
        turn_s=sum(patch.turn_s for patch in all_patches),
        transition_s=sum(patch.transition_s for patch in all_patches),
        move_s=sum(patch.move_s for patch in all_patches),
        rail_move_s=sum(station.rail_move_s for station in stations),
    )
    covered = covered_fraction(front, target, all_patches, pad_width_m)
    return StationPlan(
        target, pad_width_m, seam_m, task.speed_m_s, rail, tuple(stations), times, covered,
        transfer_depth_m,
    )  # fmt: skip


def nearest_depth_m(front: CoarseShape, target: RegionConfig) -> float:
    """The coarse shape's nearest depth along the cab's normal over the target area."""
    u_m, v_m = np.meshgrid(
        np.linspace(target.u_min_m, target.u_max_m, 61),
        np.linspace(target.v_min_m, target.v_max_m, 61),
    )
    return float(front.point(u_m, v_m).depth_m.min())


def coarse_depth_m(front: CoarseShape, plane: ReferencePlane, uv_m: np.ndarray) -> float:
    """Depth of the coarse shape along ``plane``'s normal under plane coordinates ``uv_m``.

    The coarse point at the cab coordinates of the plane's point: on a patch plane within
    10 deg of the cab's, the line along the patch's normal meets the shape within a few
    hundredths of a millimetre of it.
    """
    point_0 = plane.to_world(float(uv_m[0]), float(uv_m[1]))
    cab_uv_m = front.plane.to_plane(point_0)[:2]
    coarse_0 = front.point(cab_uv_m[0], cab_uv_m[1]).point_0
    return float((coarse_0 - point_0) @ plane.normal)


def coarse_normal_0(front: CoarseShape, plane: ReferencePlane, uv_m: np.ndarray) -> np.ndarray:
    """The coarse shape's unit normal (world, into the surface) under plane coordinates
    ``uv_m``, at the same point as ``coarse_depth_m``'s."""
    point_0 = plane.to_world(float(uv_m[0]), float(uv_m[1]))
    cab_uv_m = front.plane.to_plane(point_0)[:2]
    return np.asarray(front.point(cab_uv_m[0], cab_uv_m[1]).normal_0, dtype=float)


def _approach_under_wash_line(
    start_depth_m: float, plane: ReferencePlane, uv_m: np.ndarray, front: CoarseShape,
    standoff_m: float, pad_width_m: float,
) -> float:  # fmt: skip
    """``start_depth_m``, or deeper so the approach starts with the pad's upper edge
    ``WASH_LINE_GUARD_M`` under the wash line (the safety monitor's limit from the approach on).

    On a front leaning back the normal points down, so the approach start, ``standoff_m`` in
    front of the first vertex along it, lies higher than the first pass: by 1.4 cm on a 15 deg
    lean. The pad faces the plane (tool x down it, y level), so its upper edge is
    ``w/2 e_v.z`` above S; S's height falls by ``-n.z`` per metre of depth.
    """
    up_0 = front.plane.R_0P[:, 1]
    fall = -float(plane.normal @ up_0)
    if fall <= 0.0:
        return start_depth_m
    edge_0 = plane.to_world(float(uv_m[0]), float(uv_m[1])) + 0.5 * pad_width_m * plane.R_0P[:, 1]
    height_m = float(front.plane.to_plane(edge_0)[1])  # of the pad's upper edge at depth 0
    least_m = (height_m - front.wash_line_m + WASH_LINE_GUARD_M) / fall  # the approach's depth
    return max(start_depth_m, least_m + standoff_m)


def at_depth(plane: ReferencePlane, p_0: np.ndarray, depth_m: float) -> np.ndarray:
    """World point ``p_0`` moved back along ``plane``'s normal to ``depth_m``, if it is deeper."""
    depth_now_m = float(plane.to_plane(p_0)[2])
    return p_0 + (min(depth_now_m, depth_m) - depth_now_m) * plane.normal


def _off_plane_m(plane: ReferencePlane, uv_m: np.ndarray, depth_m: float) -> np.ndarray:
    """World point of plane coordinates ``uv_m`` at ``depth_m`` along n."""
    return plane.to_world(float(uv_m[0]), float(uv_m[1]), depth_m)


def _distance(a_m: np.ndarray, b_m: np.ndarray) -> float:
    return float(np.linalg.norm(a_m - b_m))


# --- coverage ------------------------------------------------------------------------------------
class CoverageCells(NamedTuple):
    """The target area's grid of cell centres (cab coordinates) and which the pads sweep."""

    u_m: np.ndarray  # (n_u,) column centres, u_min up
    v_m: np.ndarray  # (n_v,) row centres, the top down
    covered: np.ndarray  # (n_v, n_u) bool
    cell_m: float


class UncoveredStrip(NamedTuple):
    """A connected piece of the target area that no pad sweeps."""

    fraction: float  # of the target area
    box: RegionConfig  # its cells' bounding box, on the cab's reference plane
    edges: tuple[str, ...]  # the target's edges it lies along ("top", "bottom", "left", "right")


def coverage_cells(
    front: CoarseShape,
    target: RegionConfig,
    patches: Sequence[Patch],
    pad_width_m: float,
    cell_m: float = COVERAGE_CELL_M,
) -> CoverageCells:
    """Which cells of the target area lie under the union of the patches' swept pads.

    The target area is gridded at ``cell_m`` on the cab's reference plane, as the soil map is:
    the cells whose centres lie in it, rows from its top down; each centre is put on the
    coarse shape and into each patch's plane coordinates, where the raster reference sits when
    the projected pad centre is on it. It is covered when it lies in a segment's swept
    rectangle: the segment (axis-parallel, as the boustrophedon's are; a blended corner's
    short chords nearly so) grown by half the pad width each way, the square pad's axes being
    the plane's. The pad lies flat on the local
    surface, not on the patch plane, so its edge falls short of the modelled one by
    w/2 (1 - cos phi), phi the angle between the two: 0.2 mm across a 0.56 m patch of the 3.5 m
    plan circle, 1.1 mm where a patch spans the 12 deg lean-back's start (inside the target area,
    within the 20 mm seams).
    """
    u = np.arange(target.u_min_m + 0.5 * cell_m, target.u_max_m, cell_m)
    rows = max(1, math.floor(_height(target) / cell_m + 0.5))
    v = target.v_max_m - (np.arange(rows) + 0.5) * cell_m
    u_grid, v_grid = np.meshgrid(u, v)
    points_0 = front.point(u_grid.ravel(), v_grid.ravel()).point_0
    covered = np.zeros(len(points_0), dtype=bool)
    half_m = 0.5 * pad_width_m
    for patch in patches:
        uv = patch.plane.to_plane(points_0)[:, :2]
        path_uv_m = patch.raster.path_uv_m()
        starts, ends = path_uv_m[:-1], path_uv_m[1:]
        low = np.minimum(starts, ends) - half_m - _TOLERANCE_M
        high = np.maximum(starts, ends) + half_m + _TOLERANCE_M
        near = np.flatnonzero(np.all((uv >= low.min(axis=0)) & (uv <= high.max(axis=0)), axis=1))
        near_uv = uv[near]  # the cells inside the patch's swept box: only they can be covered
        swept = np.zeros(len(near), dtype=bool)
        for lo, hi in zip(low, high, strict=True):
            swept |= np.all((near_uv >= lo) & (near_uv <= hi), axis=1)
        covered[near[swept]] = True
    return CoverageCells(u, v, covered.reshape(u_grid.shape), cell_m)


def covered_fraction(
    front: CoarseShape,
    target: RegionConfig,
    patches: Sequence[Patch],
    pad_width_m: float,
    cell_m: float = COVERAGE_CELL_M,
) -> float:
    """The fraction of the target area under the union of the patches' swept pads
    (``coverage_cells``)."""
    return float(coverage_cells(front, target, patches, pad_width_m, cell_m).covered.mean())


def uncovered_strips(cells: CoverageCells) -> list[UncoveredStrip]:
    """The uncovered cells as connected strips (sides and corners touching), largest first."""
    labels, _ = ndimage.label(~cells.covered, structure=np.ones((3, 3)))
    half_m = 0.5 * cells.cell_m
    strips = []
    for index, (rows, cols) in enumerate(ndimage.find_objects(labels), start=1):
        edges = (
            ("top",) * (rows.start == 0) + ("bottom",) * (rows.stop == len(cells.v_m))
            + ("left",) * (cols.start == 0) + ("right",) * (cols.stop == len(cells.u_m))
        )  # fmt: skip
        box = RegionConfig(
            u_min_m=float(cells.u_m[cols.start]) - half_m,
            u_max_m=float(cells.u_m[cols.stop - 1]) + half_m,
            v_min_m=float(cells.v_m[rows.stop - 1]) - half_m,
            v_max_m=float(cells.v_m[rows.start]) + half_m,
        )
        fraction = float(np.count_nonzero(labels == index)) / labels.size
        strips.append(UncoveredStrip(fraction, box, edges))
    return sorted(strips, key=lambda strip: -strip.fraction)


def uncovered_text(strip: UncoveredStrip) -> str:
    """``0.007 % along the top edge, u from -0.764 to -0.714 m, v from 1.985 to 1.990 m``."""
    where = " and ".join(strip.edges)
    place = f"along the {where} edge{'s' * (len(strip.edges) > 1)}" if where else "inside"
    box = strip.box
    return (
        f"{100 * strip.fraction:.3f} % {place}, u from {box.u_min_m:.3f} to {box.u_max_m:.3f} m, "
        f"v from {box.v_min_m:.3f} to {box.v_max_m:.3f} m"
    )


def uncovered_to_dict(strip: UncoveredStrip) -> dict[str, Any]:
    """A strip for plan.json."""
    return {"fraction": strip.fraction, "box": strip.box.model_dump(), "edges": list(strip.edges)}


# --- plan.json -----------------------------------------------------------------------------------
_RASTER_ARRAYS = (
    "vertices_uv_m", "segment_pass", "segment_start_s", "segment_duration_s",
    "segment_speed_m_s", "segment_ramp_s",
)  # fmt: skip


def plan_to_dict(plan: StationPlan) -> dict[str, Any]:
    """The plan as JSON-ready data: every number ``plan_from_dict`` needs to rebuild it."""
    return {
        "target": plan.target.model_dump(),
        "target_area_m2": plan.target_area_m2,
        "covered_fraction": plan.covered_fraction,
        "covered_area_m2": plan.covered_area_m2,
        "pad_width_m": plan.pad_width_m,
        "seam_m": plan.seam_m,
        "speed_m_s": plan.speed_m_s,
        "transfer_depth_m": plan.transfer_depth_m,
        "times_s": {**plan.times._asdict(), "total_s": plan.times.total_s},
        "rail": {
            key: list(value) if isinstance(value, tuple) else value
            for key, value in asdict(plan.rail).items()
        },
        "stations": [_station_to_dict(station) for station in plan.stations],
    }


def _station_to_dict(station: Station) -> dict[str, Any]:
    return {
        "column": station.column,
        "base_m": station.base_m.tolist(),
        "rail_position_m": station.rail_position_m,
        "rail_move_s": station.rail_move_s,
        "patches": [_patch_to_dict(patch) for patch in station.patches],
    }


def _patch_to_dict(patch: Patch) -> dict[str, Any]:
    return {
        "row": patch.row,
        "column": patch.column,
        "area": patch.area.model_dump(),
        "plane": {"origin_m": patch.plane.origin_m.tolist(), "R_0P": patch.plane.R_0P.tolist()},
        "region": patch.region.model_dump(),
        "raster": {name: getattr(patch.raster, name).tolist() for name in _RASTER_ARRAYS},
        "start_depth_m": patch.start_depth_m,
        "times_s": {"move_s": patch.move_s, "transition_s": patch.transition_s,
                    "sweep_s": patch.sweep_s, "turn_s": patch.turn_s},
    }  # fmt: skip


def plan_from_dict(tree: dict[str, Any]) -> StationPlan:
    """The plan ``plan_to_dict`` wrote."""
    return StationPlan(
        target=RegionConfig(**tree["target"]),
        pad_width_m=tree["pad_width_m"],
        seam_m=tree["seam_m"],
        speed_m_s=tree["speed_m_s"],
        rail=_rail_from_dict(tree["rail"]),
        stations=tuple(_station_from_dict(station) for station in tree["stations"]),
        times=PlanTimes(**{k: v for k, v in tree["times_s"].items() if k != "total_s"}),
        covered_fraction=tree["covered_fraction"],
        transfer_depth_m=tree["transfer_depth_m"],
    )


def _rail_from_dict(tree: dict[str, Any]) -> Rail:
    fields: dict[str, Any] = {
        key: tuple(value) if isinstance(value, list) else value for key, value in tree.items()
    }
    return Rail(**fields)


def _station_from_dict(tree: dict[str, Any]) -> Station:
    return Station(
        tree["column"], np.array(tree["base_m"]), tree["rail_position_m"], tree["rail_move_s"],
        tuple(_patch_from_dict(patch) for patch in tree["patches"]),
    )  # fmt: skip


def _patch_from_dict(tree: dict[str, Any]) -> Patch:
    plane = ReferencePlane(np.array(tree["plane"]["origin_m"]), np.array(tree["plane"]["R_0P"]))
    raster = RasterPlan(**{name: np.array(tree["raster"][name]) for name in _RASTER_ARRAYS})
    times = tree["times_s"]
    return Patch(
        tree["row"], tree["column"], RegionConfig(**tree["area"]), plane,
        RegionConfig(**tree["region"]), raster, tree["start_depth_m"], times["move_s"],
        times["transition_s"],
    )  # fmt: skip
