"""The report's touch map (issue 15): the map's error against the truth, and two runs compared.

A run writes the surface it felt (``touch_map.npz``); the report maps each felt cell's depth
error on the cab's plane. A run that fed an earlier run's map forward (``prior.touch_map``,
recorded as ``meta["touch_map_fed_forward"]``) is set beside the run that learned the map, read
from the ``metrics.json`` in that map's folder.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from cabclean.metrics.touch import TouchErrors, TouchMapRecord
from cabclean.report.plots import new_figure
from cabclean.run_files import METRICS_FILE

Figures = Mapping[str, Any]

# (label, how to read the figure from metrics.json, how to show it)
COMPARED: tuple[tuple[str, Callable[[Figures], Any], Callable[[Any], str]], ...] = (
    ("status", lambda m: m["status"], str),
    ("robot time", lambda m: m["timing"]["sim_time_s"], lambda x: f"{x:.1f} s"),
    ("true force std", lambda m: m["force"]["std_n"] / m["force"]["setpoint_n"],
     lambda x: f"{100 * x:.2f} %"),
    ("true total force peak", lambda m: m["safety"]["total"]["max_n"], lambda x: f"{x:.1f} N"),
    ("mean tracking error", lambda m: m["trajectory"]["mean_tracking_error_m"],
     lambda x: f"{1e3 * x:.2f} mm"),
    ("mean projected error", lambda m: m["trajectory"]["mean_projected_error_m"],
     lambda x: f"{1e3 * x:.2f} mm"),
    ("pad tilt mean", lambda m: m["alignment"]["mean_pad_tilt_deg"], lambda x: f"{x:.2f}°"),
    ("pad tilt max", lambda m: m["alignment"]["max_pad_tilt_deg"], lambda x: f"{x:.2f}°"),
    ("area covered", lambda m: m["coverage"]["covered_fraction"], lambda x: f"{100 * x:.2f} %"),
    ("touch map depth error RMS", lambda m: m["touch_map"]["rms_error_m"],
     lambda x: f"{1e3 * x:.2f} mm"),
)  # fmt: skip


def touch_error_figure(touch: TouchMapRecord, errors: TouchErrors) -> Figure:
    """Each felt cell's depth error (felt less true) on the map's plane."""
    rows, cols = touch.felt_count.shape
    extent = (
        touch.u0_m,
        touch.u0_m + cols * touch.cell_m,
        touch.v0_m,
        touch.v0_m + rows * touch.cell_m,
    )
    aspect = (extent[3] - extent[2]) / (extent[1] - extent[0])
    figure = new_figure(10.0, 1.4 + 7.0 * aspect)
    axes = figure.add_subplot()
    error_mm = 1e3 * errors.depth_error_m
    limit_mm = max(float(np.nanmax(np.abs(error_mm))), 1.0) if np.isfinite(error_mm).any() else 1.0
    image = axes.imshow(
        error_mm, origin="lower", extent=extent, cmap="RdBu_r", vmin=-limit_mm, vmax=limit_mm,
        interpolation="nearest",
    )  # fmt: skip
    figure.colorbar(image, ax=axes, label="depth felt less true (mm)", shrink=0.8)
    axes.set_xlabel("u (m)")
    axes.set_ylabel("v (m)")
    axes.set_title("Touch map: depth error per felt cell (white: not felt)")
    return figure


def learning_run_metrics(map_path: str) -> Figures | None:
    """The metrics of the run that wrote ``map_path`` (None when its folder has none)."""
    path = Path(map_path).parent / METRICS_FILE
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def compared_rows(learning: Figures, this_run: Figures) -> list[list[str]]:
    """One row per compared figure: its label, the learning run's value and this run's."""
    rows = []
    for label, read, show in COMPARED:
        rows.append([label, *(_shown(read, show, metrics) for metrics in (learning, this_run))])
    return rows


def _shown(read: Callable[[Figures], Any], show: Callable[[Any], str], metrics: Figures) -> str:
    try:
        value = read(metrics)
    except (KeyError, TypeError, ZeroDivisionError):
        return "-"
    return "-" if value is None else show(value)
