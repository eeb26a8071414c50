"""A redundant arm's posture target along the raster: the placement walk's (issue 31, item 6).

The start-pose search walks the patch's raster on one IK branch with its own limit-aware
self-motion (``arm.placement.reach_along_raster``), and ``check_placement`` verifies every
joint's margin along that walk. The null-space term of Eq. 7 holding the start posture sends
the arm along another path through the same self-motion, one nothing checked: a joint may
drift to its limit, or the arm into a singular configuration. With
``control.posture_follows_walk`` the posture target is instead the walk's configuration at S's
place on the raster: the walk's samples at the contact depth, S's (u, v) projected on the
polyline through them, the configuration interpolated linearly between the segment's two ends.
"""

from __future__ import annotations

import numpy as np


class WalkPosture:
    """The posture target along a raster walk: samples ``uv_m`` (k, 2) in walk order on the
    patch's plane and their configurations ``q_rad`` (k, n)."""

    def __init__(self, uv_m: np.ndarray, q_rad: np.ndarray) -> None:
        self.uv_m = np.asarray(uv_m, dtype=float)
        self.q_rad = np.asarray(q_rad, dtype=float)
        if len(self.uv_m) != len(self.q_rad) or len(self.uv_m) == 0:
            raise ValueError("a walk posture needs one configuration per sample, and a sample")
        self._start_m = self.uv_m[:-1]
        self._segment_m = np.diff(self.uv_m, axis=0)
        self._length2_m2 = np.einsum("ij,ij->i", self._segment_m, self._segment_m)

    def at(self, uv_m: np.ndarray) -> np.ndarray:
        """The configuration at the point of the walk's polyline nearest ``uv_m`` (the first
        segment of equally near ones), interpolated between its segment's ends."""
        if len(self._segment_m) == 0:
            return self.q_rad[0].copy()
        offset_m = np.asarray(uv_m, dtype=float) - self._start_m
        along = np.einsum("ij,ij->i", offset_m, self._segment_m)
        s = np.clip(along / np.maximum(self._length2_m2, 1e-30), 0.0, 1.0)
        miss_m = offset_m - s[:, None] * self._segment_m
        k = int(np.argmin(np.einsum("ij,ij->i", miss_m, miss_m)))
        return self.q_rad[k] + s[k] * (self.q_rad[k + 1] - self.q_rad[k])
