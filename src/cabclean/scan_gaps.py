"""Panel gaps found in a scan (issue 30, item 4): lines of returns deep behind their neighbours.

A panel gap 5-10 mm wide and 10-30 mm deep is narrower than the scan's smoothing, but its floor's
returns lie about its depth behind the panels on either side. With ``prior.scan_gaps`` the
planner finds the gaps that run across the target area, straight up (at a u) or straight across
(at a v), as ``prior.panel_gap_*`` would tell them:

- **residuals**: each return's depth along the cab's normal less the median of its
  ``NEIGHBOURS`` nearest returns in (u, v) (about 2.5 cm about it: the shape's curvature and a
  gap's own few returns barely move the median);
- **deep returns**: residuals over ``max(MIN_DEPTH_M, DEEP_SIGMAS`` x their robust spread
  (1.4826 x the median absolute deviation, the range noise)), within the target area;
- **lines**: the target's returns binned in columns of u (and rows of v) ``LINE_BIN_M`` wide; a
  bin whose share of deep returns is at least ``LINE_SHARE`` holds a gap (noise puts 1-2 % in a
  bin, a gap's column some 90 %). Neighbouring such bins are one gap, at the median u (v) of
  their deep returns. A step is no gap: a return by its lower side has most of its neighbours
  on that side too.

The strips excluded and the edges felt are then those about each gap found, as about each of
``prior.panel_gap_u_m`` and ``_v_m``, each ``prior.panel_gap_width_m`` plus ``FOUND_WITHIN_M``
either side wide: where the gap may lie.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from cabclean.config import ConfigError, RegionConfig, TrialConfig
from cabclean.prior import ReferencePlane
from cabclean.prior_scan import read_scan_points_0, scan_prior

NEIGHBOURS = 25  # returns whose median depth is a return's reference
MIN_DEPTH_M = 0.010  # a deep return lies at least this far behind its reference
DEEP_SIGMAS = 3.0  # and this many times the residuals' robust spread
LINE_BIN_M = 0.01  # width of the columns (rows) of returns a gap line is sought in
LINE_SHARE = 0.3  # a bin with at least this share of deep returns holds a gap
MIN_LINE_RETURNS = 20  # and at least this many deep returns
MAD_TO_SIGMA = 1.4826
FOUND_WITHIN_M = 0.005  # a gap found lies about this near where it is: half a bin, and the
# scan's misregistration (3.6 mm at most on cabclean scan's 5 mm and 0.2 deg)


class ScanGaps(NamedTuple):
    """The panel gaps found in a scan, on the cab's reference plane."""

    u_m: tuple[float, ...]  # vertical gaps' centres
    v_m: tuple[float, ...]  # horizontal gaps' centres
    deep_m: float  # the depth behind its neighbours that made a return deep


def find_scan_gaps(points_0: np.ndarray, plane: ReferencePlane, target: RegionConfig) -> ScanGaps:
    """The gaps that run across ``target`` in the scan ``points_0`` (world), on ``plane``
    (the module docstring)."""
    u, v, depth = plane.to_plane(points_0).T
    uv = np.column_stack([u, v])
    _, nearest = cKDTree(uv).query(uv, k=min(NEIGHBOURS, len(uv)))
    residual = depth - np.median(depth[nearest], axis=1)
    spread = MAD_TO_SIGMA * float(np.median(np.abs(residual - np.median(residual))))
    deep_m = max(MIN_DEPTH_M, DEEP_SIGMAS * spread)
    inside = (
        (u >= target.u_min_m) & (u <= target.u_max_m)
        & (v >= target.v_min_m) & (v <= target.v_max_m)
    )  # fmt: skip
    deep = inside & (residual > deep_m)
    return ScanGaps(
        tuple(_lines(u, inside, deep, target.u_min_m, target.u_max_m)),
        tuple(_lines(v, inside, deep, target.v_min_m, target.v_max_m)),
        deep_m,
    )


def _lines(
    along_m: np.ndarray, inside: np.ndarray, deep: np.ndarray, low_m: float, high_m: float
) -> list[float]:
    """Centres of the runs of bins of ``along_m`` whose share of deep returns holds a gap."""
    edges = np.arange(low_m, high_m + LINE_BIN_M, LINE_BIN_M)
    returns, _ = np.histogram(along_m[inside], edges)
    deep_returns, _ = np.histogram(along_m[deep], edges)
    held = (deep_returns >= LINE_SHARE * np.maximum(returns, 1)) & (
        deep_returns >= MIN_LINE_RETURNS
    )
    centres = []
    for (run,) in ndimage.find_objects(ndimage.label(held)[0]):
        in_run = deep & (along_m >= edges[run.start]) & (along_m < edges[run.stop])
        centres.append(float(np.median(along_m[in_run])))
    return centres


def scan_gaps(config: TrialConfig, target: RegionConfig) -> ScanGaps:
    """The gaps across ``target`` in ``prior.scan`` (``prior.scan_gaps``), which must be given."""
    if config.prior.scan is None:
        raise ConfigError("prior.scan_gaps: finds the gaps in a scan, and prior.scan names none")
    shape = scan_prior(config)
    pose = config.prior.scan_pose
    points_0 = read_scan_points_0(config.prior.scan, None if pose is None else tuple(pose))
    return find_scan_gaps(points_0, shape.plane, target)


def gaps_to_dict(gaps: ScanGaps) -> dict[str, Any]:
    """The gaps found, for plan.json."""
    return {"u_m": list(gaps.u_m), "v_m": list(gaps.v_m), "deep_m": gaps.deep_m}


def gaps_text(gaps: ScanGaps) -> str:
    """``vertical at u = -0.603, 0.596 m; horizontal at v = 1.502 m`` (or ``none``)."""
    parts = [
        f"{kind} at {axis} = {', '.join(f'{c:.3f}' for c in centres)} m"
        for kind, axis, centres in (("vertical", "u", gaps.u_m), ("horizontal", "v", gaps.v_m))
        if centres
    ]
    return "; ".join(parts) or "none"
