"""The touch map judged against the truth (issue 15): depth and normal errors per felt cell.

The robot's map (``touch_map.npz``, ``planning.touch_map``) holds per grid cell the mean depth
and normal it felt. The truth of a cell is the mean, over the log's sweep rows the robot would
have fused there (the filtered sensor force at least ``meta.contact_threshold_n``), of the
simulator's true depth (``true_depth_m``) and true normal (``true_n*``) at S. The figures are
over the felt cells: the RMS and the largest depth error, the RMS normal error, and the share of
the map's cells felt at all.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from cabclean.log import TrialLog


class TouchMapRecord(NamedTuple):
    """``touch_map.npz`` as read back."""

    depth_m: np.ndarray  # (rows v, cols u), NaN where never felt
    normal_0: np.ndarray  # (rows, cols, 3)
    felt_count: np.ndarray  # (rows, cols) samples fused per cell
    u0_m: float
    v0_m: float
    cell_m: float
    origin_m: np.ndarray
    R_0P: np.ndarray


def load_touch_map(path: Path) -> TouchMapRecord:
    with np.load(path) as data:
        return TouchMapRecord(
            data["depth_m"], data["normal_0"], data["count"], float(data["u0_m"]),
            float(data["v0_m"]), float(data["cell_m"]), data["origin_m"], data["R_0P"],
        )  # fmt: skip


def touch_map_block(log: TrialLog, touch: TouchMapRecord) -> dict[str, Any] | None:
    """``touch_map``: ``rms_error_m``, ``max_error_m``, ``normal_rms_error_deg``,
    ``covered_fraction`` and ``cells_felt``; None without ground truth in the log."""
    names = ("true_depth_m", "true_nx", "true_ny", "true_nz")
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
    depth_true = np.bincount(index, log["true_depth_m"][felt][inside], n_cells)
    normal_true = np.column_stack(
        [np.bincount(index, log[f"true_n{axis}"][felt][inside], n_cells) for axis in "xyz"]
    )
    cells = (count > 0) & (touch.felt_count.ravel() > 0)
    if not cells.any():
        return {"rms_error_m": None, "max_error_m": None, "normal_rms_error_deg": None,
                "covered_fraction": 0.0, "cells_felt": 0}  # fmt: skip
    error_m = touch.depth_m.ravel()[cells] - depth_true[cells] / count[cells]
    truth_n = normal_true[cells] / np.linalg.norm(normal_true[cells], axis=1, keepdims=True)
    felt_n = touch.normal_0.reshape(-1, 3)[cells]
    cos = np.clip(np.einsum("ij,ij->i", truth_n, felt_n), -1.0, 1.0)
    return {
        "rms_error_m": float(np.sqrt(np.mean(error_m**2))),
        "max_error_m": float(np.max(np.abs(error_m))),
        "normal_rms_error_deg": float(np.degrees(np.sqrt(np.mean(np.arccos(cos) ** 2)))),
        "covered_fraction": float(np.mean(touch.felt_count > 0)),
        "cells_felt": int(np.sum(touch.felt_count > 0)),
    }
