"""The touch map judged against the truth (issue 15): depth and normal errors per felt cell.

The robot's map (``touch_map.npz``, ``planning.touch_map``) holds per grid cell the surface's
depth at the cell's felt point, the felt depth itself and the felt normal. The map is exported
as the surface (``touch_surface.yaml``), so its headline figures judge the surface depth
against the true surface at each felt point (``touch_truth.npz``, written by the simulator at
the end of the trial): the RMS depth error over every felt cell, the largest where the pad can
follow the surface, and the RMS error of the felt normal against the true normal there.

A flat pad cannot resolve relief it does not squash round: a step, a groove, a crease under it
(``sim.trial.surface_relief_m``: the true surface's departure from a quadratic over the pad).
There its felt depth errs by about that relief, whatever the estimate. The largest error is
judged over the cells whose relief is within ``FOLLOWED_RELIEF_M``; the others are counted
apart (``relief_cells``, ``relief_max_error_m``), and every cell stays in the RMS. A cell
felt in a feature excluded from the target (``metrics.excluded``: a panel gap the pad bridges,
so its felt point's truth is the gap's floor) is judged by neither: its RMS is reported apart
(``excluded_cells``, ``excluded_rms_error_m``).

The ``pad_*`` figures judge the felt depth and normal against the true plane fitted under the
pad, averaged over the log's sweep rows the robot would have fused there (the filtered sensor
force at least ``meta.contact_threshold_n``): its depth at S (``true_pad_depth_m``, the mean
depth under the pad's cells) and its normal (``true_pad_n*``). That is what a flat sprung pad's
wrench can tell, as the tilt is judged (``metrics.alignment``): its squash is the mean of its
cells'. As the robot's estimate assumes the pad's own stiffness and layout, those figures are
close to a check of the estimate against itself. ``covered_fraction`` is the share of the map's
cells felt at all.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from cabclean.log import TrialLog
from cabclean.metrics.excluded import excluded_strips
from cabclean.planning.touch_map import TouchMapRecord

FOLLOWED_RELIEF_M = 0.001  # relief under the pad it follows: the map's own RMS bound


class TouchTruth(NamedTuple):
    """``touch_truth.npz``: the true surface at each felt cell's felt point."""

    depth_m: np.ndarray  # (rows, cols) along the map plane's normal, NaN where never felt
    normal_0: np.ndarray  # (rows, cols, 3) into the surface
    relief_m: np.ndarray | None = None  # (rows, cols) under the pad; None in an older file


def load_touch_truth(path: Path) -> TouchTruth:
    """Read ``touch_truth.npz`` (``sim.trial.save_touch_truth``)."""
    with np.load(path) as data:
        relief_m = np.asarray(data["relief_m"], dtype=float) if "relief_m" in data else None
        return TouchTruth(
            np.asarray(data["depth_m"], dtype=float), np.asarray(data["normal_0"], dtype=float),
            relief_m,
        )  # fmt: skip


class TouchErrors(NamedTuple):
    """Per map cell, the felt figure less the truth; NaN where the cell is not judged."""

    depth_error_m: np.ndarray  # (rows, cols) the surface's, against the truth at the felt point
    normal_error_deg: np.ndarray  # (rows, cols) against the true normal at the felt point
    pad_depth_error_m: np.ndarray  # (rows, cols) the felt, against the plane under the pad
    pad_normal_error_deg: np.ndarray  # (rows, cols) against the plane under the pad


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The angle between rows of unit vectors."""
    return np.degrees(np.arccos(np.clip(np.einsum("...i,...i->...", a, b), -1.0, 1.0)))


def touch_map_errors(
    log: TrialLog, touch: TouchMapRecord, truth: TouchTruth | None
) -> TouchErrors | None:
    """The depth and normal error of every felt cell; None without ground truth in the log.

    Without ``truth`` (a run from before it was written) the surface's errors are NaN
    everywhere; a log from before ``true_pad_depth_m`` was written leaves the pad's depth
    error NaN.
    """
    names = tuple(f"true_pad_n{axis}" for axis in "xyz")
    if not log.meta.get("ground_truth", True) or not all(n in log.columns for n in names):
        return None
    shape = touch.felt_count.shape
    felt_cells = touch.felt_count > 0
    depth_error_m = np.full(shape, np.nan)
    normal_error_deg = np.full(shape, np.nan)
    if truth is not None:
        depth_error_m[felt_cells] = (touch.surface_depth_m - truth.depth_m)[felt_cells]
        normal_error_deg[felt_cells] = _angle_deg(touch.normal_0, truth.normal_0)[felt_cells]

    threshold_n = float(log.meta.get("contact_threshold_n", 2.0))
    felt = log.phase_mask("sweep") & (log["sensor_fz_n"] >= threshold_n)
    p_0 = log.stack("px_m", "py_m", "pz_m")[felt]
    uvd = (p_0 - touch.origin_m) @ touch.R_0P
    rows = np.floor((uvd[:, 1] - touch.v0_m) / touch.cell_m).astype(int)
    cols = np.floor((uvd[:, 0] - touch.u0_m) / touch.cell_m).astype(int)
    inside = (rows >= 0) & (rows < shape[0]) & (cols >= 0) & (cols < shape[1])
    index = rows[inside] * shape[1] + cols[inside]
    n_cells = shape[0] * shape[1]
    count = np.bincount(index, minlength=n_cells)
    cells = (count > 0) & felt_cells.ravel()

    def per_cell(column: str) -> np.ndarray:
        # as float: with no felt row at all, bincount's zeros would be integers
        return np.bincount(index, log[column][felt][inside], n_cells)[cells].astype(float)

    pad_normal_error_deg = np.full(n_cells, np.nan)
    pad_n = np.column_stack([per_cell(name) for name in names])
    pad_n /= np.linalg.norm(pad_n, axis=1, keepdims=True)
    pad_normal_error_deg[cells] = _angle_deg(pad_n, touch.normal_0.reshape(-1, 3)[cells])
    pad_depth_error_m = np.full(n_cells, np.nan)
    if "true_pad_depth_m" in log.columns:
        pad_depth_m = per_cell("true_pad_depth_m") / count[cells]
        pad_depth_error_m[cells] = touch.depth_m.ravel()[cells] - pad_depth_m
    return TouchErrors(
        depth_error_m, normal_error_deg, pad_depth_error_m.reshape(shape),
        pad_normal_error_deg.reshape(shape),
    )  # fmt: skip


def touch_map_block(
    log: TrialLog, touch: TouchMapRecord, truth: TouchTruth | None = None
) -> dict[str, Any] | None:
    """``touch_map``: the surface's and the pad's figures (module docstring),
    ``covered_fraction`` and ``cells_felt``; None without ground truth in the log. A figure is
    None where a judged cell has no truth. A truth without reliefs judges every cell's max."""
    errors = touch_map_errors(log, touch, truth)
    if errors is None:
        return None
    felt_anywhere = touch.felt_count > 0
    strips = excluded_strips(log.meta)
    in_strips = felt_anywhere & strips.contains(touch.felt_uv_m[..., 0], touch.felt_uv_m[..., 1])
    felt = felt_anywhere & ~in_strips  # the cells judged
    unfollowed = np.zeros_like(felt)  # the cells whose relief the pad cannot follow
    if truth is not None and truth.relief_m is not None:
        unfollowed = felt & (truth.relief_m > FOLLOWED_RELIEF_M)
    judged_pad = felt_anywhere & np.isfinite(errors.pad_normal_error_deg)  # the log passed over

    def rms(values: np.ndarray) -> float | None:
        ok = values.size and np.isfinite(values).all()
        return float(np.sqrt(np.mean(values**2))) if ok else None

    def largest(values: np.ndarray) -> float | None:
        ok = values.size and np.isfinite(values).all()
        return float(np.max(np.abs(values))) if ok else None

    excluded = {
        "excluded_cells": int(np.sum(in_strips)),
        "excluded_rms_error_m": rms(errors.depth_error_m[in_strips]),
    }
    return {
        "rms_error_m": rms(errors.depth_error_m[felt]),
        "max_error_m": largest(errors.depth_error_m[felt & ~unfollowed]),
        "relief_cells": int(np.sum(unfollowed)),
        "relief_max_error_m": largest(errors.depth_error_m[unfollowed]),
        "normal_rms_error_deg": rms(errors.normal_error_deg[felt]),
        "pad_rms_error_m": rms(errors.pad_depth_error_m[judged_pad]),
        "pad_max_error_m": largest(errors.pad_depth_error_m[judged_pad]),
        "pad_normal_rms_error_deg": rms(errors.pad_normal_error_deg[judged_pad]),
        "covered_fraction": float(np.mean(felt_anywhere)),
        "cells_felt": int(np.sum(felt_anywhere)),
    } | (excluded if strips.present else {})
