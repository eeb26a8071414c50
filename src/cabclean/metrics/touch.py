"""The touch map judged against the truth (issue 15): depth and normal errors per felt cell.

The robot's map (``touch_map.npz``, ``planning.touch_map``) holds per grid cell the mean depth
and normal it felt. The truth of a cell is the mean, over the log's sweep rows the robot would
have fused there (the filtered sensor force at least ``meta.contact_threshold_n``), of the true
surface's plane fitted under the pad: its depth at S (``true_pad_depth_m``, the mean depth
under the pad's cells) and its normal (``true_pad_n*``). That is what a flat sprung pad's wrench
can tell, as the tilt is judged (``metrics.alignment``): its squash is the mean of its cells',
so its face's centre lies at the footprint's mean depth, not on a bump under its centre. The
figures are over the felt cells: the RMS and the largest depth error, the RMS normal error, the
same against the true surface at S alone (``true_depth_m``, ``true_n*``: ``point_*``), and the
share of the map's cells felt at all.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from cabclean.log import TrialLog
from cabclean.planning.touch_map import TouchMapRecord

JUDGED_FIGURES = (
    "rms_error_m", "max_error_m", "normal_rms_error_deg",
    "point_rms_error_m", "point_max_error_m", "point_normal_rms_error_deg",
)  # fmt: skip


class TouchErrors(NamedTuple):
    """Per map cell, the felt figure less the truth; NaN where the cell is not judged."""

    depth_error_m: np.ndarray  # (rows, cols) against the plane fitted under the pad
    normal_error_deg: np.ndarray  # (rows, cols) against the plane fitted under the pad
    point_depth_error_m: np.ndarray  # (rows, cols) against the surface at S
    point_normal_error_deg: np.ndarray  # (rows, cols) against the normal at S


def touch_map_errors(log: TrialLog, touch: TouchMapRecord) -> TouchErrors | None:
    """The depth and normal error of every felt cell; None without ground truth in the log.

    A log from before ``true_pad_depth_m`` was written has the point figures alone (the pad's
    depth error is NaN everywhere).
    """
    names = ("true_depth_m", *(f"true{kind}_n{axis}" for kind in ("", "_pad") for axis in "xyz"))
    if not log.meta.get("ground_truth", True) or not all(n in log.columns for n in names):
        return None
    threshold_n = float(log.meta.get("contact_threshold_n", 2.0))
    felt = log.phase_mask("sweep") & (log["sensor_fz_n"] >= threshold_n)
    p_0 = log.stack("px_m", "py_m", "pz_m")[felt]
    uvd = (p_0 - touch.origin_m) @ touch.R_0P
    rows = np.floor((uvd[:, 1] - touch.v0_m) / touch.cell_m).astype(int)
    cols = np.floor((uvd[:, 0] - touch.u0_m) / touch.cell_m).astype(int)
    shape = touch.felt_count.shape
    inside = (rows >= 0) & (rows < shape[0]) & (cols >= 0) & (cols < shape[1])
    index = rows[inside] * shape[1] + cols[inside]
    n_cells = shape[0] * shape[1]
    count = np.bincount(index, minlength=n_cells)
    cells = (count > 0) & (touch.felt_count.ravel() > 0)
    felt_n = touch.normal_0.reshape(-1, 3)[cells]

    def per_cell(column: str) -> np.ndarray:
        # as float: with no felt row at all, bincount's zeros would be integers
        return np.bincount(index, log[column][felt][inside], n_cells)[cells].astype(float)

    def angle_to(prefix: str) -> np.ndarray:
        error = np.full(n_cells, np.nan)
        truth = np.column_stack([per_cell(f"{prefix}{axis}") for axis in "xyz"])
        truth /= np.linalg.norm(truth, axis=1, keepdims=True)
        error[cells] = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", truth, felt_n), -1, 1)))
        return error.reshape(shape)

    def depth_to(column: str) -> np.ndarray:
        error = np.full(n_cells, np.nan)
        if column in log.columns:
            error[cells] = touch.depth_m.ravel()[cells] - per_cell(column) / count[cells]
        return error.reshape(shape)

    return TouchErrors(
        depth_to("true_pad_depth_m"), angle_to("true_pad_n"), depth_to("true_depth_m"),
        angle_to("true_n"),
    )  # fmt: skip


def touch_map_block(log: TrialLog, touch: TouchMapRecord) -> dict[str, Any] | None:
    """``touch_map``: ``JUDGED_FIGURES``, ``covered_fraction`` and ``cells_felt``; None without
    ground truth in the log."""
    errors = touch_map_errors(log, touch)
    if errors is None:
        return None
    block: dict[str, Any] = {
        "covered_fraction": float(np.mean(touch.felt_count > 0)),
        "cells_felt": int(np.sum(touch.felt_count > 0)),
    }
    judged = np.isfinite(errors.point_depth_error_m)  # every felt cell the log passed over

    def rms(values: np.ndarray) -> float | None:
        return float(np.sqrt(np.mean(values**2))) if np.isfinite(values).all() else None

    def largest(values: np.ndarray) -> float | None:
        return float(np.max(np.abs(values))) if np.isfinite(values).all() else None

    if not judged.any():
        return {**dict.fromkeys(JUDGED_FIGURES), **block}
    return {
        "rms_error_m": rms(errors.depth_error_m[judged]),
        "max_error_m": largest(errors.depth_error_m[judged]),
        "normal_rms_error_deg": rms(errors.normal_error_deg[judged]),
        "point_rms_error_m": rms(errors.point_depth_error_m[judged]),
        "point_max_error_m": largest(errors.point_depth_error_m[judged]),
        "point_normal_rms_error_deg": rms(errors.point_normal_error_deg[judged]),
        **block,
    }
