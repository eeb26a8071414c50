"""The whole front's plan drawn as a front view: outline, wash line, rail, patches and rasters.

The view is the cab's reference plane seen from the robot's side (u across, v up: world y, z).
Each patch's raster is drawn on its own tangent plane (Sec. 3.2) and seen along the cab's normal.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle

from cabclean.config import RegionConfig
from cabclean.metrics.excluded import ExcludedStrips
from cabclean.planning.stations import StationPlan
from cabclean.prior import CoarseShape
from cabclean.report.plots import CURVE_COLOURS, draw_strips

_DPI = 110
_OUTLINE_ABOVE_WASH_LINE_M = 0.35  # how far the outline's sides are drawn above the wash line


def plan_figure(
    plan: StationPlan, front: CoarseShape, excluded: ExcludedStrips | None = None
) -> Figure:
    """Patches coloured by station, their raster lines, the rail with its stations, and the
    panel gaps excluded from the target (told, or found in the scan), hatched."""
    figure = Figure(figsize=(10.0, 7.0), dpi=_DPI, layout="constrained")
    axes = figure.add_subplot()
    colours = [f"C{k % 10}" for k in range(len(plan.stations))]
    for number, (station, colour) in enumerate(zip(plan.stations, colours, strict=True), 1):
        for patch in station.patches:
            axes.add_patch(_rectangle(patch.area, fc=colour, alpha=0.16, ec=colour, lw=1.2))
            uv = front.plane.to_plane(
                patch.plane.origin_m + patch.raster.vertices_uv_m @ patch.plane.R_0P[:, :2].T
            )
            axes.plot(uv[:, 0], uv[:, 1], color=colour, lw=0.8)
        base_u, base_v, _ = front.plane.to_plane(station.base_m)
        axes.plot(base_u, base_v, "s", color=colour, ms=9, mec="black", zorder=5)
        axes.annotate(
            f"S{number}", (base_u, base_v), xytext=(0, -16), textcoords="offset points",
            ha="center", fontsize=9, weight="bold",
        )  # fmt: skip
    _draw_outline(axes, front, plan)
    _draw_rail(axes, plan, front)
    excluded = ExcludedStrips() if excluded is None else excluded
    draw_strips(axes, excluded, plan.target)
    axes.set_aspect("equal")
    axes.set_xlabel("u = world y (m), across the cab")
    axes.set_ylabel("v = world z (m), above the rail")
    times = plan.times
    axes.set_title(
        f"{len(plan.stations)} stations, {len(plan.patches)} patches; job "
        f"{times.total_s / 60:.1f} min at {plan.speed_m_s} m/s\n(passes "
        f"{times.sweep_s / 60:.1f}, turns {times.turn_s / 60:.1f}, transitions "
        f"{times.transition_s / 60:.1f}, moves {times.move_s / 60:.1f}, rail "
        f"{times.rail_move_s / 60:.1f} min); covered {100 * plan.covered_fraction:.1f} %",
        fontsize=10,
    )
    handles: list[Artist] = [
        Line2D([], [], color="black", lw=1.5, label="outline (prior)"),
        Line2D([], [], color="#cb181d", lw=1.5, ls="-.", label="wash line"),
        Line2D([], [], color="grey", lw=1.0, ls=":", label="target area"),
        Line2D([], [], color="dimgrey", lw=4, alpha=0.5, label="rail"),
        Line2D([], [], color="C0", lw=0.8, label="raster, coloured by station"),
    ]
    if excluded.present:
        handles.append(
            Rectangle((0, 0), 1, 1, fill=False, hatch="////", ec=CURVE_COLOURS["excluded"],
                      label="excluded (panel gaps)")
        )  # fmt: skip
    figure.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=9)
    return figure


def _draw_outline(axes: Axes, front: CoarseShape, plan: StationPlan) -> None:
    """The outline's sides and bottom edge (a scan's silhouette), the wash line and the target
    area's border."""
    uv = front.silhouette_uv_m(front.wash_line_m + _OUTLINE_ABOVE_WASH_LINE_M)
    axes.plot(uv[:, 0], uv[:, 1], color="black", lw=1.5)
    axes.axhline(front.wash_line_m, color="#cb181d", lw=1.5, ls="-.")
    axes.add_patch(_rectangle(plan.target, fill=False, ec="grey", lw=1.0, ls=":", zorder=3))


def _draw_rail(axes: Axes, plan: StationPlan, front: CoarseShape) -> None:
    """The rail between its end points, seen from the front."""
    ends = front.plane.to_plane(np.array([plan.rail.start_m, plan.rail.end_m]))
    axes.plot(ends[:, 0], ends[:, 1], color="dimgrey", lw=4, alpha=0.5, zorder=4)


def _rectangle(region: RegionConfig, **style: Any) -> Rectangle:
    """A region on the cab's reference plane as a matplotlib rectangle."""
    width_m, height_m = region.u_max_m - region.u_min_m, region.v_max_m - region.v_min_m
    return Rectangle((region.u_min_m, region.v_min_m), width_m, height_m, **style)
