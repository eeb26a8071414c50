"""Features the pad cannot follow, excluded from the target (issue 30, item 4).

A panel gap narrower than the pad is bridged by it: the pad cleans the panels on either side
and never reaches the gap's floor. The gaps the robot was told of (``prior.panel_gap_*``) are
strips on the cab's reference plane, ``width_m`` wide: vertical ones centred at each u of
``u_m``, horizontal ones at each v of ``v_m``. The log's ``meta["excluded"]`` holds them
(``stack.log_meta``); coverage is judged on the cleanable cells of the target, those whose
centres lie outside every strip, and the excluded area is reported beside it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from cabclean.config import RegionConfig


class ExcludedStrips(NamedTuple):
    """Panel gaps on the cab's plane: strips ``width_m`` wide about each u and each v."""

    u_m: tuple[float, ...] = ()
    v_m: tuple[float, ...] = ()
    width_m: float = 0.0

    @property
    def present(self) -> bool:
        """Whether any strip is there."""
        return bool(self.u_m or self.v_m) and self.width_m > 0.0

    def contains(self, u_m: np.ndarray, v_m: np.ndarray) -> np.ndarray:
        """Bool, broadcast over ``u_m`` and ``v_m``: the points inside a strip."""
        half_m = 0.5 * self.width_m
        inside = np.zeros(np.broadcast(u_m, v_m).shape, dtype=bool)
        for gap_u_m in self.u_m:
            inside |= np.abs(u_m - gap_u_m) < half_m
        for gap_v_m in self.v_m:
            inside |= np.abs(v_m - gap_v_m) < half_m
        return inside


def excluded_strips(meta: Mapping[str, Any]) -> ExcludedStrips:
    """The strips of a log's ``meta["excluded"]``; none in a log without it."""
    entry = meta.get("excluded") or {}
    return ExcludedStrips(
        tuple(float(u) for u in entry.get("panel_gap_u_m", ())),
        tuple(float(v) for v in entry.get("panel_gap_v_m", ())),
        float(entry.get("panel_gap_width_m", 0.0)),
    )


def excluded_cells(
    strips: ExcludedStrips, shape: tuple[int, int], u0_m: float, v0_m: float, cell_m: float
) -> np.ndarray:
    """Bool (rows v, cols u) of a grid anchored at (``u0_m``, ``v0_m``): the cells whose centres
    lie in a strip."""
    u_m = u0_m + (np.arange(shape[1]) + 0.5) * cell_m
    v_m = v0_m + (np.arange(shape[0]) + 0.5) * cell_m
    return strips.contains(u_m[None, :], v_m[:, None])


def strips_area_m2(strips: ExcludedStrips, region: RegionConfig) -> float:
    """The area of the strips within ``region``, in closed form: the union of the vertical
    strips is ``L_u`` wide across, that of the horizontal ones ``L_v`` high, so together they
    cover ``L_u H + L_v W - L_u L_v`` of a region ``W`` by ``H``."""
    width_m = region.u_max_m - region.u_min_m
    height_m = region.v_max_m - region.v_min_m
    across_m = _union_length_m(strips.u_m, strips.width_m, region.u_min_m, region.u_max_m)
    up_m = _union_length_m(strips.v_m, strips.width_m, region.v_min_m, region.v_max_m)
    return across_m * height_m + up_m * width_m - across_m * up_m


def _union_length_m(
    centres_m: tuple[float, ...], width_m: float, low_m: float, high_m: float
) -> float:
    """The length of the union of intervals ``width_m`` wide about ``centres_m``, in [low, high]."""
    intervals = sorted(
        (max(c - 0.5 * width_m, low_m), min(c + 0.5 * width_m, high_m)) for c in centres_m
    )
    length_m, reach_m = 0.0, low_m
    for start_m, end_m in intervals:
        start_m = max(start_m, reach_m)
        if end_m > start_m:
            length_m += end_m - start_m
            reach_m = end_m
    return length_m
