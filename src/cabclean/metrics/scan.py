"""The scan's coarse shape judged against the truth (issue 30): ``prior.scan_error_m``.

When the whole front is planned from a scan (``prior.scan``), the simulator's run writes
``scan_truth.npz``: over the target area, on a grid of ``SCAN_TRUTH_CELL_M``, the depth of the
shape fitted to the scan (``prior_scan.ScanPrior``) and of the true surface, both along the cab's
normal. The figures are the RMS and the largest of their difference (the scan's less the truth).
With ``prior.scan_gaps`` the file also holds the true panel gaps (``true_gap_u_m``, ``_v_m``),
and the gaps the job used (the log's ``meta.excluded``) are judged against them
(``prior.scan_gaps``): each true gap matched by the nearest one found within ``GAP_MATCH_M``,
its position error, the true ones missed and the ones found where there is none.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

SCAN_TRUTH_CELL_M = 0.01  # grid step of the comparison over the target area
GAP_MATCH_M = 0.02  # a gap found this near a true one is that gap


class ScanTruth(NamedTuple):
    """``scan_truth.npz``: the scan's shape and the true surface over the target area."""

    scan_depth_m: np.ndarray  # (rows, cols) along the cab's normal
    true_depth_m: np.ndarray  # (rows, cols)
    true_gaps: tuple[tuple[float, ...], tuple[float, ...]] | None = None  # u, v; None: not sought


def load_scan_truth(path: Path) -> ScanTruth:
    """Read ``scan_truth.npz`` (``runner.save_scan_truth``)."""
    with np.load(path) as data:
        gaps = None
        if "true_gap_u_m" in data:
            gaps = tuple(map(float, data["true_gap_u_m"])), tuple(map(float, data["true_gap_v_m"]))
        return ScanTruth(
            np.asarray(data["scan_depth_m"], dtype=float),
            np.asarray(data["true_depth_m"], dtype=float),
            gaps,
        )


def scan_error_m(truth: ScanTruth) -> dict[str, float]:
    """The RMS and the largest absolute depth error of the scan's shape over the target."""
    error_m = truth.scan_depth_m - truth.true_depth_m
    return {
        "rms": round(float(np.sqrt(np.mean(error_m**2))), 6),
        "max": round(float(np.max(np.abs(error_m))), 6),
    }


def scan_gaps_found(
    true_gaps: tuple[tuple[float, ...], tuple[float, ...]], used: tuple[tuple[float, ...], ...]
) -> dict[str, Any]:
    """The gaps the job used (u, v) against the true ones (the module docstring)."""
    figures: dict[str, Any] = {}
    errors_m: list[float] = []
    for name, truth, found in zip(("u", "v"), true_gaps, used, strict=True):
        pairs = []
        for true_m in truth:
            off_m = [abs(f - true_m) for f in found]
            if off_m and min(off_m) <= GAP_MATCH_M:
                pairs.append((true_m, found[int(np.argmin(off_m))]))
        errors_m += [abs(f - t) for t, f in pairs]
        figures[f"true_{name}_m"] = list(truth)
        figures[f"found_{name}_m"] = [round(f, 6) for f in found]
        figures[f"missed_{name}"] = len(truth) - len(pairs)
        figures[f"false_{name}"] = len(found) - len({f for _, f in pairs})
    figures["max_position_error_m"] = round(max(errors_m), 6) if errors_m else None
    return figures
