"""The report's view of a job of many patches: the front, the patches, the timeline.

Everything is drawn on the cab's reference plane (``meta["plane"]``, the soil map's): the
contact path is the logged S put on that plane, each patch's raster is taken from its own plane
to the world and onto it, each patch's area is outlined with its station and row.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Patch, Rectangle

from cabclean.log import TrialLog
from cabclean.metrics.coverage import SoilRecord
from cabclean.metrics.job import front_uv_m, patch_entries, patch_rows
from cabclean.report.plots import (
    CURVE_COLOURS,
    PHASE_COLOURS,
    draw_excluded,
    draw_skipped,
    new_figure,
    phase_segments,
    soil_extent_m,
    soil_maps,
)

PATCH_EDGE = "black"
LABEL_BOX = {"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.85}


def draw_patches(axes: Axes, log: TrialLog, label: bool = True) -> None:
    """Each patch's area, labelled with its station and row, and the wash line."""
    for entry in patch_entries(log):
        area = entry.get("area")
        if area is None:
            continue
        axes.add_patch(
            Rectangle(
                (area["u_min_m"], area["v_min_m"]), area["u_max_m"] - area["u_min_m"],
                area["v_max_m"] - area["v_min_m"], fill=False, ec=PATCH_EDGE, lw=0.9,
            )
        )  # fmt: skip
        if label:
            u_m = 0.5 * (area["u_min_m"] + area["u_max_m"])
            v_m = 0.5 * (area["v_min_m"] + area["v_max_m"])
            name = f"S{entry['station'] + 1} r{entry['row'] + 1}"
            axes.text(
                u_m, v_m, name, ha="center", va="center", fontsize=8, color=PATCH_EDGE,
                bbox=LABEL_BOX,
            )  # fmt: skip
    wash_line_m = log.meta.get("wash_line_m")
    if wash_line_m is not None:
        axes.axhline(
            wash_line_m, color=CURVE_COLOURS["wash line"], lw=1.4, ls="-.", label="wash line"
        )


def front_figure(
    soil: SoilRecord, log: TrialLog, skipped: Sequence[Mapping[str, Any]] = ()
) -> Figure:
    """The whole front: ink left, and the cells wiped with the path, patches and wash line, and
    the strips ``skipped``."""
    extent = soil_extent_m(soil)
    figure = new_figure(13.0, 1.6 + 5.0 * (extent[3] - extent[2]) / (extent[1] - extent[0]))
    ink_axes, wiped_axes = soil_maps(soil, figure, 0.7)
    ink_axes.set_title("Soil left on the front")
    path_uv_m = front_uv_m(log, log.phase_mask("sweep"))
    wiped_axes.plot(path_uv_m[:, 0], path_uv_m[:, 1], ",", color=CURVE_COLOURS["true"], alpha=0.4)
    wiped_axes.set_title("Area covered: cells wiped under load, path, patches")
    wash_line_m = log.meta.get("wash_line_m", extent[3])
    for axes in (ink_axes, wiped_axes):
        draw_patches(axes, log, label=axes is wiped_axes)
        draw_excluded(axes, log.meta)
        draw_skipped(axes, skipped)
        axes.set_xlim(extent[0] - 0.05, extent[1] + 0.05)
        axes.set_ylim(extent[2] - 0.05, max(extent[3], wash_line_m) + 0.05)
        axes.set_xlabel("u, across the cab (m)")
        axes.set_aspect("equal", adjustable="box")
    ink_axes.set_ylabel("v, height (m)")
    wiped_axes.legend(fontsize=8, loc="lower right")
    return figure


def timeline_figure(log: TrialLog) -> Figure:
    """The job against time: one bar per patch coloured by phase, the rail moves on their own."""
    entries = patch_entries(log)
    figure = new_figure(12.0, 1.2 + 0.28 * (len(entries) + 1))
    axes = figure.subplots()
    present: dict[str, None] = {}
    for position, entry in enumerate(entries):
        rows = patch_rows(log, int(entry["index"]))
        for segment in phase_segments(log["t_s"][rows], log["phase"][rows]):
            y = 0 if segment.phase == "rail" else position + 1
            width_s = segment.end_s - segment.start_s
            colour = PHASE_COLOURS[segment.phase]
            axes.broken_barh([(segment.start_s, width_s)], (y - 0.4, 0.8), color=colour, lw=0)
            present[segment.phase] = None
    labels = ["rail"] + [f"{e['index'] + 1}: S{e['station'] + 1} r{e['row'] + 1}" for e in entries]
    axes.set_yticks(range(len(labels)), labels, fontsize=7)
    axes.invert_yaxis()
    axes.set_xlabel("time (s)")
    axes.set_title("Job timeline: patch by patch (station, row)")
    handles = [Patch(color=PHASE_COLOURS[name], label=name) for name in present]
    axes.legend(handles=handles, fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return figure
