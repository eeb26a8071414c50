"""The report's plots, one function per figure, each returning a matplotlib ``Figure``.

Figures are drawn on the Agg canvas without pyplot, so no display or global state is involved.
They show what the paper's validation criteria (Sec. 4) judge: the force against its set point
over the sweep, the projected path against the 2-D raster, the area covered, plus the tool's
tilt and the phases of the trial (Sec. 3.3).
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Patch, Polygon, Rectangle
from matplotlib.ticker import MaxNLocator

from cabclean.config import RegionConfig
from cabclean.log import PHASES, TrialLog
from cabclean.metrics.alignment import tilt_rad
from cabclean.metrics.coverage import SoilRecord
from cabclean.metrics.excluded import ExcludedStrips, excluded_strips, strips_area_m2
from cabclean.metrics.job import (
    front_uv_m,
    patch_entries,
    patch_rows,
    planned_path_on_front_uv_m,
    sample_s,
)
from cabclean.metrics.score import projected_errors_m
from cabclean.metrics.trajectory import tracking_error_m
from cabclean.metrics.transition import SETTLE_BAND_FRACTION, transition_window
from cabclean.metrics.verdict import Tolerances

# Okabe and Ito's palette, told apart with every common colour-vision deficiency
PHASE_COLOURS: dict[str, str] = {
    "move": "#999999",
    "approach": "#56B4E9",
    "contact": "#E69F00",
    "sweep": "#009E73",
    "retract": "#CC79A7",
    "done": "#DDDDDD",
    "abort": "#D55E00",
    "rail": "#F0E442",
}
CURVE_COLOURS: dict[str, str] = {
    "true": "#0072B2",  # the true contact force, the projected error, the path, the tilt
    "sensed": "#D55E00",  # the F/T sensor, the tracking error, the tilt from the pad's plane
    "region": "#009E73",
    "wash line": "#CC79A7",
    "excluded": "#E69F00",
    "skipped": "#56B4E9",  # the strips a job's skips left (``metrics.json``'s ``skipped``)
}
PHASE_ALPHA = 0.15  # the phases' shading behind the curves
ROLLING_S = 5.0  # the rolling means' window (a pass or so), drawn against the mean bounds
_DPI = 110


class PhaseSegment(NamedTuple):
    """A run of consecutive log rows in one phase."""

    phase: str
    start_s: float
    end_s: float  # the start of the next segment, or the last time of the log


def phase_segments(t_s: np.ndarray, phase: np.ndarray) -> list[PhaseSegment]:
    """The trial's phases as consecutive time segments."""
    if len(t_s) == 0:
        return []
    starts = np.r_[0, np.flatnonzero(np.diff(phase) != 0) + 1]
    ends = np.r_[starts[1:], len(t_s) - 1]
    return [
        PhaseSegment(PHASES[int(phase[start])], float(t_s[start]), float(t_s[end]))
        for start, end in zip(starts, ends, strict=True)
    ]


def png_bytes(figure: Figure) -> bytes:
    """The figure rendered as PNG by the Agg canvas."""
    buffer = io.BytesIO()
    FigureCanvasAgg(figure).print_png(buffer)
    return buffer.getvalue()


def new_figure(width_in: float, height_in: float) -> Figure:
    return Figure(figsize=(width_in, height_in), dpi=_DPI, layout="constrained")


def shade_phases(axes: Axes, segments: list[PhaseSegment]) -> list[Patch]:
    """Shade each phase behind the curves; returns one legend handle per phase present."""
    for segment in segments:
        colour = PHASE_COLOURS[segment.phase]
        axes.axvspan(segment.start_s, segment.end_s, color=colour, alpha=PHASE_ALPHA, lw=0)
        axes.axvspan(segment.start_s, segment.end_s, ymin=0.96, color=colour, lw=0)  # a strip
    present = dict.fromkeys(segment.phase for segment in segments)
    return [Patch(color=PHASE_COLOURS[name], label=name) for name in present]


def _legend_outside(axes: Axes, phase_handles: list[Patch]) -> None:
    """One legend for the curves and the phase shading, right of the axes, off the data."""
    curves = axes.get_legend_handles_labels()[0]
    axes.legend(
        handles=[*curves, *phase_handles], fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1)
    )


def draw_force(axes: Axes, log: TrialLog, rows: np.ndarray) -> None:
    t_s = log["t_s"][rows]
    setpoint_n = log["setpoint_n"][rows]
    axes.fill_between(
        t_s,
        setpoint_n * (1 - SETTLE_BAND_FRACTION),
        setpoint_n * (1 + SETTLE_BAND_FRACTION),
        color="0.6",
        alpha=0.35,
        lw=0,
        label=f"set point ±{SETTLE_BAND_FRACTION:.0%}",
    )
    axes.plot(t_s, setpoint_n, color="black", lw=0.8, ls="--", label="set point")
    axes.plot(
        t_s,
        log["sensor_fz_n"][rows],
        color=CURVE_COLOURS["sensed"],
        lw=0.7,
        label="F/T sensor (filtered)",
    )
    true_force_n = log["true_force_n"][rows]
    if np.isfinite(true_force_n).any():
        axes.plot(
            t_s, true_force_n, color=CURVE_COLOURS["true"], lw=1.0, label="contact force (true)"
        )
    axes.set_xlabel("time (s)")
    axes.set_ylabel("normal force (N)")


def first_transition_rows(log: TrialLog) -> np.ndarray:
    """Bool mask of the first patch's contact transition (the whole log's, for one patch)."""
    first = patch_rows(log, int(patch_entries(log)[0]["index"]))
    window = np.zeros(len(log), dtype=bool)
    window[first] = transition_window(log["t_s"][first], log["phase"][first])
    return window


def force_figure(log: TrialLog) -> Figure:
    """Normal force against time, true and sensed, with the ±5 % set-point band and the phases.

    A second panel zooms on the contact transition: first contact to 0.5 s into the sweep (in a
    job, the first patch's; the per-patch table gives every patch's figures).
    """
    window = first_transition_rows(log)
    figure = new_figure(11.0, 7.0 if window.any() else 4.0)
    panels = figure.subplots(2 if window.any() else 1, 1, squeeze=False)[:, 0]
    all_rows = np.ones(len(log), dtype=bool)
    for axes, rows, title in zip(
        panels, (all_rows, window), ("whole trial", "contact transition"), strict=False
    ):
        handles = shade_phases(axes, phase_segments(log["t_s"][rows], log["phase"][rows]))
        draw_force(axes, log, rows)
        axes.set_title(f"Normal force: {title}")
        _legend_outside(axes, handles)
    return figure


def draw_region(axes: Axes, meta: dict[str, Any]) -> None:
    """The target region's rectangle in plane coordinates (u, v), if the log names one."""
    region = meta.get("region")
    if region is None:
        return
    axes.add_patch(
        Rectangle(
            (region["u_min_m"], region["v_min_m"]),
            region["u_max_m"] - region["u_min_m"],
            region["v_max_m"] - region["v_min_m"],
            fill=False,
            ec=CURVE_COLOURS["region"],
            lw=1.5,
            label="target region",
        )
    )


def draw_excluded(axes: Axes, meta: dict[str, Any]) -> None:
    """The features excluded from the target region (``metrics.excluded``: the panel gaps the
    robot was told of), hatched within it and labelled with their area, if the log has any."""
    region = meta.get("region")
    if region is not None:
        draw_strips(axes, excluded_strips(meta), RegionConfig(**region))


def draw_strips(axes: Axes, strips: ExcludedStrips, target: RegionConfig) -> None:
    """Panel gaps' strips hatched within ``target``, one legend entry with their area."""
    if not strips.present:
        return
    half_m, label = 0.5 * strips.width_m, f"excluded, {strips_area_m2(strips, target):.4f} m²"
    boxes = [(u - half_m, target.v_min_m, strips.width_m, target.v_max_m - target.v_min_m)
             for u in strips.u_m]  # fmt: skip
    boxes += [(target.u_min_m, v - half_m, target.u_max_m - target.u_min_m, strips.width_m)
              for v in strips.v_m]  # fmt: skip
    for u_m, v_m, width_m, height_m in boxes:
        axes.add_patch(
            Rectangle(
                (u_m, v_m), width_m, height_m, fill=False, hatch="////",
                ec=CURVE_COLOURS["excluded"], lw=0.6, label=label,
            )
        )  # fmt: skip
        label = "_"  # one legend entry


def _sweep_path_uv_m(log: TrialLog) -> np.ndarray:
    """The contact path over the sweep on the log's reference plane (the cab's, for a job),
    a NaN row between two sweeps (so a plotted line breaks between patches)."""
    sweep = log.phase_mask("sweep")
    path_uv_m = front_uv_m(log, sweep)
    breaks = np.flatnonzero(np.diff(np.flatnonzero(sweep)) > 1) + 1
    return np.insert(path_uv_m, breaks, np.nan, axis=0)


def _planned_paths_uv_m(log: TrialLog) -> list[np.ndarray]:
    """Each patch's raster (its blended path, where blended) on the log's reference plane."""
    planned = log.meta.get("path_uv_m", log.meta.get("raster_uv_m", []))
    return [planned_path_on_front_uv_m(log, entry) for entry in patch_entries(log)] or [
        np.asarray(planned, dtype=float).reshape(-1, 2)
    ]


def _draw_path_panel(axes: Axes, log: TrialLog) -> None:
    """Region, rasters and contact path, framed on the region; the wash line drawn or noted."""
    draw_region(axes, log.meta)
    rasters = _planned_paths_uv_m(log)
    for k, raster_uv_m in enumerate(rasters):
        axes.plot(
            raster_uv_m[:, 0], raster_uv_m[:, 1], color="0.45", lw=1.0, ls="--",
            label="raster" if k == 0 else None,
        )  # fmt: skip
    raster_uv_m = np.vstack(rasters)
    path_uv_m = _sweep_path_uv_m(log)
    axes.plot(
        path_uv_m[:, 0], path_uv_m[:, 1], color=CURVE_COLOURS["true"], lw=1.0, label="contact path"
    )
    region = log.meta.get("region")
    corners = (
        [[region["u_min_m"], region["v_min_m"]], [region["u_max_m"], region["v_max_m"]]]
        if region is not None
        else []
    )
    framed = np.vstack([np.reshape(corners, (-1, 2)), raster_uv_m, path_uv_m])
    framed = framed[np.all(np.isfinite(framed), axis=1)]
    if len(framed):
        low, high = framed.min(axis=0), framed.max(axis=0)
        margin_m = max(0.1 * float(np.max(high - low)), 0.02)
        axes.set_xlim(low[0] - margin_m, high[0] + margin_m)
        axes.set_ylim(low[1] - margin_m, high[1] + margin_m)
    wash_line_m = log.meta.get("wash_line_m")
    if wash_line_m is not None and wash_line_m <= axes.get_ylim()[1]:
        axes.axhline(
            wash_line_m, color=CURVE_COLOURS["wash line"], lw=1.4, ls="-.", label="wash line"
        )
    elif wash_line_m is not None:
        note = f"wash line at v = {wash_line_m:.2f} m, above the view"
        axes.text(0.5, 0.98, note, transform=axes.transAxes, ha="center", va="top", fontsize=8)
    axes.set_aspect("equal", adjustable="box")
    axes.set_xlabel("u, across (m)")
    axes.set_ylabel("v, up (m)")
    axes.set_title("Path on the reference plane (sweep)")
    axes.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncols=4)


def path_figure(log: TrialLog, tolerances: Tolerances) -> Figure:
    """The contact path over the raster in plane coordinates, and its errors against time."""
    figure = new_figure(12.0, 5.5)
    path_axes, error_axes = figure.subplots(1, 2, width_ratios=(1.2, 1.0))
    _draw_path_panel(path_axes, log)
    sweep = log.phase_mask("sweep")
    path_uv_m = log.stack("pos_u_m", "pos_v_m")[sweep]  # on each patch's own plane

    t_s = log["t_s"][sweep]
    window = max(1, round(ROLLING_S / sample_s(log)))
    tracking_mm = 1e3 * tracking_error_m(path_uv_m, log.stack("ref_u_m", "ref_v_m")[sweep])
    projected_m = projected_errors_m(log, sweep)
    errors = [(tracking_mm, "tracking", "sensed", tolerances.mean_tracking_error_m)]
    if projected_m is not None and len(projected_m) == len(t_s):
        errors.append((1e3 * projected_m, "projected", "true", tolerances.mean_projected_error_m))
        error_axes.axhline(
            1e3 * tolerances.max_projected_error_m, color=CURVE_COLOURS["true"], ls="--", lw=1,
            label="max projected bound",
        )  # fmt: skip
    breaks = np.flatnonzero(np.diff(np.flatnonzero(sweep)) > 1) + 1  # between two patches
    for error_mm, name, colour, mean_bound_m in errors:
        colour = CURVE_COLOURS[colour]
        error_axes.plot(t_s, error_mm, color=colour, lw=0.4, alpha=0.25, label=f"{name} error")
        rolling_mm = np.concatenate(
            [rolling_mean(part, window) for part in np.split(error_mm, breaks)]
        )
        error_axes.plot(
            np.insert(t_s, breaks, np.nan), np.insert(rolling_mm, breaks, np.nan), color=colour,
            lw=1.4, label=f"{name}, {ROLLING_S:g} s rolling mean",
        )  # fmt: skip
        error_axes.axhline(
            1e3 * mean_bound_m, color=colour, ls=":", lw=1.4, label=f"mean {name} bound"
        )
    error_axes.set_xlabel("time (s)")
    error_axes.set_ylabel("error (mm)")
    error_axes.set_title("Errors during the sweep")
    error_axes.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncols=2)
    return figure


def rolling_mean(values: np.ndarray, window: int) -> np.ndarray:
    """The mean of each sample's ``window`` neighbours centred on it, fewer at the ends."""
    if len(values) == 0:
        return values
    kernel = np.ones(min(window, len(values)))
    sums = np.convolve(values, kernel, mode="same")
    return sums / np.convolve(np.ones(len(values)), kernel, mode="same")


def soil_extent_m(soil: SoilRecord) -> tuple[float, float, float, float]:
    """The soil grid's (u_min, u_max, v_min, v_max) on its plane."""
    rows, cols = soil.remaining.shape
    return (soil.u0_m, soil.u0_m + cols * soil.cell_m, soil.v0_m, soil.v0_m + rows * soil.cell_m)


def soil_maps(soil: SoilRecord, figure: Figure, colorbar_shrink: float) -> tuple[Axes, Axes]:
    """Two panels side by side: the ink left per cell, and the cells the loaded pad wiped."""
    extent = soil_extent_m(soil)
    ink_axes, wiped_axes = figure.subplots(1, 2, sharex=True, sharey=True)
    image = ink_axes.imshow(
        soil.remaining, origin="lower", extent=extent, cmap="Blues", vmin=0.0, vmax=1.0
    )
    figure.colorbar(image, ax=ink_axes, label="ink left (1 = as soiled)", shrink=colorbar_shrink)
    wiped_axes.imshow(soil.wiped, origin="lower", extent=extent, cmap="Greys", vmin=0, vmax=4)
    return ink_axes, wiped_axes


def draw_skipped(axes: Axes, areas: Sequence[Mapping[str, Any]]) -> None:
    """The stretches of pass a job's skips left (``skipped.areas``), hatched, on the cab's
    plane."""
    outlines = [outline for area in areas for outline in area["outlines_uv_m"]]
    for k, outline in enumerate(outlines):
        axes.add_patch(
            Polygon(
                outline, closed=True, fill=False, ec=CURVE_COLOURS["skipped"], hatch="////",
                lw=1.2, label="skipped" if k == 0 else None,
            )
        )  # fmt: skip


def coverage_figure(
    soil: SoilRecord, log: TrialLog, skipped: Sequence[Mapping[str, Any]] = ()
) -> Figure:
    """The soil map: ink left per cell, and the cells the loaded pad wiped, with the path and
    the strips ``skipped``."""
    extent = soil_extent_m(soil)
    figure = new_figure(12.0, 5.0)
    ink_axes, wiped_axes = soil_maps(soil, figure, 0.8)
    ink_axes.set_title("Cleanliness: ink left")
    path_uv_m = _sweep_path_uv_m(log)
    wiped_axes.plot(
        path_uv_m[:, 0], path_uv_m[:, 1], color=CURVE_COLOURS["true"], lw=0.6, label="path"
    )
    wiped_axes.set_title("Coverage: cells wiped under load")
    for axes in (ink_axes, wiped_axes):
        draw_region(axes, log.meta)
        draw_excluded(axes, log.meta)
        draw_skipped(axes, skipped)
        axes.set_xlim(extent[0] - 2 * soil.cell_m, extent[1] + 2 * soil.cell_m)  # outline clear
        axes.set_ylim(extent[2] - 2 * soil.cell_m, extent[3] + 2 * soil.cell_m)  # of the frame
        axes.set_xlabel("u, across (m)")
    ink_axes.set_ylabel("v, up (m)")
    wiped_axes.legend(fontsize=8, loc="upper right")
    return figure


def tilt_figure(log: TrialLog, tolerances: Tolerances) -> Figure | None:
    """Tilt of the tool axis from the true normals against time; None without ground truth.

    Two normals: the surface's under the pad centre, and that of the plane fitted to the surface
    under the pad's cells (when the log has it).
    """
    normal = log.stack("true_nx", "true_ny", "true_nz")
    if not log.meta.get("ground_truth", True) or not np.isfinite(normal).any():
        return None
    tool_axis = log.stack("zx", "zy", "zz")
    figure = new_figure(11.0, 3.8)
    axes = figure.subplots()
    handles = shade_phases(axes, phase_segments(log["t_s"], log["phase"]))
    axes.plot(
        log["t_s"], np.degrees(tilt_rad(tool_axis, normal)), color=CURVE_COLOURS["true"], lw=0.9,
        label="from the normal under the pad centre",
    )  # fmt: skip
    if "true_pad_nx" in log.columns:
        pad_normal = log.stack("true_pad_nx", "true_pad_ny", "true_pad_nz")
        axes.plot(
            log["t_s"], np.degrees(tilt_rad(tool_axis, pad_normal)), lw=0.9,
            color=CURVE_COLOURS["sensed"], label="from the plane fitted under the pad",
        )  # fmt: skip
    axes.axhline(tolerances.mean_tilt_deg, color="black", ls=":", lw=1, label="mean bound")
    axes.axhline(tolerances.max_tilt_deg, color="black", ls="--", lw=1, label="max bound")
    axes.set_xlabel("time (s)")
    axes.set_ylabel("tilt (deg)")
    axes.set_title("Tilt of the tool axis from the true surface")
    _legend_outside(axes, handles)
    return figure


def phases_figure(log: TrialLog) -> Figure:
    """The phase timeline with each phase's duration, and the raster pass, against time."""
    figure = new_figure(11.0, 3.6)
    bar_axes, pass_axes = figure.subplots(2, 1, sharex=True, height_ratios=(1, 2))
    segments = phase_segments(log["t_s"], log["phase"])
    span_s = segments[-1].end_s - segments[0].start_s if segments else 0.0
    durations_s: dict[str, float] = {}
    for segment in segments:
        width_s = segment.end_s - segment.start_s
        durations_s[segment.phase] = durations_s.get(segment.phase, 0.0) + width_s
        colour = PHASE_COLOURS[segment.phase]
        bar_axes.broken_barh([(segment.start_s, width_s)], (0, 1), color=colour, ec="0.3", lw=0.5)
        if width_s > 0.08 * span_s:
            middle_s = segment.start_s + 0.5 * width_s
            bar_axes.text(middle_s, 0.5, segment.phase, ha="center", va="center", fontsize=8)
    handles = [
        Patch(color=PHASE_COLOURS[name], label=f"{name}: {seconds:.2f} s")
        for name, seconds in durations_s.items()
    ]
    bar_axes.legend(handles=handles, fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.3))
    bar_axes.set_yticks([])
    bar_axes.set_title("Phases")
    pass_axes.step(
        log["t_s"], log["pass_index"], where="post", color=PHASE_COLOURS["sweep"], lw=1.0
    )
    pass_axes.set_xlabel("time (s)")
    pass_axes.set_ylabel("raster pass (-1: off the sweep)")
    pass_axes.yaxis.set_major_locator(MaxNLocator(integer=True))
    return figure
