"""The report's drill-down of a job: one figure per patch, its force, tilt and path.

Each patch is drawn from its own rows and on its own plane (``metrics.job.patch_log``): the
force against its set point (Sec. 4, force criteria), the tool's tilt from the plane fitted
under the pad against the tilt bounds, and the contact path over its raster.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure

from cabclean.log import TrialLog
from cabclean.metrics.alignment import tilt_rad
from cabclean.metrics.job import patch_log
from cabclean.metrics.verdict import Tolerances
from cabclean.report.plots import (
    CURVE_COLOURS,
    draw_force,
    draw_region,
    new_figure,
    phase_segments,
    shade_phases,
)


def patch_name(entry: dict[str, Any]) -> str:
    """``"patch 3: S1 r3 c1"``: its number, station, row and column, counted from 1."""
    where = f"S{entry['station'] + 1} r{entry['row'] + 1} c{entry['column'] + 1}"
    return f"patch {entry['index'] + 1}: {where}"


def patch_figure(log: TrialLog, entry: dict[str, Any], tolerances: Tolerances) -> Figure:
    """A patch's force, tilt and path side by side, from the job's ``log``."""
    one = patch_log(log, entry)
    figure = new_figure(13.0, 3.4)
    force_axes, tilt_axes, path_axes = figure.subplots(1, 3, width_ratios=(1.3, 1.3, 1.0))
    segments = phase_segments(one["t_s"], one["phase"])
    for axes in (force_axes, tilt_axes):
        shade_phases(axes, segments)
    draw_force(force_axes, one, np.ones(len(one), dtype=bool))
    force_axes.set_title("Normal force")
    force_axes.legend(fontsize=7, loc="lower center")
    pad = ("true_pad_nx", "true_pad_ny", "true_pad_nz")
    normal = (
        one.stack(*pad) if pad[0] in one.columns else one.stack("true_nx", "true_ny", "true_nz")
    )
    tilt_deg = np.degrees(tilt_rad(one.stack("zx", "zy", "zz"), normal))
    tilt_axes.plot(one["t_s"], tilt_deg, color=CURVE_COLOURS["sensed"], lw=0.9)
    tilt_axes.axhline(tolerances.mean_tilt_deg, color="black", ls=":", lw=1)
    tilt_axes.axhline(tolerances.max_tilt_deg, color="black", ls="--", lw=1)
    tilt_axes.set_xlabel("time (s)")
    tilt_axes.set_ylabel("tilt (deg)")
    tilt_axes.set_title("Tilt from the plane under the pad (mean, max bounds)")
    draw_region(path_axes, one.meta)
    planned_uv_m = one.meta.get("path_uv_m", one.meta.get("raster_uv_m", []))
    raster_uv_m = np.asarray(planned_uv_m, dtype=float).reshape(-1, 2)
    path_axes.plot(raster_uv_m[:, 0], raster_uv_m[:, 1], color="0.45", lw=0.9, ls="--")
    path_uv_m = one.stack("pos_u_m", "pos_v_m")[one.phase_mask("sweep")]
    path_axes.plot(path_uv_m[:, 0], path_uv_m[:, 1], color=CURVE_COLOURS["true"], lw=0.9)
    path_axes.set_aspect("equal", adjustable="datalim")
    path_axes.set_xlabel("u on its plane (m)")
    path_axes.set_ylabel("v (m)")
    path_axes.set_title("Path (solid) over the raster (dashed)")
    return figure
